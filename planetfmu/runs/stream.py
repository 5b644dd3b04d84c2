"""One communication step at a time: the gearbox as a co-simulation component sees it.

:class:`GearboxStream` wraps an :class:`~planetfmu.dynamics.engine.Engine` for a
fixed-step master: each :meth:`GearboxStream.step` holds the inputs over the
step and returns the outputs at its end.

With ``antialias`` the outputs are acquired like :mod:`planetfmu.signals.acquisition`
does for a batch record, but causally: exact interval means at L times the
communication rate, then the same FIR, one output per step.  A causal
linear-phase filter delays by half its length, so the outputs after the step
ending at t describe the instant t - D*h (D = ``delay_steps``, 17), and the
carrier angle is delayed alike so that a sensor downstream stays consistent.
On the first step the stream learns h and fills the filter from the settled
state 2*D steps earlier (inputs held at their first values), so every output
is valid.  A master that labels the outputs after step k with
t_k + h - D*h, and runs D steps past its end, gets exactly the batch record
of :func:`planetfmu.runs.batch.simulate` (for the default periodic start: a
``static`` or ``rest`` start state applies where each path's engine starts,
2*D steps before t = 0 here, D steps before in the batch record).

With ``frame_size`` K > 1 every step returns a :class:`StreamFrame` of K
samples, sample k (k = 1..K) at t + k*h/K for the step [t, t + h]: point
values at those instants, or the acquisition at the sample rate K/h, whose
delay is then D samples of h/K (sample k describes t + k*h/K - D*h/K; the
filter is filled from the settled state 2*D samples, 2*D*h/K, earlier).
The frame's scalar carrier angle and speed are those at t + h, undelayed.
``frame_size=1`` (the default) keeps the interface of :class:`StreamOutputs`,
whose carrier angle and speed are delayed like the values (docs/time.md,
"Frames").

A refused step (invalid step size or inputs, a changed step size with
antialias, a step from another instant than the stream's own time) raises
:class:`~planetfmu.errors.InputError` and changes nothing: the stream then
goes on exactly as if the call had not been made.
"""

from __future__ import annotations

import math
from collections import deque

import numpy as np

from ..config import GearSet
from ..config.checks import require_finite, require_positive
from ..dynamics.channels import FIXED_FRAME, ChannelLayout
from ..dynamics.engine import Engine
from ..dynamics.flanges import FlangeMap
from ..dynamics.housing import fixed_frame_acceleration, one_row, rows_at_one_speed
from ..dynamics.kinematics import carrier_speed, kinematics
from ..errors import InputError
from ..signals.acquisition import AntiAliasFilter, Decimator

__all__ = ["GearboxStream", "StreamFrame", "StreamOutputs"]


class StreamOutputs:
    """Outputs of one step: carrier angle (rad), carrier speed (rad/s), channels.

    ``fixed``: the ring's acceleration in the fixed frame, x and y (m/s^2;
    :mod:`planetfmu.dynamics.housing`), of the same instant as ``values``.
    ``sun_torque`` and ``ring_torque`` (N*m): the flange torques, the step's
    means, never delayed (:class:`~planetfmu.dynamics.flanges.FlangeMap`);
    before the first step the values at the instant.
    """

    __slots__ = ("carrier_angle", "carrier_speed", "values", "fixed", "sun_torque", "ring_torque")

    def __init__(self, carrier_angle: float, carrier_speed: float, values: np.ndarray, fixed: np.ndarray | None = None,
                 *, torques: tuple[float, float]):
        self.carrier_angle = carrier_angle
        self.carrier_speed = carrier_speed
        self.values = values
        self.fixed = fixed
        self.sun_torque, self.ring_torque = torques


