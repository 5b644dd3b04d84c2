"""libcosim master: the same FMU chain under the Open Simulation Platform's engine.

libcosim (PyPI ``libcosimpy``) loads a private OSP system structure of the
chain (the same one :func:`planetfmu.fmi.system_files.write_system_files`
writes, pointing at the built FMUs) and steps the
two FMUs with its fixed-step algorithm, a Jacobi scheme: within a step both
FMUs advance from the values exchanged at its start, so the sensor sees the
gearbox outputs one step late.  Time-series observers record every step
(step 0 is the initialised state); inputs follow the schedule through an
override manipulator.

Record alignment: after step j the gearbox outputs describe t_{j-D}
(D = the gearbox's ``acquisition_delay_steps``, read from the FMU after
initialisation like the fmpy master does; 0 without anti-aliasing) and the sensor outputs were
computed from the gearbox outputs of step j-1, so sample k takes the gearbox
values of step k+D and the sensor values of step k+D+1.  With that, the record
equals the fmpy master's (and :func:`planetfmu.runs.batch.simulate`'s).

With ``frame_size`` K > 1 the chain of frame FMUs runs at the step H =
``step`` with a connection for every sample k; step j's gearbox frame holds
frame samples (j-1)*K .. j*K-1 and the sensor's frame of step j+1 is computed
from it (Jacobi), so record sample i takes frame sample i - 1 + D
(D = ``acquisition_delay_samples``) of the gearbox and the same sample one
step later of the sensor; sample 0 without anti-aliasing is the initialised
state.

The execution, its observer and manipulator are released when the run ends,
fails or is abandoned (see :func:`iter_run`).
"""

from __future__ import annotations

import shutil
import tempfile
from collections.abc import Iterator
from pathlib import Path

import numpy as np

from ..config import GearSet
from ..dynamics.channels import ChannelLayout
from ..dynamics.engine import Engine
from ..errors import FmuError, InputError
from ..fmi.build import DEFAULT_FMU_DIR, build_fmus
from ..runs.inputs import InputSchedule
from ..runs.batch import DEFAULT_SAMPLE_RATE, Record, prepare_run, sample_progress
from ..fmi.system_files import check_nanosecond_step, osp_structure
from ..fmi.variables import FIXED_FRAME, FRAME_CHANNELS, frame_names
from .records import frame_run_options, record_from_outputs

__all__ = ["iter_run", "libcosim_available"]


def libcosim_available() -> bool:
    """True if libcosimpy can be imported."""
    try:
        import libcosimpy  # noqa: F401
    except ImportError:
        return False
    return True


def _check_start(gearset: GearSet, speed: float, torque: float) -> None:
    """Refuse, with the library's reason, an operating point at which the gearbox FMU would fail to initialise.

    libcosim 0.0.6 ends the process on a failed initialisation (docs/fmu.md), so the
    start is judged here first: stability, and the teeth-separation check of
    displacement errors.

    Raises
    ------
    InputError, ConfigError
        As the engine does at that point.
    """
    Engine(gearset, input_speed=float(speed), input_torque=float(torque))


