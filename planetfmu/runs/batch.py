"""Library-level runs: engine, acquisition and transducer into sampled records.

:func:`iter_simulation` yields the record in chunks (memory bounded by the
chunk, for long runs written straight to CSV); :func:`simulate` joins them.

Sampling: output instants are t_k = k/fs, k = 0..K-1 (computed as k/fs, never
by repeated addition).  Inputs are sampled at t_k and held over [t_k, t_k+1/fs)
(see :mod:`planetfmu.runs.inputs`).  With ``antialias`` (default) every engine
channel goes through :mod:`planetfmu.signals.acquisition`; otherwise it is point
sampled at t_k, as the value at the end of the step [t_{k-1}, t_k] (a sample
exactly at a switching instant takes the stiffness that starts there).  The
carrier angle is exact at t_k, and the transducer model
(:mod:`planetfmu.signals.sensor`) combines the sampled channels at t_k.
"""

from __future__ import annotations

from collections.abc import Iterator
import numpy as np

from ..signals.acquisition import AntiAliasFilter, Decimator
from ..config import GearSet
from ..config.checks import require_positive
from ..dynamics.channels import FIXED_FRAME, ChannelLayout
from ..dynamics.engine import START_STATES, Engine
from ..dynamics.housing import fixed_frame_acceleration
from .defaults import DEFAULT_REVOLUTIONS, DEFAULT_SAMPLE_RATE

# Beyond this a record is a typo (a step of 1e-300 s), not a run: 1e12 samples are 8 TB per channel.
MAX_SAMPLES = 1e12
from .record import Record
from ..errors import InputError
from .inputs import InputSchedule
from ..dynamics.kinematics import carrier_speed, kinematics
from ..signals.sensor import COUPLINGS, coupled_vibrations, modulation_functions, projections, sensor_signal

__all__ = [
    "simulate",
    "iter_simulation",
    "record_length",
    "prepare_run",
    "DEFAULT_REVOLUTIONS",
    "DEFAULT_SAMPLE_RATE",
]

_CHUNK_SAMPLES = 8192
# Runs of equal inputs shorter than this many samples are joined into one engine call.
_SHORT_RUN = 8


def record_length(
    gearset: GearSet,
    *,
    duration: float | None = None,
    revolutions: float | None = None,
    sample_rate: float = DEFAULT_SAMPLE_RATE,
    inputs: InputSchedule | None = None,
) -> int:
    """Number of samples K of a run (-).

    ``revolutions`` counts carrier revolutions at the initial speed; the
    default is 16 revolutions.  Giving both ``duration`` (s) and
    ``revolutions`` is an error.
    """
    sample_rate = require_positive("sample_rate", sample_rate)
    if duration is not None and revolutions is not None:
        raise InputError("give either duration or revolutions, not both")
    if duration is None:
        revolutions = DEFAULT_REVOLUTIONS if revolutions is None else require_positive("revolutions", revolutions)
        speed = gearset.operation.input_speed if inputs is None else float(inputs.at(0.0)[0][()])
        f_carrier = kinematics(gearset, speed).carrier_frequency_hz
        if f_carrier <= 0:
            raise InputError("revolutions need a non-zero initial input_speed; give a duration instead")
        duration = revolutions / f_carrier
    else:
        duration = require_positive("duration", duration)
    product = duration * sample_rate
    if not product <= MAX_SAMPLES:  # also catches an overflow to inf
        raise InputError(
            f"the record would hold {product:.3g} samples: duration x sample_rate must be at most {MAX_SAMPLES:.0e} "
            f"(duration {duration:g} s, sample_rate {sample_rate:g} Hz)"
        )
    samples = int(round(product))
    if samples < 2:
        raise InputError(
            f"the record would hold {samples} sample(s): duration x sample_rate must be at least 2 "
            f"(duration {duration:g} s, sample_rate {sample_rate:g} Hz)"
        )
    return samples