class StreamFrame:
    """Outputs of one step of a stream with ``frame_size`` K: K samples and the end-of-step state.

    Attributes
    ----------
    values : ndarray (K, channels)
        Channels in :class:`~planetfmu.dynamics.channels.ChannelLayout`
        order (m/s^2, N): sample k (k = 1..K) of the step [t, t + h] at
        t + k*h/K, or with antialias the acquisition describing
        t + k*h/K - D*h/K (D = :attr:`GearboxStream.delay_samples`).
    carrier_angle_frame : ndarray (K,)
        Carrier angle at each sample's instant, delayed like ``values`` (rad).
    carrier_angle : float
        Carrier angle at t + h (rad); undelayed for K > 1, delayed like the
        values for K = 1 with antialias (today's :class:`StreamOutputs`).
    carrier_speed : float
        Carrier speed at t + h (rad/s); delayed alike only for K = 1.
    fixed : ndarray (K, 2)
        The ring's acceleration in the fixed frame, x and y (m/s^2;
        :mod:`planetfmu.dynamics.housing`), sample by sample like ``values``.
    sun_torque, ring_torque : float
        The flange torques, means over the step, never delayed (N*m).
    """

    __slots__ = ("values", "carrier_angle_frame", "carrier_angle", "carrier_speed", "fixed", "sun_torque", "ring_torque")

    def __init__(self, values: np.ndarray, carrier_angle_frame: np.ndarray, carrier_angle: float, carrier_speed: float,
                 fixed: np.ndarray | None = None, *, torques: tuple[float, float]):
        self.values = values
        self.carrier_angle_frame = carrier_angle_frame
        self.carrier_angle = carrier_angle
        self.carrier_speed = carrier_speed
        self.fixed = fixed
        self.sun_torque, self.ring_torque = torques

    @classmethod
    def from_outputs(cls, outputs: StreamOutputs) -> "StreamFrame":
        """The frame of one sample holding ``outputs`` (K = 1), its scalars as they are."""
        fixed = None if outputs.fixed is None else np.asarray(outputs.fixed)[None, :]
        return cls(outputs.values[None, :], np.array([outputs.carrier_angle]), outputs.carrier_angle, outputs.carrier_speed,
                   fixed, torques=(outputs.sun_torque, outputs.ring_torque))


