"""Displacement errors along a changing speed: each segment's exciters at the segment's own rate.

Within one block of :meth:`~.engine.Engine.advance_profile` a track's modal
data are those of one speed (the block's mean, or an interpolation node), so
its exciter modes (.excitation) turn at that speed's mesh frequency while the
mesh phase follows the profile.  That
is first order wrong in the speed's change over the block, and the forced
response g = V^-1 B W / (mu - lambda) depends on the frequency too.  Here
every constant-stiffness segment of the block takes the mean rate of the
phase over the segment itself: the exciters are on the phase at every
switching instant and the forced response follows the instantaneous
frequency, with an error of second order in the segment's length.  The
track's own exciter modes serve only as coordinates (z_s = y - g_block zeta),
so a block needs no data retimed to its rate.

In segment e, with plain structural modal state y (x = V y) and exciter
modal state zeta, both exact:

    y(tau) = exp(lambda tau) (y_e - g_e zeta_e) + g_e zeta_e exp(mu_e tau),
    zeta(tau) = zeta_e exp(mu_e tau),

and the outputs are Re(out y + direct zeta) + out_eq*torque.
"""

from __future__ import annotations

import numpy as np

from .channels import output_product
from .grid_outputs import integrate_growth

__all__ = ["ChirpSegments"]


#: Longest piece (s) the exciters turn at one rate: segments longer than this (a constant stiffness,
#: a slow mesh) are cut, so the error stays of second order in this length, not in the block's ...
MAX_PIECE = 50e-6
#: ... and shorter on steeper ramps: at most MAX_PIECE * sqrt(GENTLE_SLOPE / |d f_mesh/dt|), which keeps
#: the errors' share within about 5e-6 of itself (measured at 293 Hz/s, the paper's 67 rad/s^2 ramp).
GENTLE_SLOPE = 300.0  # Hz/s of mesh frequency