def prepare_run(
    gearset: GearSet,
    *,
    duration: float | None,
    revolutions: float | None,
    sample_rate: float,
    coupling: str,
    inputs: InputSchedule | None,
    chunk_samples: int,
    linear_inputs: bool = False,
) -> tuple[InputSchedule, int, float]:
    """Check the options every runner shares; returns (inputs, samples K, fs in Hz).

    ``linear_inputs``: the runner can ramp the speed within a step (the
    library can, the FMUs cannot).

    Raises
    ------
    InputError
        Listing every invalid option.
    """
    problems = []
    if coupling not in COUPLINGS:
        problems.append(f"coupling must be one of {', '.join(COUPLINGS)}, got {coupling!r}")
    if isinstance(chunk_samples, bool) or not isinstance(chunk_samples, int) or chunk_samples < 1:
        problems.append(f"chunk_samples must be a positive integer, got {chunk_samples!r}")
    if problems:
        raise InputError("; ".join(problems))
    inputs = inputs or InputSchedule.from_gearset(gearset)
    if inputs.interpolation != "hold" and not linear_inputs:
        raise InputError(
            "inputs with interpolation 'linear' need a speed ramp within each step, which the FMUs cannot take "
            "(pythonfmu refuses FMI input derivatives; docs/fmu.md): give interpolation 'hold', or run the library"
        )
    total = record_length(gearset, duration=duration, revolutions=revolutions, sample_rate=sample_rate, inputs=inputs)
    return inputs, total, float(sample_rate)


def sample_progress(total: int, description: str, enabled: bool):
    """A progress bar over ``total`` samples, shown only if the run takes over 2 s.

    tqdm is imported here, not at module level, so FMUs that bundle this
    module need not have it.
    """
    from tqdm import tqdm

    return tqdm(total=total, unit="sample", unit_scale=True, delay=2.0, desc=description, leave=False, disable=not enabled)


def simulate(gearset: GearSet, **options) -> Record:
    """Run the gear set and return the whole record.

    Takes the keyword arguments of :func:`iter_simulation`.
    """
    return Record.concatenate(list(iter_simulation(gearset, **options)))


def iter_simulation(
    gearset: GearSet,
    *,
    duration: float | None = None,
    revolutions: float | None = None,
    sample_rate: float = DEFAULT_SAMPLE_RATE,
    coupling: str = "paper",
    antialias: bool = True,
    inputs: InputSchedule | None = None,
    start: str = "periodic",
    chunk_samples: int = _CHUNK_SAMPLES,
    progress: bool = False,
    exact_speed: bool = False,
    fixed_frame: bool = True,
) -> Iterator[Record]:
    """Run the gear set and yield its record in chunks of ``chunk_samples``.

    Parameters
    ----------
    gearset : GearSet
        Gear set, operating point and transducer.
    duration : float, optional
        Record length (s); or
    revolutions : float, optional
        Record length in carrier revolutions at the initial speed (default 16).
    sample_rate : float
        Output sample rate fs (Hz), default 50 kHz.
    coupling : {"paper", "per-planet"}
        What eq. (3) modulates (see :mod:`planetfmu.signals.sensor`).
    antialias : bool
        Anti-aliased acquisition (default) or plain point samples.
    inputs : InputSchedule, optional
        Time-varying speed and torque; default the gear set's operating point.
    start : {"periodic", "static", "rest"}
        Initial state of the engine (see :class:`Engine`).
    chunk_samples : int
        Samples per yielded chunk.
    progress : bool
        Show a progress bar (tqdm) if the run takes more than two seconds.
    exact_speed : bool
        Decompose the model at every distinct input speed instead of
        interpolating while the speed changes (default False; see
        :class:`~planetfmu.dynamics.engine.Engine` and docs/time.md).
    fixed_frame : bool
        Record the ring's acceleration in the fixed frame,
        ``ring_acc_fixed_x/y`` (m/s^2; default True).  False leaves them out
        (the record's fields are then None) and skips the four ring-motion
        channels and the second decimator they need: about a quarter of an
        acquisition run's time.  Every other column is bit for bit the same.

    Raises
    ------
    InputError
        For invalid options; ConfigError never (the gear set is valid).
    """
    if start not in START_STATES:
        raise InputError(f"start must be one of {', '.join(START_STATES)}, got {start!r}")
    inputs, total, sample_rate = prepare_run(
        gearset, duration=duration, revolutions=revolutions, sample_rate=sample_rate,
        coupling=coupling, inputs=inputs, chunk_samples=chunk_samples, linear_inputs=True,
    )
    if not isinstance(fixed_frame, (bool, np.bool_)):
        raise InputError(f"fixed_frame must be True or False, got {fixed_frame!r}")
    fixed_frame = bool(fixed_frame)
    runner = _Run(gearset, inputs, sample_rate, antialias, start, total, exact_speed, fixed_frame)
    with sample_progress(total, "simulate", progress) as bar:
        for first in range(0, total, chunk_samples):
            count = min(chunk_samples, total - first)
            angles, values, speed, torque, fixed = runner.chunk(first, count)
            yield _record(gearset, coupling, first, count, sample_rate, angles, values, speed, torque, fixed)
            bar.update(count)