def iter_run(
    gearset: GearSet,
    *,
    duration: float | None = None,
    revolutions: float | None = None,
    sample_rate: float = DEFAULT_SAMPLE_RATE,
    coupling: str = "paper",
    antialias: bool = True,
    inputs: InputSchedule | None = None,
    fmu_dir: str | Path = DEFAULT_FMU_DIR,
    chunk_samples: int = 8192,
    progress: bool = False,
    frame_size: int = 1,
    step: float | None = None,
) -> Iterator[Record]:
    """Co-simulate the two FMUs with libcosim and yield the record in chunks.

    Parameters
    ----------
    gearset : GearSet
    duration, revolutions, sample_rate, coupling, antialias, inputs, chunk_samples, progress
        As :func:`planetfmu.runs.batch.iter_simulation` (no ``start``: the FMUs
        start on the periodic steady state).  1/``sample_rate`` must be a whole
        number of nanoseconds.
    fmu_dir : str or Path
        Where the FMUs are built (only if their sources or gear set changed).
    frame_size, step
        As :func:`planetfmu.masters.fmpy_master.iter_run`: K > 1 runs the
        frame FMUs at the step H = ``step`` (a whole number of nanoseconds)
        and yields the record at K/H.

    Returns
    -------
    iterator of Record

    Raises
    ------
    InputError
        For invalid options, or if libcosimpy is not installed.
    FmuError
        If libcosim cannot load the system or a step fails.
    """
    if not libcosim_available():
        raise InputError("the libcosim master needs the libcosimpy package (pip install libcosimpy)")
    from libcosimpy.CosimLogging import CosimLogLevel, log_output_level

    log_output_level(CosimLogLevel.WARNING)
    if frame_size == 1 and step is not None:  # today's FMUs at the rate 1/step
        sample_rate = frame_run_options(1, step, sample_rate)[2]
    elif frame_size != 1:
        yield from _iter_frames(
            gearset, duration=duration, revolutions=revolutions, sample_rate=sample_rate, coupling=coupling,
            antialias=antialias, inputs=inputs, fmu_dir=fmu_dir, chunk_samples=chunk_samples, progress=progress,
            frame_size=frame_size, step=step,
        )
        return
    inputs, total, fs = prepare_run(
        gearset, duration=duration, revolutions=revolutions, sample_rate=sample_rate,
        coupling=coupling, inputs=inputs, chunk_samples=chunk_samples,
    )
    step_ns = check_nanosecond_step(fs)
    speeds, torques = inputs.at(np.arange(total) / fs)
    _check_start(gearset, speeds[0], torques[0])
    built = build_fmus(gearset, fmu_dir)
    n = gearset.geometry.planets
    gearbox_names = ["carrier_angle"] + ChannelLayout(n).names + list(FIXED_FRAME)
    sensor_names = ["signal"] + [f"mf_{i}" for i in range(1, n + 1)]
    system = _System(
        osp_structure(coupling, n, step_ns * 1e-9, antialias, str(built.gearbox.resolve()), str(built.sensor.resolve())),
        gearbox_names, sensor_names, "acquisition_delay_steps", 2 * chunk_samples + 64, speeds, torques,
        varying=not inputs.is_constant,
    )
    bar = None
    try:
        # Call k + 1 of execution.step() runs the step from t_k (the first call
        # also initialises); the time-series observer then serves samples
        # 0..k, sample 0 being the initialised state and sample j the state at t_j.
        delay = system.begin(time_of=lambda k: k / fs)
        steps_done = 1
        bar = sample_progress(total, "libcosim", progress)
        for first in range(0, total, chunk_samples):
            count = min(chunk_samples, total - first)
            needed = first + count + delay + 1  # sensor samples up to first+count-1+D+1
            while steps_done < needed:
                system.step(steps_done, input_index=min(steps_done, total - 1))  # beyond the record the last inputs
                steps_done += 1
            g0 = first + delay
            columns = {name: system.series("gearbox", name, g0, count) for name in gearbox_names}
            columns.update({name: system.series("sensor", name, g0 + 1, count) for name in sensor_names})
            yield record_from_outputs(columns, n, first + np.arange(count), fs, speeds, torques)
            bar.update(count)
    finally:
        if bar is not None:
            bar.close()
        system.release()