class ChirpSegments:
    """The segments of one block of a speed profile, with displacement errors (see the module).

    Segments longer than :data:`MAX_PIECE` (less on steep ramps:
    :data:`GENTLE_SLOPE`) are cut into equal pieces, each with its own rate;
    a transfer applies only where a segment starts.

    Parameters
    ----------
    track : ModalTrack
        The track (its modal data, exciters, torque and current state).
    profile : PhaseProfile
        The block's phase profile (relative to the track's phase).
    times, segs : ndarray
        Event times (s, from the block's start) and segment indices, as
        :meth:`ModalTrack._profile_events` finds them.
    """

    def __init__(self, track, profile, times, segs):
        dyn, exc = track._dyn, track.excitation
        m = track.state_size
        lam, _, _, _, _, trans, trans_offset, out = dyn._structural
        forcing, direct = dyn._exciter_parts  # (U, m, e) V^-1 B W and (U, outputs, e) He W per state
        self.lam, self.out, self.direct = lam, out, direct
        self.public = dyn.public_outputs  # public channels apart from internal ones (output_product)
        self.duration = profile.duration
        # Pieces: every event, and equal cuts of the segments longer than MAX_PIECE.
        ends = np.append(times[1:], profile.duration)
        steepest = float(np.max(np.abs(profile.slopes), initial=0.0))
        longest = MAX_PIECE * min(1.0, np.sqrt(GENTLE_SLOPE / steepest)) if steepest > 0 else MAX_PIECE
        cuts = np.maximum(np.ceil((ends - times) / longest - 1e-9), 1).astype(int)
        event = np.repeat(np.arange(times.size), cuts)
        part = np.arange(event.size) - np.repeat(np.cumsum(cuts) - cuts, cuts)
        self.times = times[event] + (ends - times)[event] * part / cuts[event]
        switch = part == 0  # a segment starts here (a transfer, but at the block's start)
        self.segs = segs[event]
        self.states = dyn.segment_state[self.segs]
        self.out_eq = dyn.out_eq[self.segs] * track._torque
        phase = track.phase + profile.phase_at(np.append(self.times, profile.duration))
        widths = np.diff(np.append(self.times, profile.duration))
        rates = np.where(widths > 0, np.diff(phase) / np.where(widths > 0, widths, 1.0), profile.end_rate)
        P = self.times.size
        self.mu = np.array([exc.eigenvalues(rate) for rate in rates])  # (P, e)
        self.g = forcing[self.states] / (self.mu[:, None, :] - lam[self.states][:, :, None])  # (P, m, e)
        self.y = np.empty((P, m), complex)
        self.zeta = np.empty((P, exc.size), complex)
        self._block_g = dyn.exciter_response
        z = track._z
        zeta = z[m:]
        self.y[0], self.zeta[0] = z[:m] + self._block_g[self.segs[0]] @ zeta, zeta
        for p in range(1, P):
            y, _ = self._evolve(p - 1, widths[p - 1])
            if switch[p]:
                pair = dyn.trans.index[self.segs[p - 1]]
                y = trans[pair] @ y + trans_offset[pair] * track._torque
            self.y[p] = y
            self.zeta[p] = exc.modal_state(float(phase[p]))  # = zeta*exp(mu*tau) to round-off: the mean rate
        self._m = m

    def _evolve(self, p: int, tau):
        """(y, zeta) of piece p at ``tau`` (s, scalar or (R,)) after its start."""
        tau = np.asarray(tau, float)
        mu, g, u = self.mu[p], self.g[p], self.states[p]
        homogeneous = self.y[p] - g @ self.zeta[p]
        turn = np.exp(np.multiply.outer(tau, mu)) * self.zeta[p]  # (..., e)
        y = np.exp(np.multiply.outer(tau, self.lam[u])) * homogeneous + turn @ g.T
        return y, turn

    def end_state(self) -> np.ndarray:
        """The modal state at the block's end, in the track's (block) coordinates [y - g_block zeta, zeta]."""
        p = self.times.size - 1
        y, zeta = self._evolve(p, self.duration - self.times[p])
        return np.concatenate([y - self._block_g[self.segs[p]] @ zeta, zeta])

    def points(self, t: np.ndarray) -> np.ndarray:
        """Outputs at instants ``t`` (s, from the block's start), (len(t), outputs)."""
        piece = np.maximum(np.searchsorted(self.times, t, side="right") - 1, 0)
        values = np.empty((t.size, self.out.shape[1]))
        for p in np.unique(piece):
            rows = np.nonzero(piece == p)[0]
            y, zeta = self._evolve(p, t[rows] - self.times[p])
            u = self.states[p]
            values[rows] = (output_product(y, self.out[u].T, self.public) + output_product(zeta, self.direct[u].T, self.public)).real + self.out_eq[p]
        return values

    def means(self, edges: np.ndarray) -> np.ndarray:
        """Exact means of the outputs over the intervals between ``edges`` (s), (len(edges) - 1, outputs)."""
        inner = self.times[(self.times > edges[0]) & (self.times < edges[-1])]
        cuts = np.union1d(edges, inner)
        starts, widths = cuts[:-1], np.diff(cuts)
        piece = np.maximum(np.searchsorted(self.times, starts + 0.5 * widths, side="right") - 1, 0)
        integral = np.empty((starts.size, self.out.shape[1]))
        for p in np.unique(piece):
            rows = np.nonzero(piece == p)[0]
            a = starts[rows] - self.times[p]
            b = a + widths[rows]
            u, mu, g = self.states[p], self.mu[p], self.g[p]
            lam = self.lam[u]
            width = widths[rows][:, None]
            grow = integrate_growth(np.exp(np.multiply.outer(b, lam)) - np.exp(np.multiply.outer(a, lam)), lam, width)
            turn = integrate_growth(np.exp(np.multiply.outer(b, mu)) - np.exp(np.multiply.outer(a, mu)), mu, width)
            turn = turn * self.zeta[p]
            y = grow * (self.y[p] - g @ self.zeta[p]) + turn @ g.T
            integral[rows] = (output_product(y, self.out[u].T, self.public) + output_product(turn, self.direct[u].T, self.public)).real + width * self.out_eq[p]
        first = np.searchsorted(cuts, edges[:-1])
        return np.add.reduceat(integral, first, axis=0) / np.diff(edges)[:, None]