def _record(gearset, coupling, first, count, sample_rate, angles, values, speed, torque, fixed=None) -> Record:
    layout = ChannelLayout(gearset.geometry.planets)
    planets, sensor = gearset.planet_angles(), gearset.sensor
    mf = modulation_functions(angles, planets, sensor)
    vibrations = coupled_vibrations(coupling, values[:, layout.ring_acc_y], values[:, layout.v])
    signal = sensor_signal(mf, vibrations, sensor, projections(angles, planets, sensor, gearset.geometry.pressure_angle))
    time = (first + np.arange(count)) / sample_rate
    return Record.from_channels(time, angles, values, mf, signal, speed, torque, fixed=fixed)


class _Run:
    """Drives one engine through output steps, with or without acquisition."""

    def __init__(
        self, gearset: GearSet, inputs: InputSchedule, sample_rate: float, antialias: bool, start: str, total: int,
        exact_speed: bool = False, fixed_frame: bool = True,
    ):
        self.gearset = gearset
        self.fixed_frame = fixed_frame
        self.total = total
        self.inputs = inputs
        self.fs = sample_rate
        self.filter = AntiAliasFilter(sample_rate) if antialias else None
        speed0, torque0 = (float(v[()]) for v in inputs.at(0.0))
        # Steps before t = 0 (the acquisition's pre-roll) hold the first inputs
        # and the engine starts settled there, with the carrier angle 0 at t = 0.
        self.pre = self.filter.delay_samples if self.filter else 0
        f_mesh = kinematics(gearset, speed0).mesh_frequency_hz
        self.engine = Engine(
            gearset, start=start, input_speed=speed0, input_torque=torque0, mesh_phase=-f_mesh * self.pre / sample_rate,
            exact_speed=exact_speed, ring_motion=fixed_frame,  # the ring's motion for the fixed-frame acceleration (.housing)
        )
        self.public = ChannelLayout(gearset.geometry.planets).count
        self.ratio = carrier_speed(gearset, 1.0)
        self.next_step = -self.pre  # first output step not yet integrated
        self.exact_speed = exact_speed
        self.decimator = Decimator(self.filter, self.public) if self.filter else None
        # The fixed-frame acceleration through a decimator of its own: the public channels' stays as it was.
        self.fixed_decimator = Decimator(self.filter, len(FIXED_FRAME)) if self.filter and fixed_frame else None
        self.pending_angles: list[np.ndarray] = []
        self.initial_done = False

    def _step_inputs(self, steps: np.ndarray):
        # Pre- and post-roll steps hold the first and last sampled inputs.
        return self.inputs.at(np.clip(steps, 0, self.total - 1) / self.fs)

    def _runs(self, steps: np.ndarray):
        """Split consecutive output steps into runs: (first step, steps, speeds, torque).

        A run of equal inputs has one speed.  Consecutive runs shorter than
        _SHORT_RUN steps at one torque (a speed that changes at almost every
        sample) are joined into one run with a speed per step, which the
        engine integrates in one call (:meth:`Engine.advance_profile`);
        with ``exact_speed`` every run keeps one speed.
        """
        speed, torque = self._step_inputs(steps)
        if self.inputs.interpolation == "linear":
            yield from self._ramps(steps, speed, torque)
            return
        change = np.nonzero((np.diff(speed) != 0) | (np.diff(torque) != 0))[0] + 1
        bounds = np.concatenate([[0], change, [steps.size]])
        group = None  # (start, end) of short runs being joined
        for a, b in zip(bounds[:-1], bounds[1:]):
            joinable = not self.exact_speed and b - a < _SHORT_RUN
            if group is not None and not (joinable and torque[a] == torque[group[0]]):
                yield self._run(steps, speed, torque, *group)
                group = None
            if joinable:
                group = (group[0] if group else a, b)
            else:
                yield self._run(steps, speed, torque, a, b)
        if group is not None:
            yield self._run(steps, speed, torque, *group)

    def _run(self, steps, speed, torque, a: int, b: int):
        speeds = speed[a:b]
        if np.all(speeds == speeds[0]):
            return steps[a], b - a, float(speeds[0]), float(torque[a]), None
        return steps[a], b - a, np.array(speeds, dtype=float), float(torque[a]), None

    def _ramps(self, steps, speed, torque):
        """Runs of a linear schedule: the speed ramps within each step, the torque is held per step."""
        ends, _ = self._step_inputs(steps + 1)
        slopes = (ends - speed) * self.fs
        change = np.nonzero(np.diff(torque) != 0)[0] + 1
        bounds = np.concatenate([[0], change, [steps.size]])
        for a, b in zip(bounds[:-1], bounds[1:]):
            if np.all(slopes[a:b] == 0) and np.all(speed[a:b] == speed[a]):
                yield steps[a], b - a, float(speed[a]), float(torque[a]), None
            else:
                yield steps[a], b - a, np.array(speed[a:b]), float(torque[a]), np.array(slopes[a:b])

    def _advance(self, n_steps: int, s, q, slopes=None, **sampling):
        """Advance ``n_steps`` output steps at speed ``s`` (one, or one per step, ramping by ``slopes``)."""
        if np.ndim(s) == 0:
            return self.engine.advance(n_steps / self.fs, s, q, **sampling)
        knots = np.arange(n_steps + 1) / self.fs
        return self.engine.advance_profile(knots, s, q, slopes=slopes, **sampling)

    def chunk(self, first: int, count: int):
        """Angles, channel values and inputs of output samples first..first+count-1."""
        k = first + np.arange(count)
        speed, torque = self._step_inputs(k)
        if self.filter is None:
            angles, values, fixed = self._point_chunk(first, count)
            return angles, values, speed, torque, fixed
        L = self.filter.oversampling
        # Integrate every step whose internal intervals the outputs need.
        # Output k's filter spans internal intervals of steps k-D .. k+D-1.
        last_step = first + count + self.pre - 1
        steps = np.arange(self.next_step, last_step)
        blocks, fixed_blocks, angles = [], [], []
        for step0, n_steps, s, q, slopes in self._runs(steps):
            edges = np.arange(n_steps * L + 1) / (L * self.fs)
            start_angle = self.engine.carrier_angle
            samples = self._advance(n_steps, s, q, slopes, mean_edges=edges)
            blocks.append(samples.values[:, : self.public])
            if self.fixed_frame:
                # Each internal mean rotated by the carrier angle at its centre (.housing, before the FIR).
                omega, rate = self._interval_speeds(n_steps, s, slopes, (np.arange(L) + 0.5) / (L * self.fs))
                fixed_blocks.append(fixed_frame_acceleration(samples.values, samples.carrier_angle, omega, rate))
            if np.ndim(s) == 0:
                angles.append(start_angle + carrier_speed(self.gearset, s) * (np.arange(n_steps) / self.fs))
            else:  # a speed per step (and a ramp within it): the angle at each step's start
                per_step = s / self.fs + (0.0 if slopes is None else 0.5 * slopes / self.fs**2)
                turned = np.concatenate([[0.0], np.cumsum(carrier_speed(self.gearset, 1.0) * per_step[:-1])])
                angles.append(start_angle + turned)
        self.next_step = last_step
        self.pending_angles.extend(angles)
        values = self.decimator.push(np.concatenate(blocks)) if blocks else np.zeros((0, self.public))
        if not self.fixed_frame:
            fixed = None
        elif fixed_blocks:
            fixed = self.fixed_decimator.push(np.concatenate(fixed_blocks))
        else:
            fixed = np.zeros((0, len(FIXED_FRAME)))
        all_angles = np.concatenate(self.pending_angles)
        # Step angles start at step -pre; output k's angle is that of step k.
        out_angles = all_angles[self.pre : self.pre + count]
        self.pending_angles = [all_angles[count:]]
        if values.shape[0] != count:
            raise RuntimeError(f"acquisition produced {values.shape[0]} samples for {count}")
        return out_angles, values, speed, torque, fixed

    def _interval_speeds(self, n_steps: int, s, slopes, offsets: np.ndarray):
        """Carrier speed (rad/s) and acceleration (rad/s^2) at ``offsets`` (s) into each of ``n_steps`` steps, flat."""
        if np.ndim(s) == 0:
            return self.ratio * float(s), 0.0
        rates = np.zeros(n_steps) if slopes is None else np.asarray(slopes, dtype=float)
        speed = (np.asarray(s, dtype=float)[:, None] + rates[:, None] * offsets[None, :]).ravel()
        return self.ratio * speed, self.ratio * np.repeat(rates, offsets.size)

    def _point_chunk(self, first: int, count: int):
        angles, values, fixed = [], [], []
        if first == 0:
            # t = 0: the initial state, before any step.
            s0 = self.engine.advance(0.0, sample_times=np.array([0.0]))
            angles.append(s0.carrier_angle)
            values.append(s0.values[:, : self.public])
            speed0 = self.ratio * self.engine.input_speed
            if self.fixed_frame:
                fixed.append(fixed_frame_acceleration(s0.values, s0.carrier_angle, speed0, self._rate_at(0)))
            first, count = 1, count - 1
            if count == 0:
                return np.concatenate(angles), np.concatenate(values), self._joined(fixed)
        # Sample k is the end of step k-1.
        steps = np.arange(first - 1, first - 1 + count)
        for step0, n_steps, s, q, slopes in self._runs(steps):
            times = np.arange(1, n_steps + 1) / self.fs
            samples = self._advance(n_steps, s, q, slopes, sample_times=times)
            angles.append(samples.carrier_angle)
            values.append(samples.values[:, : self.public])
            if self.fixed_frame:
                # The speed at the end of each step (the end of a ramp).
                omega, rate = self._interval_speeds(n_steps, s, slopes, np.array([1.0 / self.fs]))
                fixed.append(fixed_frame_acceleration(samples.values, samples.carrier_angle, omega, rate))
        return np.concatenate(angles), np.concatenate(values), self._joined(fixed)

    def _joined(self, fixed: list) -> np.ndarray | None:
        """The point chunk's fixed-frame rows, or None without ``fixed_frame``."""
        return np.concatenate(fixed) if self.fixed_frame else None

    def _rate_at(self, step: int) -> float:
        """Carrier acceleration (rad/s^2) over output step ``step``: 0 unless the schedule ramps (linear)."""
        if self.inputs.interpolation != "linear":
            return 0.0
        speed = self._step_inputs(np.array([step, step + 1]))[0]
        return self.ratio * float(speed[1] - speed[0]) * self.fs
