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
(D = acquisition delay, 0 without anti-aliasing) and the sensor outputs were
computed from the gearbox outputs of step j-1, so sample k takes the gearbox
values of step k+D and the sensor values of step k+D+1.  With that, the record
equals the fmpy master's (and :func:`planetfmu.runs.batch.simulate`'s).
"""

from __future__ import annotations

import shutil
import tempfile
from collections.abc import Iterator
from pathlib import Path

import numpy as np

from ..signals.acquisition import AntiAliasFilter
from ..config import GearSet
from ..dynamics.engine import output_names
from ..errors import FmuError, InputError
from ..fmi.build import DEFAULT_FMU_DIR, build_fmus
from ..runs.inputs import InputSchedule
from ..runs.batch import DEFAULT_SAMPLE_RATE, Record, prepare_run, sample_progress
from ..fmi.system_files import check_nanosecond_step, osp_structure

__all__ = ["run", "iter_run", "libcosim_available"]


def libcosim_available() -> bool:
    """True if libcosimpy can be imported."""
    try:
        import libcosimpy  # noqa: F401
    except ImportError:
        return False
    return True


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
) -> Iterator[Record]:
    """Co-simulate the two FMUs with libcosim; options as :func:`planetfmu.masters.fmpy_master.iter_run`.

    Raises
    ------
    InputError
        For invalid options, or if libcosimpy is not installed.
    """
    if not libcosim_available():
        raise InputError("the libcosim master needs the libcosimpy package (pip install libcosimpy)")
    from libcosimpy.CosimEnums import CosimVariableType
    from libcosimpy.CosimExecution import CosimExecution
    from libcosimpy.CosimLogging import CosimLogLevel, log_output_level
    from libcosimpy.CosimManipulator import CosimManipulator
    from libcosimpy.CosimObserver import CosimObserver

    log_output_level(CosimLogLevel.WARNING)
    inputs, total, fs = prepare_run(
        gearset, duration=duration, revolutions=revolutions, sample_rate=sample_rate,
        coupling=coupling, inputs=inputs, chunk_samples=chunk_samples,
    )
    step_ns = check_nanosecond_step(fs)
    built = build_fmus(gearset, fmu_dir)
    # A private system structure: the user's files next to the FMUs stay as written.
    private = Path(tempfile.mkdtemp(prefix="planetfmu_osp_"))
    structure = private / "OspSystemStructure.xml"
    structure.write_bytes(
        osp_structure(
            coupling, gearset.geometry.planets, step_ns * 1e-9, antialias,
            str(built.gearbox.resolve()), str(built.sensor.resolve()),
        )
    )
    try:
        execution = CosimExecution.from_osp_config_file(str(structure))
    except AssertionError as error:  # libcosimpy asserts instead of raising
        raise FmuError(f"libcosim could not load the system: {error}") from None
    finally:
        shutil.rmtree(private, ignore_errors=True)
    slaves = {info.name.decode(): info.index for info in execution.slave_infos()}
    gearbox, sensor = slaves["gearbox"], slaves["sensor"]
    refs = {
        slave: {v.name.decode(): v.reference for v in execution.slave_variables(index)}
        for slave, index in slaves.items()
    }
    n = gearset.geometry.planets
    channel_names = output_names(n)
    gearbox_names = ["carrier_angle"] + channel_names
    sensor_names = ["signal"] + [f"mf_{i}" for i in range(1, n + 1)]
    observer = CosimObserver.create_time_series(buffer_size=2 * chunk_samples + 64)
    execution.add_observer(observer)
    for name in gearbox_names:
        observer.start_time_series(gearbox, refs["gearbox"][name], CosimVariableType.REAL)
    for name in sensor_names:
        observer.start_time_series(sensor, refs["sensor"][name], CosimVariableType.REAL)
    speeds, torques = inputs.at(np.arange(total) / fs)
    input_refs = [refs["gearbox"]["input_speed"], refs["gearbox"]["input_torque"]]
    execution.real_initial_value(gearbox, input_refs[0], float(speeds[0]))
    execution.real_initial_value(gearbox, input_refs[1], float(torques[0]))
    override = CosimManipulator.create_override()
    execution.add_manipulator(override)
    delay = AntiAliasFilter(fs).delay_samples if antialias else 0
    varying = not inputs.is_constant

    def series(slave: str, name: str, first: int, count: int) -> np.ndarray:
        # libcosimpy 0.0.6 returns one sample fewer than asked for: ask for one more.
        _, steps, values = observer.time_series_real_samples(slaves[slave], refs[slave][name], first, count + 1)
        steps, values = steps[:count], values[:count]
        if len(steps) != count or steps[0] != first:
            raise RuntimeError(f"libcosim observer returned {len(steps)} steps from {steps[:1]} for {first}..{first + count - 1}")
        return np.asarray(values)

    bar = sample_progress(total, "libcosim", progress)
    # Call c of execution.step() advances from t_{c-1} to t_c (the first call also
    # initialises); the time-series observer then serves samples 0..c-1, sample 0
    # being the initialised state and sample j the state at t_j.
    steps_done = 0
    try:
        for first in range(0, total, chunk_samples):
            count = min(chunk_samples, total - first)
            needed = first + count + delay + 1  # sensor samples up to first+count-1+D+1
            while steps_done < needed:
                k = steps_done  # this call runs the step from t_k
                if varying:
                    m = min(k, total - 1)
                    override.slave_real_values(gearbox, input_refs, [float(speeds[m]), float(torques[m])])
                if not execution.step():
                    raise FmuError(
                        f"libcosim: the step from t = {k / fs!r} s failed (an FMU refused it; its message is in the log above)"
                    )
                steps_done += 1
            g0 = first + delay
            columns = {name: series("gearbox", name, g0, count) for name in gearbox_names}
            columns.update({name: series("sensor", name, g0 + 1, count) for name in sensor_names})
            index = first + np.arange(count)
            yield Record.from_channels(
                index / fs,
                columns["carrier_angle"],
                np.column_stack([columns[name] for name in channel_names]),
                np.column_stack([columns[f"mf_{i}"] for i in range(1, n + 1)]),
                columns["signal"],
                speeds[index],
                torques[index],
            )
            bar.update(count)
    finally:
        bar.close()


def run(gearset: GearSet, **options) -> Record:
    """Run the chain under libcosim and return the whole record; options of :func:`iter_run`."""
    return Record.concatenate(list(iter_run(gearset, **options)))