def _iter_frames(
    gearset, *, duration, revolutions, sample_rate, coupling, antialias, inputs, fmu_dir, chunk_samples, progress,
    frame_size, step,
) -> Iterator[Record]:
    """:func:`iter_run` for FMUs of frame size K > 1 (the module docstring gives the alignment)."""
    K, H, fs = frame_run_options(frame_size, step, sample_rate)
    inputs, total, fs = prepare_run(
        gearset, duration=duration, revolutions=revolutions, sample_rate=fs,
        coupling=coupling, inputs=inputs, chunk_samples=chunk_samples,
    )
    step_ns = check_nanosecond_step(1.0 / H)
    speeds, torques = inputs.at(np.arange(total) / fs)
    _check_start(gearset, speeds[0], torques[0])
    built = build_fmus(gearset, fmu_dir, frame_size=K)
    n = gearset.geometry.planets
    gearbox_channels = ChannelLayout(n).names + list(FRAME_CHANNELS) + list(FIXED_FRAME)
    sensor_channels = ["signal"] + [f"mf_{i}" for i in range(1, n + 1)]
    system = _System(
        osp_structure(
            coupling, n, step_ns * 1e-9, antialias, str(built.gearbox.resolve()), str(built.sensor.resolve()),
            frame_size=K,
        ),
        frame_names(gearbox_channels, K), frame_names(sensor_channels, K), "acquisition_delay_samples",
        2 * (chunk_samples // K + 3) + 64, speeds, torques, varying=not inputs.is_constant,
    )
    bar = None
    try:
        def frames(slave, channels, first, count):
            """Channel -> its frame samples of steps first..first+count-1, step by step (count*K,)."""
            return {
                channel: np.column_stack(
                    [system.series(slave, f"{channel}[{k}]", first, count) for k in range(1, K + 1)]
                ).ravel()
                for channel in channels
            }

        delay = system.begin(time_of=lambda m: m * H)
        steps_done = 1
        bar = sample_progress(total, "libcosim", progress)
        for first in range(0, total, chunk_samples):
            count = min(chunk_samples, total - first)
            # Record sample i is flat gearbox index f = i - 1 + D + K over steps 0, 1, ... (f = step*K + k - 1).
            f = first + np.arange(count) - 1 + delay + K
            s_lo, s_hi = int(f[0]) // K, int(f[-1]) // K
            while steps_done < s_hi + 3:  # the sensor's step s_hi + 1 must be observable
                # the inputs at the communication point m*H, beyond the record its last
                system.step(steps_done, input_index=min(steps_done * K, total - 1))
                steps_done += 1
            spans = s_hi - s_lo + 1
            columns = frames("gearbox", gearbox_channels, s_lo, spans)
            columns = {name: values[f - s_lo * K] for name, values in columns.items()}
            columns.update(
                {name: values[f - s_lo * K] for name, values in frames("sensor", sensor_channels, s_lo + 1, spans).items()}
            )
            columns["carrier_angle"] = columns["carrier_angle_frame"]
            yield record_from_outputs(columns, n, first + np.arange(count), fs, speeds, torques)
            bar.update(count)
    finally:
        if bar is not None:
            bar.close()
        system.release()


def load_execution(structure: bytes, what: str):
    """A libcosim execution of the OSP system structure ``structure``, loaded from a private file.

    The user's files next to the FMUs stay as written; ``what`` names the
    system in the error.

    Raises
    ------
    FmuError
        If libcosim cannot load it.
    """
    from libcosimpy.CosimExecution import CosimExecution

    private = Path(tempfile.mkdtemp(prefix="planetfmu_osp_"))
    path = private / "OspSystemStructure.xml"
    path.write_bytes(structure)
    try:
        return CosimExecution.from_osp_config_file(str(path))
    except AssertionError as error:  # libcosimpy asserts instead of raising
        raise FmuError(f"libcosim could not load {what}: {error}") from None
    finally:
        shutil.rmtree(private, ignore_errors=True)


def slave_tables(execution) -> tuple[dict, dict]:
    """(instance name -> slave index, instance name -> {variable name: value reference}) of an execution."""
    slaves = {info.name.decode(): info.index for info in execution.slave_infos()}
    refs = {
        slave: {v.name.decode(): v.reference for v in execution.slave_variables(index)}
        for slave, index in slaves.items()
    }
    return slaves, refs


class _System:
    """One libcosim execution of the chain: load, observe, drive the inputs, step, release.

    Parameters
    ----------
    structure : bytes
        The OSP system structure (FMU sources absolute), loaded from a private
        file so the user's files next to the FMUs stay as written.
    gearbox_outputs, sensor_outputs : list of str
        Real variables the time-series observer records.
    delay_variable : str
        The gearbox's Integer that states the acquisition delay.
    buffer_size : int
        Steps the observer keeps.
    speeds, torques : ndarray
        Sampled inputs (rad/s, N*m), indexed by :meth:`step`'s ``input_index``.
    varying : bool
        Whether the inputs change (else they stay at their initial values).
    """

    def __init__(self, structure: bytes, gearbox_outputs, sensor_outputs, delay_variable: str, buffer_size: int,
                 speeds: np.ndarray, torques: np.ndarray, *, varying: bool):
        from libcosimpy.CosimEnums import CosimVariableType
        from libcosimpy.CosimManipulator import CosimManipulator
        from libcosimpy.CosimObserver import CosimObserver

        self.execution = load_execution(structure, "the system")
        self.observer = self.override = None
        try:
            execution = self.execution
            self.slaves, self.refs = slave_tables(execution)
            gearbox = self.slaves["gearbox"]
            self.observer = CosimObserver.create_time_series(buffer_size=buffer_size)
            execution.add_observer(self.observer)
            for slave, names in (("gearbox", gearbox_outputs), ("sensor", sensor_outputs)):
                for name in names:
                    self.observer.start_time_series(self.slaves[slave], self.refs[slave][name], CosimVariableType.REAL)
            self._delay = (gearbox, self.refs["gearbox"][delay_variable], delay_variable, CosimVariableType.INTEGER)
            self.observer.start_time_series(gearbox, self._delay[1], CosimVariableType.INTEGER)
            self._input_refs = [self.refs["gearbox"]["input_speed"], self.refs["gearbox"]["input_torque"]]
            execution.real_initial_value(gearbox, self._input_refs[0], float(speeds[0]))
            execution.real_initial_value(gearbox, self._input_refs[1], float(torques[0]))
            self.override = CosimManipulator.create_override()
            execution.add_manipulator(self.override)
        except BaseException:
            self.release()
            raise
        self._speeds, self._torques, self._varying = speeds, torques, varying
        self._time_of = None

    def series(self, slave: str, name: str, first: int, count: int, kind: str = "real") -> np.ndarray:
        """The observed values of ``name`` at steps first..first+count-1."""
        observer = self.observer
        samples = observer.time_series_real_samples if kind == "real" else observer.time_series_integer_samples
        # libcosimpy 0.0.6 returns one sample fewer than asked for: ask for one more.
        _, steps, values = samples(self.slaves[slave], self.refs[slave][name], first, count + 1)
        steps, values = steps[:count], values[:count]
        if len(steps) != count or steps[0] != first:
            raise FmuError(
                f"libcosim observer returned {len(steps)} steps from {steps[:1]} for {first}..{first + count - 1}"
            )
        return np.asarray(values)

    def begin(self, time_of) -> int:
        """Run the first step (it also initialises); returns the FMU's acquisition delay.

        ``time_of(k)`` is the start of step k (s), for error messages.
        """
        self._time_of = time_of
        self.step(0, input_index=0)
        gearbox, reference, name, integer = self._delay
        delay = int(self.series("gearbox", name, 0, 1, kind="integer")[0])  # constant after initialisation
        self.observer.stop_time_series(gearbox, reference, integer)
        return delay

    def step(self, k: int, *, input_index: int) -> None:
        """Run step k with the inputs sampled at ``input_index``."""
        if self._varying:
            values = [float(self._speeds[input_index]), float(self._torques[input_index])]
            self.override.slave_real_values(self.slaves["gearbox"], self._input_refs, values)
        if not self.execution.step():
            raise FmuError(
                f"libcosim: the step from t = {self._time_of(k)!r} s failed (an FMU refused it; "
                "its message is in the log above)"
            )

    def release(self) -> None:
        """Drop the execution, observer and manipulator now.

        libcosimpy frees its C objects (and with the execution the FMU
        instances) only in __del__: dropping the last references here frees
        them at once, not whenever a traceback of a failed run lets go.
        """
        self.execution = self.observer = self.override = None