class GearboxStream:
    """Stateful gearbox for a fixed-step master.

    Parameters
    ----------
    gearset : GearSet
    antialias : bool
        Acquire the outputs (anti-aliased, delayed by ``delay_steps``) instead
        of returning point values.
    input_speed, input_torque : float, optional
        Initial inputs (rad/s, N*m); default the operating point.
    start : {"periodic", "static", "rest"}
        Initial state of the engine.
    start_time : float
        Time of the initial state (s), default 0; the carrier angle is 0
        there.  Only :attr:`time` depends on it: the dynamics are time-invariant.
    frame_size : int
        Samples per step K (-), an integer >= 1.  K = 1 (default): :meth:`step`
        returns :class:`StreamOutputs` at the step's end; K > 1: a
        :class:`StreamFrame` of K samples at the sample rate K/h.
    exact_speed : bool
        Decompose the model at every distinct input speed instead of
        interpolating while the speed changes (default False; see
        :class:`~planetfmu.dynamics.engine.Engine`).

    Raises
    ------
    InputError
        For an invalid ``start``, initial input, ``start_time`` or
        ``frame_size``, or an operating point the engine refuses.
    ConfigError
        If the engine cannot model the gear set.
    """

    def __init__(
        self,
        gearset: GearSet,
        *,
        antialias: bool = False,
        input_speed: float | None = None,
        input_torque: float | None = None,
        start: str = "periodic",
        start_time: float = 0.0,
        frame_size: int = 1,
        exact_speed: bool = False,
    ):
        self._time = require_finite("start_time", start_time)
        self.frame_size = _check_frame_size(frame_size)
        self.gearset = gearset
        self.antialias = bool(antialias)
        self._start = start
        self.engine = Engine(
            gearset, start=start, input_speed=input_speed, input_torque=input_torque, exact_speed=exact_speed,
            ring_motion=True,  # the ring's motion for the fixed-frame acceleration (.housing)
        )
        self._public = ChannelLayout(gearset.geometry.planets).count  # the engine's public channels
        self._step_size: float | None = None  # fixed by the first step with antialias
        self._intervals = 0
        self._fir: Decimator | None = None
        self._fixed_fir: Decimator | None = None  # the fixed-frame acceleration's own (the public channels' stays)
        self._history: deque[tuple[float, float]] = deque()  # (angle, carrier speed) at step ends (K = 1)
        self._angles = np.zeros(0)  # K > 1 with antialias: angles of the last D sample instants (rad)
        self._last_speed = (float("nan"), float("nan"))  # (input speed, carrier speed) cache
        self._flanges = FlangeMap(gearset)
        self._grid: tuple = (None, None)  # a step's key and its per-run constants (._step_grid)
        self._turns: tuple = (None, None)  # (grid key, carrier speed) and the turns at the centres (._centre_turns)

    @property
    def time(self) -> float:
        """End of the last step (s): ``start_time``, then the caller's clock plus the step."""
        return self._time

    @property
    def delay_samples(self) -> int:
        """Samples (of h/K) by which the values lag: D = 17 with anti-aliasing, else 0 (-)."""
        return AntiAliasFilter(1.0).delay_samples if self.antialias else 0

    @property
    def delay_steps(self) -> int | float:
        """Steps by which the outputs lag (-): D (an int) for K = 1, D/K (a float) for K > 1, 0 without anti-aliasing."""
        if self.frame_size == 1:
            return self.delay_samples
        return self.delay_samples / self.frame_size

    def get_state(self) -> dict:
        """Time, engine, filter and delay line as plain JSON-ready values (for FMU state).

        For K = 1 the format is unchanged; K > 1 adds ``frame_size`` and
        ``angles`` (the delayed sample angles) instead of ``history``.
        """
        state = {
            "time": self._time,
            "engine": self.engine.get_state(),
            "step_size": self._step_size,
            "fir": None if self._fir is None else self._fir.get_state(),
        }
        if self._fixed_fir is not None:
            state["fixed_fir"] = self._fixed_fir.get_state()
        if self.frame_size == 1:
            state["history"] = [list(item) for item in self._history]
        else:
            state["frame_size"] = self.frame_size
            state["angles"] = self._angles.tolist()
        return state

    @staticmethod
    def saved_inputs(state: dict) -> tuple[float, float]:
        """Input speed (rad/s) and torque (N*m) held in a state from :meth:`get_state`.

        Raises
        ------
        InputError
            If ``state`` is not a stream state.
        """
        try:
            engine_state = state["engine"]
        except (KeyError, TypeError) as error:
            raise InputError(f"not a stream state: {error!r}") from None
        return Engine.saved_inputs(engine_state)

    def set_state(self, state: dict) -> None:
        """Restore :meth:`get_state` of a stream of the same gear set and antialias setting.

        Raises
        ------
        InputError
            If ``state`` does not fit this stream; the stream is then unchanged.
        """
        K = self.frame_size
        try:
            time = require_finite("time", state["time"])
            step_size, fir_state, engine_state = state["step_size"], state["fir"], state["engine"]
            frame_size = state.get("frame_size", 1)
            if frame_size != K:
                raise InputError(f"the state belongs to a stream of frame_size {frame_size!r}, this one's is {K}")
            if K == 1:
                history = [(float(angle), float(speed)) for angle, speed in state["history"]]
            else:
                angles = np.array([float(angle) for angle in state["angles"]])
        except InputError:
            raise
        except (KeyError, TypeError, ValueError) as error:
            raise InputError(f"not a gearbox stream state: {error}") from None
        if (step_size is None) != (fir_state is None) or (fir_state is not None and not self.antialias):
            raise InputError("the state belongs to a stream of another antialias setting")
        fir, fixed_fir, intervals = None, None, 0
        if fir_state is not None:
            step_size = _check_step(step_size)
            design = AntiAliasFilter(K / step_size)
            D = design.delay_samples
            if K == 1 and len(history) != D + 1:
                raise InputError(
                    f"gearbox stream state: history must hold the {D + 1} angles of the "
                    f"acquisition's delay line, got {len(history)}"
                )
            if K > 1 and angles.size != D:
                raise InputError(
                    f"gearbox stream state: angles must hold the {D} sample angles of the "
                    f"acquisition's delay line, got {angles.size}"
                )
            fir, intervals = Decimator(design, self._public), design.oversampling
            fir.set_state(fir_state)
            fixed_fir = Decimator(design, len(FIXED_FRAME))
            if "fixed_fir" not in state:
                raise InputError("gearbox stream state: it holds no fixed_fir (the fixed-frame acceleration's filter)")
            fixed_fir.set_state(state["fixed_fir"])
        elif K > 1 and angles.size != 0:
            raise InputError(f"gearbox stream state: angles must be empty before the acquisition starts, got {angles.size}")
        # The last check: Engine.set_state leaves the engine as it was if it refuses.
        self.engine.set_state(engine_state)
        self._time, self._step_size, self._intervals, self._fir = time, step_size, intervals, fir
        self._fixed_fir = fixed_fir
        if K == 1:
            self._history = deque(history, maxlen=self.delay_steps + 1 if fir is not None else None)
        else:
            self._angles = angles

    def _carrier_speed(self, input_speed: float) -> float:
        if input_speed != self._last_speed[0]:
            self._last_speed = (input_speed, float(carrier_speed(self.gearset, input_speed)))
        return self._last_speed[1]

    def outputs(self) -> StreamOutputs:
        """Point values at the current instant (before the first step, also with antialias)."""
        engine = self.engine
        speed = carrier_speed(self.gearset, engine.input_speed)
        values = engine.outputs()
        fixed = fixed_frame_acceleration(values, engine.carrier_angle, speed)
        torques = self._flanges.torques(self._flanges.sums(values), 0.0)
        return StreamOutputs(engine.carrier_angle, speed, values[: self._public], fixed, torques=torques)

    def step_frame(self, step_size: float, input_speed: float, input_torque: float, *, at: float | None = None) -> StreamFrame:
        """:meth:`step`, always as a :class:`StreamFrame` (for K = 1 one sample, scalars as in :class:`StreamOutputs`)."""
        out = self.step(step_size, input_speed, input_torque, at=at)
        return StreamFrame.from_outputs(out) if self.frame_size == 1 else out

    def step(
        self, step_size: float, input_speed: float, input_torque: float, *, at: float | None = None
    ) -> StreamOutputs | StreamFrame:
        """Hold the inputs (rad/s, N*m) over ``step_size`` (s) and return the outputs.

        For ``frame_size`` K = 1 a :class:`StreamOutputs` at the step's end
        (delayed by D steps with antialias); for K > 1 a :class:`StreamFrame`
        of K samples at t + k*h/K (delayed by D samples of h/K with
        antialias) and the undelayed carrier angle and speed at t + h.

        Parameters
        ----------
        step_size : float
            Step (s), finite and > 0; with antialias it must stay the first
            step's (to 1e-9 of it: nanosecond masters round it by an ulp).
        input_speed, input_torque : float
            Inputs held over the step (rad/s, N*m).
        at : float, optional
            The caller's time at the start of the step (s).  It must be
            :attr:`time` (to a few ulps and 1e-9 of the step, so that masters
            counting k*h or adding h agree); the step then ends at
            ``at + step_size``.  Default: :attr:`time`.

        Raises
        ------
        InputError
            For invalid inputs, a step size that is not finite and > 0 or
            (with antialias) differs from the first one, an operating point
            the engine refuses, or an ``at`` that is not :attr:`time`.  The
            stream is then unchanged.
        """
        step_size = _check_step(step_size)
        start = self._time if at is None else self._check_time(at, step_size)
        if self.frame_size > 1:
            out = self._step_frame(step_size, input_speed, input_torque)
        elif not self.antialias:
            engine = self.engine
            previous = engine.input_speed
            values, sums = engine.step_with_sums(step_size, input_speed, input_torque)
            speed, angle = self._carrier_speed(engine.input_speed), engine.carrier_angle
            fixed = one_row(values, angle, speed)  # floats already: fixed_frame_acceleration's fast path
            torques = self._torques(sums, (previous, engine.input_speed), step_size)
            out = StreamOutputs(angle, speed, values[: self._public], fixed, torques=torques)
        elif self._step_size is None:
            out = self._begin_acquisition(step_size, input_speed, input_torque)
        elif abs(step_size - self._step_size) > 1e-9 * self._step_size:
            raise InputError(
                f"step size must stay {self._step_size!r} s with anti-aliasing on (the filter is designed for it), "
                f"got {step_size!r}"
            )
        else:
            out = self._acquire(
                self.engine, (self._fir, self._fixed_fir), self._history, self._step_size, self._intervals,
                input_speed, input_torque,
            )
        self._time = start + step_size
        return out

    def _step_frame(self, step_size: float, input_speed, input_torque) -> StreamFrame:
        """One step of K > 1 samples; the caller advances the clock."""
        if not self.antialias:
            times = self._step_grid(0, step_size)["times"]
            engine = self.engine
            previous = engine.input_speed
            samples, sums = engine.advance(step_size, input_speed, input_torque, sample_times=times, force_sums=True)
            speed = self._carrier_speed(engine.input_speed)
            fixed = rows_at_one_speed(samples.values, samples.carrier_angle, speed)
            return StreamFrame(
                samples.values[:, : self._public], samples.carrier_angle, engine.carrier_angle, speed, fixed,
                torques=self._torques(sums, (previous, engine.input_speed), step_size),
            )
        if self._step_size is None:
            return self._begin_frames(step_size, input_speed, input_torque)
        if abs(step_size - self._step_size) > 1e-9 * self._step_size:
            raise InputError(
                f"step size must stay {self._step_size!r} s with anti-aliasing on (the filter is designed for it), "
                f"got {step_size!r}"
            )
        frame, self._angles = self._acquire_frame(
            self.engine, (self._fir, self._fixed_fir), self._angles, self._step_size, self._intervals, input_speed,
            input_torque,
        )
        return frame

    def _settled_acquisition(self, sample_rate: float, sample: float, input_speed, input_torque):
        """The filter for ``sample_rate`` (Hz), a fresh engine and its two decimators (channels, fixed frame), built aside.

        The engine restarts 2*D samples of ``sample`` (s) before the current
        phase, settled on the first inputs, so that the filter holds real
        history from the first output on.
        """
        speed = require_finite("input_speed", input_speed)
        require_finite("input_torque", input_torque)
        design = AntiAliasFilter(sample_rate)
        f_mesh = kinematics(self.gearset, speed).mesh_frequency_hz
        engine = Engine(
            self.gearset,
            start=self._start,
            input_speed=input_speed,
            input_torque=input_torque,
            mesh_phase=self.engine.phase - f_mesh * 2 * design.delay_samples * sample,
            exact_speed=self.engine.exact_speed,
            ring_motion=True,
        )
        return design, engine, (Decimator(design, self._public), Decimator(design, len(FIXED_FRAME)))

    def _begin_frames(self, step_size: float, input_speed, input_torque) -> StreamFrame:
        # As _begin_acquisition, in samples of h/K: built aside, kept once the first step succeeded.
        K = self.frame_size
        sample = step_size / K
        design, engine, fir = self._settled_acquisition(K / step_size, sample, input_speed, input_torque)
        D, L = design.delay_samples, design.oversampling
        angles = np.empty(2 * D)
        omega = self._carrier_speed(float(input_speed))
        centres = (np.arange(L) + 0.5) * (sample / L)
        for j in range(2 * D):  # 2*D samples fill the filter; their one output is not needed
            start_angle = engine.carrier_angle
            means = engine.step_means(sample, input_speed, input_torque, L)
            fir[0].push(means[:, : self._public])
            fir[1].push(rows_at_one_speed(means, start_angle + omega * centres, omega))
            angles[j] = engine.carrier_angle
        # The fresh engine was settled at the new speed: the inertial torque is the step from the stream's.
        frame, angles = self._acquire_frame(
            engine, fir, angles[D:], step_size, L, input_speed, input_torque, previous=self.engine.input_speed
        )
        self.engine, (self._fir, self._fixed_fir), self._angles = engine, fir, angles
        self._step_size, self._intervals = step_size, L
        return frame

    def _acquire_frame(self, engine, fir, angles, step_size, intervals, input_speed, input_torque, previous=None):
        """One acquisition step of K samples: (frame, the D sample angles still to report).

        Only the engine can refuse, before it changes anything; ``fir`` (the
        channels' and the fixed frame's decimators) is pushed only after it
        succeeded and ``angles`` is not modified.
        """
        K = self.frame_size
        start_angle = engine.carrier_angle
        previous = engine.input_speed if previous is None else previous  # the sun speed before the step (rad/s)
        grid = self._step_grid(intervals, step_size)
        # advance() with interval edges, not step_means(): with L*K intervals over
        # several switching instants its per-segment path is ~50 times faster.
        samples = engine.advance(step_size, input_speed, input_torque, mean_edges=grid["edges"])
        means = samples.values
        sums = self._flanges.sums(grid["widths"] @ means / step_size)
        torques = self._torques(sums, (previous, engine.input_speed), step_size)
        speed = self._carrier_speed(engine.input_speed)
        # Each internal mean rotated by the carrier angle at its centre, before the FIR (.housing).
        fixed_means = rows_at_one_speed(means, samples.carrier_angle, speed)
        new = np.empty(K)
        new[:-1] = start_angle + speed * grid["offsets"]
        new[-1] = engine.carrier_angle
        values = fir[0].push(means[:, : self._public])
        fixed = fir[1].push(fixed_means)
        line = np.concatenate([angles, new])
        # The filter's centre is D samples back: report the angles of those instants.
        return StreamFrame(values, line[:K], engine.carrier_angle, speed, fixed, torques=torques), line[K:]

    def _check_time(self, at, step_size: float) -> float:
        at = require_finite("communication point", at)
        tolerance = 64 * math.ulp(max(abs(self._time), abs(at))) + 1e-9 * step_size
        if abs(at - self._time) > tolerance:
            raise InputError(
                f"communication point must be the end of the last step, {self._time!r} s, got {at!r} s "
                f"(a step was skipped or repeated; restore an FMU state to go back)"
            )
        return at

    def _begin_acquisition(self, step_size: float, input_speed, input_torque) -> StreamOutputs:
        # Everything is built aside and kept only once the whole first step succeeded.
        design, engine, fir = self._settled_acquisition(1.0 / step_size, step_size, input_speed, input_torque)
        D, intervals = design.delay_samples, design.oversampling
        history: deque[tuple[float, float]] = deque(maxlen=D + 1)
        for _ in range(2 * D):  # the first 2*D - 1 fill the filter, the last output is not needed
            self._acquire(engine, fir, history, step_size, intervals, input_speed, input_torque)
        out = self._acquire(
            engine, fir, history, step_size, intervals, input_speed, input_torque, previous=self.engine.input_speed
        )  # the fresh engine was settled at the new speed: the inertial torque is the step from the stream's
        self.engine, (self._fir, self._fixed_fir), self._history = engine, fir, history
        self._step_size, self._intervals = step_size, intervals
        return out

    def _acquire(
        self, engine, fir, history, step_size, intervals, input_speed, input_torque, previous=None
    ) -> StreamOutputs | None:
        """One acquisition step of ``engine`` into ``fir`` (the channels' and the fixed frame's decimators) and
        ``history``; None while the filter fills.

        Only the engine can refuse (invalid inputs), and it does so before it
        changes anything, so a refused step leaves all three as they were.
        """
        start_angle = engine.carrier_angle
        previous = engine.input_speed if previous is None else previous  # the sun speed before the step (rad/s)
        means = engine.step_means(step_size, input_speed, input_torque, intervals)
        omega = self._carrier_speed(engine.input_speed)
        history.append((engine.carrier_angle, omega))
        values = fir[0].push(means[:, : self._public])
        # Each internal mean rotated by the carrier angle at its centre, before the FIR (.housing).
        centres = start_angle + self._centre_turns(intervals, step_size, omega)
        fixed = fir[1].push(rows_at_one_speed(means, centres, omega))
        if values.shape[0] == 0:
            return None
        # The filter's centre is D steps back: report that instant's angle and speed; the torques are this step's.
        angle, speed = history[0]
        sun, ring = self._flanges.sums(means.sum(axis=0)).tolist()
        # The step's mean (equal intervals), in floats: the same division as numpy's, without its call.
        torques = self._torques((sun / intervals, ring / intervals), (previous, engine.input_speed), step_size)
        return StreamOutputs(angle, speed, values[0], fixed[0], torques=torques)

    def _step_grid(self, intervals: int, step_size: float) -> dict:
        """A step's instants from its start, kept for the run's one step (s; read-only arrays).

        ``times``: the K sample instants k*h/K (the last one the step's end
        exactly) and ``offsets``, the first K - 1 of them; with ``intervals``
        L > 0 also ``centres``, the centres of the step's L equal
        acquisition intervals (K = 1), and ``edges`` and ``widths``, those of
        its L*K equal intervals (the last edge the step's end exactly).
        L = 0 (point values) leaves those out: a master may vary the step.
        """
        key = (intervals, step_size)
        if self._grid[0] != key:
            K = self.frame_size
            times = np.arange(1, K + 1) * (step_size / K)
            times[-1] = step_size
            grid = {"times": times, "offsets": times[:-1]}
            if intervals:
                edges = np.arange(intervals * K + 1) * (step_size / (intervals * K))
                edges[-1] = step_size
                grid.update(centres=(np.arange(intervals) + 0.5) * (step_size / intervals), edges=edges, widths=np.diff(edges))
            for array in grid.values():
                array.setflags(write=False)  # passed to the engine every step: nobody may change them
            self._grid = (key, grid)
        return self._grid[1]

    def _centre_turns(self, intervals: int, step_size: float, omega: float) -> np.ndarray:
        """The carrier's turn from a step's start to its intervals' centres at ``omega`` (rad/s): rad, kept
        while the speed is held (the same products as every step's)."""
        key = (intervals, step_size, omega)
        if self._turns[0] != key:
            self._turns = (key, omega * self._step_grid(intervals, step_size)["centres"])
        return self._turns[1]

    def _torques(self, force_sums, speeds: tuple[float, float], step_size: float) -> tuple[float, float]:
        """(sun_torque, ring_torque) of a step (N*m) from its mean force sums (N) and the sun speeds before and in it (rad/s)."""
        return self._flanges.torques(force_sums, (speeds[1] - speeds[0]) / step_size)


def _check_frame_size(frame_size) -> int:
    """``frame_size`` (-) as an int, or InputError unless it is an integer >= 1."""
    if isinstance(frame_size, bool) or not isinstance(frame_size, (int, np.integer)) or frame_size < 1:
        raise InputError(f"frame_size must be an integer >= 1 (samples per step), got {frame_size!r}")
    return int(frame_size)


def _check_step(step_size) -> float:
    """``step_size`` (s) as a float, or InputError unless it is a finite number > 0."""
    return require_positive("step size", step_size, "s")
