"""The mesh phase over one call when the speed changes within it.

Over piece i of a call, [t_i, t_{i+1}], the mesh frequency is
f(t) = f_i + s_i (t - t_i): held (s_i = 0, a new value at every sample) or a
linear ramp.  The mesh phase is its exact integral, piecewise quadratic, so
the switching instants (fixed values of the phase) are found exactly by
solving one quadratic each.
"""

from __future__ import annotations

import numpy as np

from ..errors import InputError

__all__ = ["PhaseProfile"]


class PhaseProfile:
    """Piecewise-linear mesh frequency over a call, from 0 to ``knots[-1]``.

    Parameters
    ----------
    knots : array_like (n + 1,)
        Piece boundaries (s) relative to the start of the call: 0 first,
        strictly increasing.
    rates : array_like (n,)
        Mesh frequency at the start of each piece (Hz), >= 0.
    slopes : array_like (n,), optional
        Its rate of change over each piece (Hz/s); default 0 (held).  The
        frequency must stay >= 0 to each piece's end.

    Raises
    ------
    InputError
        If the arrays do not fit together or break a rule.
    """

    def __init__(self, knots, rates, slopes=None):
        knots = np.asarray(knots, dtype=float)
        rates = np.asarray(rates, dtype=float)
        slopes = np.zeros_like(rates) if slopes is None else np.asarray(slopes, dtype=float)
        if knots.ndim != 1 or knots.size < 2 or rates.shape != (knots.size - 1,) or slopes.shape != rates.shape:
            raise InputError("a phase profile needs n + 1 knots and n rates and slopes")
        widths = np.diff(knots)
        ends = rates + slopes * widths
        if knots[0] != 0 or not np.all(widths > 0) or not np.all(np.isfinite(knots)):
            raise InputError("phase profile knots must start at 0 and increase strictly")
        # A ramp down to exactly 0 may end a rounding below it: within 1e-12 of the piece's own scale is 0.
        scale = np.maximum(np.abs(rates), np.abs(slopes * widths))
        if not (np.all(np.isfinite(rates)) and np.all(np.isfinite(slopes)) and np.all(rates >= 0)
                and np.all(ends >= -1e-12 * scale)):
            raise InputError("phase profile mesh frequencies must be finite and >= 0 over every piece")
        self.knots, self.rates, self.slopes, self.widths = knots, rates, slopes, widths
        increments = rates * widths + 0.5 * slopes * widths**2
        #: Phase at each knot relative to the start (mesh cycles), non-decreasing.
        self.phases = np.concatenate([[0.0], np.cumsum(increments)])

    @property
    def duration(self) -> float:
        """Length of the call (s)."""
        return float(self.knots[-1])

    @property
    def total(self) -> float:
        """Phase advance over the call (mesh cycles)."""
        return float(self.phases[-1])

    @property
    def end_rate(self) -> float:
        """Mesh frequency at the end of the call (Hz)."""
        return float(self.rates[-1] + self.slopes[-1] * self.widths[-1])

    def between(self, start: float, end: float) -> "PhaseProfile":
        """The part of the profile from ``start`` to ``end`` (s), as a profile of its own from 0."""
        slack = 1e-12 * (end - start)  # a knot within round-off of an end is that end
        inner = self.knots[(self.knots > start + slack) & (self.knots < end - slack)]
        knots = np.concatenate([[start], inner, [end]])
        i = np.clip(np.searchsorted(self.knots, knots[:-1], side="right") - 1, 0, self.rates.size - 1)
        rates = self.rates[i] + self.slopes[i] * (knots[:-1] - self.knots[i])
        return PhaseProfile(knots - start, np.maximum(rates, 0.0), self.slopes[i])

    def phase_at(self, times) -> np.ndarray:
        """Phase advance (mesh cycles) at ``times`` (s, within the call)."""
        t = np.asarray(times, dtype=float)
        i = np.clip(np.searchsorted(self.knots, t, side="right") - 1, 0, self.rates.size - 1)
        d = t - self.knots[i]
        return self.phases[i] + self.rates[i] * d + 0.5 * self.slopes[i] * d**2

    def time_of(self, phases) -> np.ndarray:
        """Earliest times (s) at which the phase advance reaches ``phases`` (in (0, total])."""
        p = np.asarray(phases, dtype=float)
        i = np.clip(np.searchsorted(self.phases, p, side="left") - 1, 0, self.rates.size - 1)
        left = np.maximum(p - self.phases[i], 0.0)
        r, s = self.rates[i], self.slopes[i]
        # Root of s/2 d^2 + r d = left in its cancellation-free form (also for s = 0).
        root = np.sqrt(np.maximum(r * r + 2.0 * s * left, 0.0))
        with np.errstate(divide="ignore", invalid="ignore"):
            d = np.where(left > 0, 2.0 * left / (r + root), 0.0)
        return self.knots[i] + np.clip(d, 0.0, self.widths[i])
