"""Exact time integration of one set of modal data with square-wave mesh stiffness.

Between two stiffness switching instants the model is linear and time
invariant, x' = A_k x + b_k*torque, so it is advanced exactly with the
eigendecomposition of A_k: in modal coordinates z of segment k,
z(t) = exp(lambda_k*t) * z(0).  At a switching instant the state is carried
over continuously into the modal coordinates of the next segment.  Switching
instants are computed from the mesh phase, so none is missed or shifted, and
the extremely stiff ring support (an overdamped pole near -1.5e9 1/s) is
integrated exactly instead of ringing or forcing tiny steps.

The mesh phase is integrated from the speed, which (like the torque) is held
over each call.  A :class:`ModalTrack` takes its modal data (prepared by
:mod:`.modal`) from a function of the speed; :class:`~.engine.Engine` decides
which data that is (exact at each speed, or interpolation nodes).
docs/model.md ("Exact integration", "Rigid-body rotation") explains both.
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass

import numpy as np

from ..config.checks import require_finite, require_input_speed, require_positive
from ..errors import InputError
from .grid_outputs import grid_means, grid_points, integrate_growth, uniform_grid
from .channels import output_product
from .modal import CYCLE_BLOCK, BySegment, SpeedDynamics
from .chirp import ChirpSegments
from .phase_profile import PhaseProfile

__all__ = ["ModalTrack", "Samples"]

_STEP_CACHE_SIZE = 256
_MAX_CYCLES_PER_CALL = 1024  # one advance() handles at most this many mesh cycles at once
# More segments than this left in a fault's period: take them from the remembered cycle start (_events).
_SERIAL_CROSSINGS = 24
_FEW_CYCLES = 16  # up to this many cycle starts, the plain recurrence (see _cycle_starts)


@dataclass(frozen=True)
class Samples:
    """Outputs of one :meth:`Engine.advance` call.

    Attributes
    ----------
    times : ndarray (K,)
        Sample instants, or interval centres for means (s).
    carrier_angle : ndarray (K,)
        Carrier angle in the fixed frame, unwrapped (rad).
    values : ndarray (K, 2 + 3N)
        Channels named by :func:`~.channels.output_names`: ring acceleration x, y in the
        carrier frame (m/s^2), sun and ring mesh forces of each planet (N),
        v_i = dynamic part of planet i's ring-mesh force / ring mass (m/s^2).
    """

    times: np.ndarray
    carrier_angle: np.ndarray
    values: np.ndarray


class ModalTrack:
    """Exact integration of one set of modal data, advanced one call at a time.

    The stepping core of :class:`~planetfmu.dynamics.engine.Engine`: it holds
    the modal state, the mesh phase and the clock, and takes its modal data
    from ``dynamics`` (a function of the sun speed).  With the exact modal data
    at each speed it is the exact integrator; with the data of an
    interpolation node retimed to the actual mesh frequency it is one of the
    two tracks the engine blends between speeds
    (:mod:`.speed_interpolation`).

    Parameters
    ----------
    parts : object
        Holds ``gearset``, ``model``, ``schedule`` and ``reduced`` (the engine).
    dynamics : callable
        ``dynamics(input_speed) -> SpeedDynamics``.
    input_speed, input_torque : float
        Held inputs (rad/s, N*m), already checked.
    phase_sum, time_sum : tuple of float
        Compensated sums (value, error) of the mesh phase (cycles) and time (s).

    Notes
    -----
    The modal state starts at zero; :meth:`set_physical_state` or
    :meth:`start_periodic` sets it.
    """

    def __init__(self, parts, dynamics, input_speed: float, input_torque: float, phase_sum, time_sum):
        self._attach(parts, dynamics)
        self._time_sum = tuple(time_sum)
        self._phase_sum = tuple(phase_sum)
        self._set_dynamics(float(input_speed), float(input_torque))
        self._locate_segment()
        self._z = np.zeros(self.modal_size, complex)
        if self.excitation is not None:
            self._z[self.state_size :] = self.excitation.modal_state(self._phase_sum)
        self._period_start = None

    @classmethod
    def from_state(cls, parts, dynamics, state: dict) -> "ModalTrack":
        """A track restored from :meth:`get_state` (raises InputError if it does not fit)."""
        track = cls.blank(parts, dynamics)
        track.set_state(state)
        return track

    @classmethod
    def blank(cls, parts, dynamics) -> "ModalTrack":
        """A track with no state yet: for :meth:`parse_state`, then :meth:`set_state`."""
        track = cls.__new__(cls)
        track._attach(parts, dynamics)
        track._period_start = None
        return track

    def _attach(self, parts, dynamics) -> None:
        self.gearset = parts.gearset
        self.model = parts.model
        self.schedule = parts.schedule
        self.reduced = parts.reduced
        self.state_size = self.reduced.state_size  # the physical state [r, r']
        self.modal_size = self.reduced.modal_size  # the modal state: with displacement errors, plus the exciters
        self.excitation = self.reduced.excitation
        self.output_count = self.reduced.output_count
        self.dynamics = dynamics

    def start_periodic(self) -> None:
        """Put the state on the periodic steady state at the held inputs."""
        self._period_start = None
        self._z = self._periodic_state(self.phase)

    def _set_dynamics(self, speed: float, torque: float) -> None:
        self._dyn = self.dynamics(speed)
        self._speed, self._torque = speed, torque
        self._period_start = None

    def _locate_segment(self) -> None:
        """Set the segment (index, cycle) that contains the current phase."""
        k, start = self.schedule.segment_of(self.phase)
        self._segment = int(k)
        self._cycle = int(round((float(start) - self.schedule.boundaries[k]) / self.schedule.period))

    def _segment_start(self, cycle: int, k: int) -> float:
        """Global mesh phase at which segment ``k`` of schedule cycle ``cycle`` starts.

        A schedule cycle is one mesh cycle, or a fault's period of several
        (:attr:`MeshSchedule.period`).
        """
        return cycle * self.schedule.period + float(self.schedule.boundaries[k])

    def _periodic_state(self, phase: float) -> np.ndarray:
        dyn = self._dyn
        exc = self.excitation
        if dyn.mesh_frequency == 0:
            # At rest the exciter modes (mu = 0) carry the errors' static response.
            z = np.zeros(self.modal_size, complex)
            if exc is not None:
                z[self.state_size :] = exc.modal_state(self._phase_sum)
            return z
        if exc is None:
            z0 = dyn.periodic_start(self._torque)
        else:
            start = (float(self._cycle * self.schedule.period), float(self.schedule.boundaries[0]))
            z0 = dyn.periodic_start(self._torque, exc.modal_state(start))
        self._remember_start(self._cycle, z0)  # the periodic state's own cycle start
        k = self._segment
        z = dyn.from_cycle_start[k] @ z0 + dyn.from_cycle_start_offset[k] * self._torque
        elapsed = (phase - self._segment_start(self._cycle, k)) / dyn.mesh_frequency
        return np.exp(dyn.lam[k] * elapsed) * z

    # ----- state ------------------------------------------------------------------
    @property
    def input_speed(self) -> float:
        """Sun speed held over the last call (rad/s)."""
        return self._speed

    @property
    def input_torque(self) -> float:
        """Sun torque held over the last call (N*m)."""
        return self._torque

    @property
    def phase(self) -> float:
        """Mesh phase phi (mesh cycles)."""
        return self._phase_sum[0] + self._phase_sum[1]

    @property
    def time(self) -> float:
        """Time since the engine was created (s)."""
        return self._time_sum[0] + self._time_sum[1]

    @property
    def carrier_angle(self) -> float:
        """Carrier angle in the fixed frame, unwrapped (rad)."""
        return 2 * math.pi * self.phase / self.gearset.geometry.ring_teeth

    def physical_state(self) -> np.ndarray:
        """State [r, r'] in reduced coordinates (m, m/s), real."""
        k = self._segment
        if self.excitation is None:
            return (self._dyn.V[k] @ self._z).real + self._dyn.xeq[k] * self._torque
        m = self.state_size
        return (self._dyn.V[k][:m] @ self._z).real + self._dyn.xeq[k][:m] * self._torque

    def get_state(self) -> dict:
        """The whole integration state as plain JSON-ready values (for FMU state).

        :meth:`set_state` restores it bit for bit: modal data are recomputed
        deterministically from the speed.
        """
        return {
            "time": list(self._time_sum),
            "phase": list(self._phase_sum),
            "segment": self._segment,
            "cycle": self._cycle,
            "input_speed": self._speed,
            "input_torque": self._torque,
            "z_real": self._z.real.tolist(),
            "z_imag": self._z.imag.tolist(),
            **self._period_start_state(),
        }

    def _period_start_state(self) -> dict:
        """The remembered start of the current schedule cycle (:meth:`_remembered_start`), as state values."""
        z0 = self._remembered_start()
        if z0 is None:
            return {}
        return {"period_start_real": z0.real.tolist(), "period_start_imag": z0.imag.tolist()}

    def _remember_start(self, cycle: int, z0: np.ndarray) -> None:
        """Keep the modal state at the start of schedule cycle ``cycle`` on the current trajectory."""
        self._period_start = (cycle, z0, self._dyn, self._torque)

    def _remembered_start(self) -> np.ndarray | None:
        """The modal state at the start of the current schedule cycle, if this trajectory passed it.

        Only a fault's period of many segments uses it (:meth:`_events`): the
        states at the segment starts still ahead in the cycle then come from
        it by one product with the cycle-start maps, instead of crossing the
        segments one by one.  Anything that leaves the constant-speed
        trajectory (new inputs, a new state, a speed profile) forgets it.
        """
        remembered = self._period_start
        if remembered is None or self.schedule.period == 1:
            return None
        cycle, z0, dyn, torque = remembered
        if cycle != self._cycle or dyn is not self._dyn or torque != self._torque:
            return None
        return z0

    def set_state(self, state: dict) -> None:
        """Restore a state from :meth:`get_state` of an engine of the same gear set.

        Raises
        ------
        InputError
            If the state does not fit this engine.
        """
        z, speed, torque, segment, cycle, time_sum, phase_sum = self.parse_state(state)
        self._set_dynamics(speed, torque)
        self._segment, self._cycle, self._z = segment, cycle, z
        self._time_sum, self._phase_sum = time_sum, phase_sum
        z0 = self._parse_period_start(state)  # checked by parse_state already
        if z0 is not None:
            self._remember_start(cycle, z0)

    def parse_state(self, state: dict) -> tuple:
        """The values of a :meth:`get_state` state, checked against this track (raises InputError).

        Returns (z, speed, torque, segment, cycle, time_sum, phase_sum).
        """
        try:
            z = np.array(state["z_real"], dtype=float) + 1j * np.array(state["z_imag"], dtype=float)
            speed, torque = float(state["input_speed"]), float(state["input_torque"])
            segment, cycle = int(state["segment"]), int(state["cycle"])
            time_sum = (float(state["time"][0]), float(state["time"][1]))
            phase_sum = (float(state["phase"][0]), float(state["phase"][1]))
        except (KeyError, TypeError, ValueError, IndexError) as error:
            raise InputError(f"not an engine state: {error}") from None
        if z.shape != (self.modal_size,) or not 0 <= segment < self.schedule.segments:
            raise InputError("the state belongs to another gear set (state size or segment count differ)")
        if not (np.all(np.isfinite(z)) and all(map(math.isfinite, time_sum + phase_sum))):
            raise InputError("not an engine state: its modal state, time and phase must be finite")
        self._parse_period_start(state)
        _check_inputs(speed, torque)
        return z, speed, torque, segment, cycle, time_sum, phase_sum

    def _parse_period_start(self, state: dict) -> np.ndarray | None:
        """The remembered period start a state carries (:meth:`_period_start_state`), checked; None without one."""
        if "period_start_real" not in state:
            return None
        try:
            z0 = np.array(state["period_start_real"], float) + 1j * np.array(state["period_start_imag"], float)
        except (KeyError, TypeError, ValueError) as error:
            raise InputError(f"not an engine state: {error}") from None
        if z0.shape != (self.modal_size,) or not np.all(np.isfinite(z0)):
            raise InputError("not an engine state: its period start must be a finite modal state")
        return z0

    def set_physical_state(self, x: np.ndarray) -> None:
        """Replace the state [r, r'] (m, m/s) at the current phase and inputs."""
        k = self._segment
        x = np.asarray(x, float)
        if self.excitation is not None:  # the exciters from the phase: they never drift from it
            x = np.concatenate([x, self.excitation.state(self._phase_sum)])
        self._z = self._dyn.Vinv[k] @ (x - self._dyn.xeq[k] * self._torque)
        self._period_start = None

    @property
    def basis(self) -> np.ndarray:
        """Map P from reduced coordinates r to all coordinates q = P r (-)."""
        return self.reduced.basis

    def displacements(self) -> np.ndarray:
        """Generalized displacements q of all 3*(N+3) coordinates (m)."""
        return self.reduced.basis @ self.physical_state()[: self.state_size // 2]

    # ----- stepping ---------------------------------------------------------------
    def _advance_clock(self, mesh_frequency: float, duration: float) -> None:
        """Move the mesh phase and time on by ``duration`` (s) at ``mesh_frequency`` (Hz)."""
        self._phase_sum = _compensated_add(self._phase_sum, mesh_frequency * duration)
        self._time_sum = _compensated_add(self._time_sum, duration)

    def _hold_inputs(self, speed, torque) -> None:
        """Check and apply new inputs (rad/s, N*m); unchanged inputs cost nothing."""
        if speed != self._speed or torque != self._torque:
            _check_inputs(speed, torque)
            self._change_inputs(float(speed), float(torque))

    def _change_inputs(self, speed: float, torque: float) -> None:
        if speed == self._speed and torque == self._torque:
            return
        self._period_start = None
        if speed == self._speed:
            k = self._segment
            self._z = self._z + self._dyn.Vinv[k] @ self._dyn.xeq[k] * (self._torque - torque)
            self._torque = torque
            return
        x = self.physical_state()
        self._set_dynamics(speed, torque)
        self.set_physical_state(x)

    def _events(self, duration: float):
        """States at the start of the span and at every switching instant in it.

        Returns event times (s, relative to the span start), their segment
        indices, their mesh cycles and their modal states (rows).
        """
        dyn, sched, torque = self._dyn, self.schedule, self._torque
        f = dyn.mesh_frequency
        k, c, z = self._segment, self._cycle, self._z
        phase0 = self.phase
        times, segs, cycs, states = [0.0], [k], [c], [z]
        if f == 0:
            return np.array(times), np.array(segs), np.array(cycs), np.array(states)
        end_phase = phase0 + f * duration
        S = sched.segments
        elapsed = (phase0 - self._segment_start(c, k)) / f
        z0 = None
        if S - k > _SERIAL_CROSSINGS:
            # Segment starts this call reaches in the current cycle: many, and a remembered start helps.
            reached = int(np.searchsorted(sched.boundaries, end_phase - c * sched.period, side="right"))
            if min(reached, S) - (k + 1) > _SERIAL_CROSSINGS:
                z0 = self._remembered_start()
        if z0 is not None:
            # The rest of this cycle from its remembered start, by one product (see _remembered_start),
            # and so on while the span ends within the next cycle.
            times, segs, cycs, states = [np.zeros(1)], [np.array([k])], [np.array([c])], [z[None, :]]
            while True:
                ahead = np.arange(k + 1, S)
                ahead = ahead[sched.boundaries[ahead] + c * sched.period <= end_phase]
                if ahead.size:
                    if 4 * ahead.size > S:  # most of the cycle: one product with the flat maps
                        rest = (z0 @ dyn.from_cycle_start_flat).reshape(S, z.size)[ahead]
                    else:  # a few segments: only their maps (a gather beats the whole product)
                        maps = dyn.from_cycle_start_flat.reshape(z.size, S, z.size)[:, ahead, :]
                        rest = np.tensordot(z0, maps, axes=(0, 0))
                    states.append(rest + dyn.from_cycle_start_offset[ahead] * torque)
                    times.append((sched.boundaries[ahead] + c * sched.period - phase0) / f)
                    segs.append(ahead)
                    cycs.append(np.full(ahead.size, c))
                    k = int(ahead[-1])
                start_next = self._segment_start(c + 1, 0)
                if k != S - 1 or start_next > end_phase:
                    break
                z0 = dyn.cycle_map @ z0 + dyn.cycle_offset * torque  # on into the next cycle
                k, c = 0, c + 1
                self._remember_start(c, z0)
                times.append(np.array([(start_next - phase0) / f]))
                segs.append(np.array([0]))
                cycs.append(np.array([c]))
                states.append(z0[None, :])
                if end_phase - start_next >= sched.period:
                    break  # whole cycles follow: batch them below
            times, segs, cycs = np.concatenate(times), np.concatenate(segs), np.concatenate(cycs)
            states = np.concatenate(states)
            z = states[-1]
        else:
            # Serial part: up to the next start of segment 0 (at most S switches).
            while True:
                k_next, c_next = (k + 1, c) if k + 1 < S else (0, c + 1)
                start_next = self._segment_start(c_next, k_next)
                if start_next > end_phase:
                    break
                z = _cross(dyn, k, z, elapsed, torque)
                k, c, elapsed = k_next, c_next, 0.0
                times.append((start_next - phase0) / f)
                segs.append(k)
                cycs.append(c)
                states.append(z)
                if k == 0:
                    self._remember_start(c, z)
                    if end_phase - start_next >= sched.period:
                        break  # whole cycles follow: batch them below
            times, segs, cycs, states = np.array(times), np.array(segs), np.array(cycs), np.array(states)
        if k == 0 and end_phase - self._segment_start(c, 0) >= sched.period:
            # Whole cycles: recurrence over cycle starts, then every segment start by one product.
            cycles = int(math.floor((end_phase - self._segment_start(c, 0)) / sched.period)) + 1
            if cycles > 1:
                starts = _cycle_starts(dyn, z, cycles, torque)
                # (cycles, m) times every segment's map at once, as one 2-D BLAS product.
                cyc_states = (starts @ dyn.from_cycle_start_flat).reshape(cycles, S, z.size)
                self._remember_start(int(c + cycles - 1), starts[-1])
                cyc_states = cyc_states + dyn.from_cycle_start_offset[None] * torque
                cycle_index = c + np.arange(cycles)
                cyc_phase = cycle_index[:, None] * sched.period + sched.boundaries[None, :]
                keep = (cyc_phase <= end_phase).ravel()
                keep[0] = False  # the first cycle start is already an event
                times = np.concatenate([times, ((cyc_phase - phase0) / f).ravel()[keep]])
                segs = np.concatenate([segs, np.tile(np.arange(S), cycles)[keep]])
                cycs = np.concatenate([cycs, np.repeat(cycle_index, S)[keep]])
                states = np.concatenate([states, cyc_states.reshape(-1, z.size)[keep]])
        return times, segs, cycs, states

    def _locate(self, times, event_times):
        index = np.searchsorted(event_times, times, side="right") - 1
        return np.maximum(index, 0)

    def advance(
        self,
        duration: float,
        input_speed: float | None = None,
        input_torque: float | None = None,
        *,
        sample_times=None,
        mean_edges=None,
        force_sums: bool = False,
    ):
        """:meth:`Engine.advance <planetfmu.dynamics.engine.Engine.advance>` on this track's modal data.

        With ``force_sums``, returns (Samples or None, the mean force sums over the whole call).
        """
        speed, torque, sample_times, mean_edges = check_advance(
            duration, self._speed if input_speed is None else input_speed,
            self._torque if input_torque is None else input_torque, sample_times, mean_edges, force_sums,
        )
        self._change_inputs(speed, torque)
        cycles = self._dyn.mesh_frequency * duration
        if cycles > _MAX_CYCLES_PER_CALL:
            pieces = math.ceil(cycles / _MAX_CYCLES_PER_CALL)
            if force_sums:
                return self._sample_in_pieces_with_sums(duration, pieces, sample_times)
            return self._advance_in_pieces(duration, pieces, sample_times, mean_edges)
        event_times, event_segs, event_cycles, event_states = self._events(duration)
        result = None
        if force_sums:
            sums = self._force_sums(event_times, event_segs, event_states, duration)
        if sample_times is not None:
            t = sample_times
            values = self._point_values(t, event_times, event_segs, event_states, duration)
            result = Samples(self.time + t, self._angles(t), values)
        elif mean_edges is not None:
            edges = mean_edges
            centres = (edges[1:] + edges[:-1]) / 2
            values = self._mean_values(edges, event_times, event_segs, event_states, duration)
            result = Samples(self.time + centres, self._angles(centres), values)
        # New state at the end of the step.
        k = int(event_segs[-1])
        self._z = np.exp(self._dyn.lam[k] * (duration - event_times[-1])) * event_states[-1]
        self._segment, self._cycle = k, int(event_cycles[-1])
        self._advance_clock(self._dyn.mesh_frequency, duration)
        return (result, sums) if force_sums else result

    def _force_sums(self, event_times, event_segs, event_states, duration: float) -> np.ndarray:
        """Means over [0, duration] of the summed sun-mesh and ring-mesh forces (N), from the call's events.

        Each piece between events is integrated exactly in its segment's
        modes; a call of zero duration gives the values at its instant.
        """
        rows, static = self._dyn.force_sum_rows()
        if duration == 0:
            k = int(event_segs[0])
            return (rows[k] @ event_states[0]).real + static[k] * self._torque
        widths = np.diff(np.append(event_times, duration))[:, None]
        lam = self._dyn.lam[event_segs]
        grown = integrate_growth(np.expm1(lam * widths), lam, widths) * event_states
        total = np.einsum("eim,em->i", rows.data[rows.index[event_segs]], grown).real
        return (total + widths[:, 0] @ static[event_segs] * self._torque) / duration

    def _sample_in_pieces_with_sums(self, duration: float, pieces: int, sample_times):
        """``advance(force_sums=True)`` of a long call in pieces: the pieces' sums weighted by their lengths."""
        cuts = np.arange(pieces + 1) * (duration / pieces)
        cuts[-1] = duration
        parts, total = [], 0.0
        for a, b in zip(cuts[:-1], cuts[1:]):
            inside = None
            if sample_times is not None:
                chosen = sample_times[(sample_times >= a) & ((sample_times <= b) if b == duration else (sample_times < b))]
                inside = np.minimum(chosen - a, b - a) if chosen.size else None
            part, sums = self.advance(b - a, sample_times=inside, force_sums=True)
            total = total + sums * (b - a)
            if part is not None:
                parts.append(part)
        samples = None
        if parts:
            samples = Samples(*(np.concatenate([getattr(p, name) for p in parts]) for name in ("times", "carrier_angle", "values")))
        return samples, total / duration

    def _advance_in_pieces(self, duration: float, pieces: int, sample_times, mean_edges) -> Samples | None:
        """Long calls in pieces of at most _MAX_CYCLES_PER_CALL mesh cycles, so memory stays bounded.

        ``sample_times`` and ``mean_edges`` are already checked by :meth:`advance`.
        """
        if mean_edges is not None:
            edges = mean_edges
            # Cut only at interval edges, so that every mean stays in one piece.
            wanted = np.arange(1, pieces) * (duration / pieces)
            cuts = np.unique(np.concatenate([[0.0], edges[np.minimum(np.searchsorted(edges, wanted), edges.size - 1)], [duration]]))
        else:
            cuts = np.arange(pieces + 1) * (duration / pieces)
            cuts[-1] = duration
            times = sample_times
        parts = []
        for a, b in zip(cuts[:-1], cuts[1:]):
            if mean_edges is not None:
                inside = edges[(edges >= a) & (edges <= b)] - a
                if inside.size == 2 and self._dyn.mesh_frequency * (b - a) > _MAX_CYCLES_PER_CALL:
                    part = self._long_mean(b - a)  # one interval longer than a piece
                elif inside.size >= 2:
                    part = self.advance(b - a, mean_edges=np.minimum(inside, b - a))
                else:
                    part = self.advance(b - a)
            elif times is not None:
                last = b == duration
                inside = times[(times >= a) & ((times <= b) if last else (times < b))] - a
                part = self.advance(b - a, sample_times=np.minimum(inside, b - a)) if inside.size else self.advance(b - a)
            else:
                part = self.advance(b - a)
            if part is not None:
                parts.append(part)
        if not parts:
            return None
        return Samples(*(np.concatenate([getattr(p, name) for p in parts]) for name in ("times", "carrier_angle", "values")))

    def _long_mean(self, duration: float) -> Samples:
        """The mean over one interval of ``duration`` (s), from equal sub-intervals."""
        count = math.ceil(self._dyn.mesh_frequency * duration / _MAX_CYCLES_PER_CALL)
        parts = self.advance(duration, mean_edges=np.linspace(0.0, duration, count + 1))
        # Equal widths: the mean is the plain average, and the angle at the centre
        # (linear in time at constant speed) the average of the sub-centres' angles.
        return Samples(
            parts.times.mean(keepdims=True),
            parts.carrier_angle.mean(keepdims=True),
            parts.values.mean(axis=0, keepdims=True),
        )

    def advance_profile(self, profile: PhaseProfile, *, sample_times=None, mean_edges=None) -> Samples | None:
        """Advance along a changing mesh frequency (:class:`PhaseProfile`) with these modal data.

        The structural modal data stay the track's; only the mesh phase, and
        so the switching instants, follow the profile exactly.  Inputs are
        checked by the caller (:meth:`Engine.advance_profile`); the held
        speed is left as it was.

        Returns
        -------
        Samples or None
            As :meth:`advance`; carrier angles follow the profile.
        """
        duration = profile.duration
        self._period_start = None  # the profile leaves the constant-speed trajectory
        times, segs, cycles, states, chirp = self._profile_events(profile)
        result = None
        if sample_times is not None:
            if chirp is not None:
                values = chirp.points(sample_times)
            else:
                values = self._point_values(sample_times, times, segs, states, duration)
            result = Samples(self.time + sample_times, self._profile_angles(profile, sample_times), values)
        elif mean_edges is not None:
            centres = (mean_edges[1:] + mean_edges[:-1]) / 2
            if chirp is not None:
                values = chirp.means(mean_edges)
            else:
                values = self._mean_values(mean_edges, times, segs, states, duration)
            result = Samples(self.time + centres, self._profile_angles(profile, centres), values)
        k = int(segs[-1])
        if chirp is not None:
            self._z = chirp.end_state()
        else:
            self._z = np.exp(self._dyn.lam[k] * (duration - times[-1])) * states[-1]
        self._segment, self._cycle = k, int(cycles[-1])
        self._phase_sum = _compensated_add(self._phase_sum, profile.total)
        self._time_sum = _compensated_add(self._time_sum, duration)
        return result

    def _profile_events(self, profile: PhaseProfile):
        """:meth:`_events` along a profile: every segment start it reaches, crossed one by one.

        Returns (times, segments, cycles, states, chirp): ``chirp`` is the
        :class:`~.chirp.ChirpSegments` of a gear set with displacement errors, else None.
        """
        dyn, sched, torque = self._dyn, self.schedule, self._torque
        S = sched.segments
        phase0 = self.phase
        flat = self._cycle * S + self._segment  # segments counted from cycle 0
        count = int(math.ceil(profile.total / sched.period)) * S + S + 1
        following = flat + 1 + np.arange(count)
        starts = (following // S) * sched.period + sched.boundaries[following % S]
        reached = starts <= phase0 + profile.total
        following, starts = following[reached], starts[reached]
        instants = profile.time_of(starts - phase0)
        times = np.concatenate([[0.0], instants])
        segs = np.concatenate([[self._segment], following % S]).astype(int)
        cycs = np.concatenate([[self._cycle], following // S]).astype(int)
        if self.excitation is not None:  # each segment's exciters at its own rate (.chirp)
            return times, segs, cycs, None, ChirpSegments(self, profile, times, segs)
        states = np.empty((times.size, self.modal_size), complex)
        z = states[0] = self._z
        for e in range(1, times.size):
            k = segs[e - 1]
            z = dyn.trans[k] @ (np.exp(dyn.lam[k] * (times[e] - times[e - 1])) * z) + dyn.trans_offset[k] * torque
            states[e] = z
        return times, segs, cycs, states, None

    def _profile_angles(self, profile: PhaseProfile, t: np.ndarray) -> np.ndarray:
        phase = self.phase + profile.phase_at(t)
        return 2 * math.pi * phase / self.gearset.geometry.ring_teeth

    def _angles(self, t: np.ndarray) -> np.ndarray:
        phase = self.phase + self._dyn.mesh_frequency * t
        return 2 * math.pi * phase / self.gearset.geometry.ring_teeth

    def _by_segment(self, times, event_times, event_segs):
        """Group instants by the segment of the event they follow: (k, rows, events)."""
        e = self._locate(times, event_times)
        seg = event_segs[e]
        for k in np.unique(seg):
            rows = np.nonzero(seg == k)[0]
            yield k, rows, e[rows]

    def _point_values(self, t, event_times, event_segs, event_states, duration) -> np.ndarray:
        dyn = self._dyn
        grid = uniform_grid(t)
        if grid is not None:
            values = grid_points(dyn, self._torque, *grid, t.size, duration, event_times, event_segs, event_states)
            if values is not None:
                return values
        out = np.empty((t.size, self.output_count))
        for k, rows, ev in self._by_segment(t, event_times, event_segs):
            lam = dyn.half_lam[k]
            z = event_states[ev][:, dyn.half_modes[k]] * np.exp((t[rows] - event_times[ev])[:, None] * lam)
            out[rows] = output_product(z, dyn.half_out[k], dyn.public_outputs).real + dyn.out_eq[k] * self._torque
        return out

    def _mean_values(self, edges, event_times, event_segs, event_states, duration) -> np.ndarray:
        dyn = self._dyn
        grid = uniform_grid(edges)
        if grid is not None:
            values = grid_means(dyn, self._torque, *grid, edges.size - 1, duration, event_times, event_segs, event_states)
            if values is not None:
                return values
        inner = event_times[(event_times > edges[0]) & (event_times < edges[-1])]
        cuts = np.union1d(edges, inner)
        starts, widths = cuts[:-1], np.diff(cuts)
        integral = np.empty((starts.size, self.output_count))
        for k, rows, ev in self._by_segment(starts, event_times, event_segs):
            lam = dyn.half_lam[k]
            a = starts[rows] - event_times[ev]
            grow_a = np.exp(a[:, None] * lam)
            # A piece ends where the next one of the same event starts: reuse its
            # exponential, and compute the rest (one per event) directly.
            grow_b = np.empty_like(grow_a)
            same = ev[1:] == ev[:-1]
            grow_b[:-1][same] = grow_a[1:][same]
            last = np.nonzero(np.append(~same, True))[0]
            grow_b[last] = np.exp((a[last] + widths[rows][last])[:, None] * lam)
            z = event_states[ev][:, dyn.half_modes[k]] * integrate_growth(grow_b - grow_a, lam, widths[rows][:, None])
            integral[rows] = output_product(z, dyn.half_out[k], dyn.public_outputs).real + widths[rows][:, None] * (dyn.out_eq[k] * self._torque)
        first = np.searchsorted(cuts, edges[:-1])
        return np.add.reduceat(integral, first, axis=0) / np.diff(edges)[:, None]

    def step(self, duration: float, input_speed: float, input_torque: float) -> np.ndarray:
        """:meth:`Engine.step <planetfmu.dynamics.engine.Engine.step>` on this track's modal data."""
        return self._step(duration, input_speed, input_torque, sums=False)[0]

    def step_with_sums(self, duration: float, input_speed: float, input_torque: float) -> tuple[np.ndarray, np.ndarray]:
        """:meth:`step`, and the means over the step of the summed sun-mesh and ring-mesh forces (N).

        The same end state and outputs as :meth:`step` (the same products in
        the same order).  Within a segment every mode evolves as exp(lam*t),
        so its integral over a piece is (z_end - z_start)/lam, from the states
        the step computes anyway; a mode with lam = 0 (an exciter at rest)
        integrates to width*z.
        """
        return self._step(duration, input_speed, input_torque, sums=True)

    def _step(self, duration: float, input_speed: float, input_torque: float, *, sums: bool) -> tuple:
        """One step: (outputs at its end, the mean force sums over it or None)."""
        _check_finite("duration", duration)
        if duration < 0:
            raise InputError(f"duration must be >= 0 s, got {duration!r}")
        self._hold_inputs(input_speed, input_torque)
        dyn, torque = self._dyn, self._torque
        f = dyn.mesh_frequency
        k, c, z = self._segment, self._cycle, self._z
        piece = None
        if sums:
            rows, static = dyn.force_sum_rows()
            if duration == 0:
                return self.outputs(), (rows[k] @ z).real + static[k] * torque
            scaled, resting = _sum_rows_over_lam(dyn)

            def piece(k, z, z_end, width):
                if resting[k]:
                    lam = dyn.lam[k]
                    integral = np.where(lam == 0, width * z, (z_end - z) / np.where(lam == 0, 1.0, lam))
                    return (rows[k] @ integral).real + static[k] * (torque * width)
                return (scaled[k] @ (z_end - z)).real + static[k] * (torque * width)

        total = 0.0
        if f == 0:
            z_end = np.exp(dyn.lam[k] * duration) * z
            if piece:
                total = piece(k, z, z_end, duration)
            z = z_end
        else:
            S = self.schedule.segments
            phase0 = self.phase
            end_phase = phase0 + f * duration
            k_next, c_next = (k + 1, c) if k + 1 < S else (0, c + 1)
            start_next = self._segment_start(c_next, k_next)
            if start_next > end_phase:
                key = (k, duration)
                grow = dyn.step_growth.get(key)
                if grow is None:
                    grow = np.exp(dyn.lam[k] * duration)
                    if len(dyn.step_growth) < _STEP_CACHE_SIZE:  # variable steps must not grow it
                        dyn.step_growth[key] = grow
                z_end = grow * z
                if piece:
                    total = piece(k, z, z_end, duration)
                z = z_end
            else:
                elapsed = (phase0 - self._segment_start(c, k)) / f
                while start_next <= end_phase:
                    width = dyn.durations[k] - elapsed
                    z_end = np.exp(dyn.lam[k] * width) * z  # to the segment's end, then across the switch
                    if piece:
                        total = total + piece(k, z, z_end, width)
                    z = dyn.trans[k] @ z_end + dyn.trans_offset[k] * torque
                    k, c, elapsed, last = k_next, c_next, 0.0, start_next
                    k_next, c_next = (k + 1, c) if k + 1 < S else (0, c + 1)
                    start_next = self._segment_start(c_next, k_next)
                width = duration - (last - phase0) / f
                z_end = np.exp(dyn.lam[k] * width) * z
                if piece:
                    total = total + piece(k, z, z_end, width)
                z = z_end
        self._segment, self._cycle, self._z = k, c, z
        self._advance_clock(f, duration)
        return (dyn.out_modal[k] @ z).real + dyn.out_eq[k] * torque, (total / duration if piece else None)

    def step_means(self, duration: float, input_speed: float, input_torque: float, intervals: int) -> np.ndarray:
        """:meth:`Engine.step_means <planetfmu.dynamics.engine.Engine.step_means>` on this track's modal data."""
        if isinstance(intervals, bool) or not isinstance(intervals, (int, np.integer)) or intervals < 1:
            raise InputError(f"intervals must be an integer >= 1, got {intervals!r}")
        require_positive("duration", duration, "s")
        self._hold_inputs(input_speed, input_torque)
        dyn, k, z = self._dyn, self._segment, self._z
        f = dyn.mesh_frequency
        S = self.schedule.segments
        k_next, c_next = (k + 1, self._cycle) if k + 1 < S else (0, self._cycle + 1)
        crosses = f > 0 and self._segment_start(c_next, k_next) <= self.phase + f * duration
        if crosses:
            return self._crossing_step_means(duration, intervals)
        key = (k, duration, intervals)
        kernels = dyn.mean_kernels.get(key)
        if kernels is None:
            lam = dyn.half_lam[k]
            width = duration / intervals
            starts = np.exp(np.outer(np.arange(intervals) * width, lam))
            if np.any(lam == 0):  # an exciter at rest (.excitation): its mean is its value
                growth = integrate_growth(np.expm1(lam * width), lam, width) / width
            else:
                growth = np.expm1(lam * width) / (lam * width)
            kernels = (starts * growth, np.exp(dyn.lam[k] * duration))
            if len(dyn.mean_kernels) < _STEP_CACHE_SIZE:
                dyn.mean_kernels[key] = kernels
        means = output_product(kernels[0] * z[dyn.half_modes[k]], dyn.half_out[k], dyn.public_outputs).real + dyn.out_eq[k] * self._torque
        self._z = kernels[1] * z
        self._advance_clock(f, duration)
        return means

    def _crossing_step_means(self, duration: float, intervals: int) -> np.ndarray:
        """:meth:`step_means` for a step with switching instants in it."""
        dyn, torque = self._dyn, self._torque
        times, segs, cycles, states = self._events(duration)
        edges, widths = _equal_intervals(duration, intervals)
        ends = np.concatenate((times[1:], (duration,)))
        # Each segment's share of every interval, all segments at once: integrate
        # its exponentials between the interval edges clipped to the segment.
        points = np.minimum(np.maximum(edges[None, :], times[:, None]), ends[:, None])
        pieces = points[:, 1:] - points[:, :-1]  # np.diff's own subtraction, without its overhead
        lam = dyn.pad_lam[segs]
        grow = np.exp((points - times[:, None])[:, :, None] * lam[:, None, :])
        gathered = states[np.arange(len(states))[:, None], dyn.pad_index[segs]]  # take_along_axis, directly
        if np.any(lam == 0):  # an exciter at rest (.excitation)
            integral = integrate_growth(grow[:, 1:] - grow[:, :-1], lam[:, None, :], pieces[:, :, None])
            modal = integral * (gathered * dyn.pad_weight[segs])[:, None, :]
        else:
            modal = (grow[:, 1:] - grow[:, :-1]) * (gathered * (dyn.pad_weight[segs] / lam))[:, None, :]
        total = output_product(modal, dyn.pad_out[segs], dyn.public_outputs).real.sum(axis=0)
        total += pieces.T @ (dyn.out_eq[segs] * torque)
        k = int(segs[-1])
        self._z = np.exp(dyn.lam[k] * (duration - times[-1])) * states[-1]
        self._segment, self._cycle = k, int(cycles[-1])
        self._advance_clock(dyn.mesh_frequency, duration)
        return total / widths

    def outputs(self) -> np.ndarray:
        """Outputs at the current instant, in the order of :func:`output_names`."""
        k = self._segment
        return (self._dyn.out_modal[k] @ self._z).real + self._dyn.out_eq[k] * self._torque


def _sum_rows_over_lam(dyn: SpeedDynamics) -> tuple[np.ndarray, np.ndarray]:
    """The force-sum rows divided by lam per segment ((2, modal) each; 0 where lam = 0), and which segments
    have a mode with lam = 0 (S,), built once: the integral of a piece is then one product with z_end - z."""
    cached = dyn.__dict__.get("_sum_rows_over_lam")
    if cached is None:
        rows, _ = dyn.force_sum_rows()
        lam = np.asarray(dyn.state_lam)  # per stiffness state, as the rows are kept
        zero = lam == 0
        inverse = np.where(zero, 0.0, 1.0 / np.where(zero, 1.0, lam))
        cached = (BySegment(rows.data * inverse[:, None, :], rows.index), zero.any(axis=1)[rows.index])
        dyn._sum_rows_over_lam = cached
    return cached


def _cycle_starts(dyn: SpeedDynamics, z: np.ndarray, cycles: int, torque: float) -> np.ndarray:
    """Modal states at ``cycles`` consecutive cycle starts from ``z`` (the first), (cycles, m).

    A long run (a batch record crosses thousands of cycles) advances
    CYCLE_BLOCK cycles per product with the cycle map's powers instead of one
    matrix-vector product per cycle; a few cycles take the plain recurrence.
    """
    starts = np.empty((cycles, z.size), complex)
    starts[0] = z
    # Forming the powers costs about CYCLE_BLOCK plain steps: worth it for a long run or once formed.
    if cycles <= _FEW_CYCLES or (cycles <= 4 * CYCLE_BLOCK and not dyn.has_cycle_powers()):
        for i in range(1, cycles):
            starts[i] = dyn.cycle_map @ starts[i - 1] + dyn.cycle_offset * torque
        return starts
    powers, offsets = dyn.cycle_powers()
    offsets = offsets * torque
    i = 0
    while i < cycles - 1:
        n = min(len(offsets), cycles - 1 - i)
        starts[i + 1 : i + 1 + n] = (powers[: n * z.size] @ starts[i]).reshape(n, z.size) + offsets[:n]
        i += n
    return starts


@functools.lru_cache(maxsize=8)
def _equal_intervals(duration: float, intervals: int) -> tuple[np.ndarray, np.ndarray]:
    """Edges (intervals + 1,) of ``intervals`` equal parts of ``duration`` (s) and their widths (intervals, 1),
    read-only: a stream's every step with a switching instant needs the same."""
    edges = np.arange(intervals + 1) * (duration / intervals)
    widths = np.diff(edges)[:, None]
    edges.setflags(write=False)
    widths.setflags(write=False)
    return edges, widths


def _cross(dyn: SpeedDynamics, k: int, z: np.ndarray, elapsed: float, torque: float) -> np.ndarray:
    """Carry modal state ``z``, ``elapsed`` s into segment ``k``, to the start of the next segment."""
    z = np.exp(dyn.lam[k] * (dyn.durations[k] - elapsed)) * z
    return dyn.trans[k] @ z + dyn.trans_offset[k] * torque


def _compensated_add(pair: tuple[float, float], increment: float) -> tuple[float, float]:
    """Neumaier summation step on (sum, error); the value is sum + error."""
    total, error = pair
    new = total + increment
    if abs(total) >= abs(increment):
        error += (total - new) + increment
    else:
        error += (increment - new) + total
    return new, error


def _check_finite(name: str, value) -> None:
    require_finite(name, value)


def _check_inputs(speed, torque) -> None:
    require_input_speed(speed)
    require_finite("input_torque", torque)


def check_advance(duration, speed, torque, sample_times, mean_edges, force_sums: bool = False):
    """The arguments of an ``advance`` call, checked: (speed, torque, sample_times, mean_edges).

    Raises
    ------
    InputError
        For a negative or non-finite step, invalid inputs (checked as given:
        True or "228.7" are no speeds), or invalid sample times or edges.
    """
    _check_finite("duration", duration)
    if duration < 0:
        raise InputError(f"duration must be >= 0 s, got {duration!r}")
    _check_inputs(speed, torque)
    sample_times, mean_edges = check_sampling(sample_times, mean_edges, duration)
    if force_sums and mean_edges is not None:
        raise InputError("give mean_edges or force_sums, not both")
    return float(speed), float(torque), sample_times, mean_edges


def check_sampling(sample_times, mean_edges, duration: float) -> tuple:
    """``sample_times`` or ``mean_edges`` of a call of ``duration`` (s), checked: (sample_times, mean_edges).

    Raises
    ------
    InputError
        If both are given, or either is not a valid array in [0, duration].
    """
    if sample_times is not None and mean_edges is not None:
        raise InputError("give either sample_times or mean_edges, not both")
    if sample_times is not None:
        sample_times = _check_times("sample_times", sample_times, duration, strict=False)
    if mean_edges is not None:
        mean_edges = _check_times("mean_edges", mean_edges, duration, strict=True)
    return sample_times, mean_edges


def _check_times(name: str, times, duration: float, *, strict: bool) -> np.ndarray:
    try:
        t = np.asarray(times, dtype=float).ravel()
    except (TypeError, ValueError):
        raise InputError(f"{name} must be an array of numbers (s), got {times!r}") from None
    if t.size == 0 or (strict and t.size < 2):
        raise InputError(f"{name} must hold at least {2 if strict else 1} value(s)")
    if not np.all(np.isfinite(t)):
        raise InputError(f"{name} must be finite")
    if t[0] < 0 or t[-1] > duration * (1 + 1e-12):
        raise InputError(f"{name} must lie in [0, duration] = [0, {duration!r}] s")
    t = np.minimum(t, duration)  # forgive the last ulp of a computed end time
    steps = np.diff(t)
    if np.any(steps <= 0 if strict else steps < 0):
        raise InputError(f"{name} must be {'increasing' if strict else 'non-decreasing'}")
    return t
