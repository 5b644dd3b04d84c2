"""libcosim master of the drivetrain: the same five FMUs under the Open Simulation Platform's engine.

libcosim loads the drivetrain's OSP system structure
(:func:`planetfmu.fmi.drivetrain_files.drivetrain_osp_structure`): the
flanges connected port to port, which libcosim checks against each FMU's
OSP model description, and the frames variable by variable.  Its fixed-step
algorithm is a Jacobi scheme, the one :mod:`.drivetrain_fmpy` runs, so the
two records agree with no shift.  An override manipulator sets the master's
inputs (the motor's speed command, the load's external torque) before every
step; a time-series observer records the outputs the files need.

libcosim 0.0.6 ends the process when an FMU fails to initialise
(docs/fmu.md): every parameter is checked by the library before libcosim
starts.  A step an FMU refuses stops the run; libcosim prints the FMU's
message in its log.  libcosim's observer serves the point t_m once the step
from t_m has run: the files then end one point before the refused step
(fmpy's include the outputs at its start), and the run's last point costs
one step beyond the run.
"""

from __future__ import annotations

import time as clock

import numpy as np

from ..config import GearSet
from ..errors import FmuError, InputError
from .drivetrain_record import DrivetrainFiles, DrivetrainWiring, drivetrain_row, summary, vibration_rows, write_summary
from .drivetrain_scenario import INSTANCES, MASTER_INPUTS, DrivetrainScenario

__all__ = ["run"]

_BLOCK = 100  # steps read from the observer at a time


def run(gearset: GearSet, scenario: DrivetrainScenario, structure: bytes, out_dir, *, progress: bool = False) -> dict:
    """Run the drivetrain with libcosim and write drivetrain.csv, vibration.csv and summary.json into ``out_dir``.

    Parameters
    ----------
    gearset : GearSet
    scenario : DrivetrainScenario
    structure : bytes
        The OSP system structure, FMU sources absolute (their OSP model
        descriptions beside them).
    out_dir : str or Path
    progress : bool
        Show a progress bar on stderr.

    Returns
    -------
    dict
        The summary (also written); ``completed`` False and ``error`` set if a step failed.

    Raises
    ------
    InputError
        If libcosimpy is not installed.
    FmuError
        If libcosim cannot load the system.
    """
    from ..runs.batch import sample_progress
    from .libcosim_master import libcosim_available

    if not libcosim_available():
        raise InputError("the libcosim master needs the libcosimpy package (pip install libcosimpy)")
    wiring = DrivetrainWiring(gearset, scenario)
    started = clock.perf_counter()
    system = _Execution(structure, wiring, buffer_size=2 * _BLOCK + 8)
    files = DrivetrainFiles(out_dir, gearset.geometry.planets)
    K, H = scenario.frame_size, scenario.step
    error = None
    bar = None
    state = {"delay": None, "previous_frame": None}

    def write(first: int, count: int) -> None:
        """Read communication points first..first+count-1 from the observer and write their rows."""
        if count <= 0:
            return
        if state["delay"] is None:
            state["delay"] = system.delay()
        values = system.values(first, count)  # (points, wiring.size)
        rows, vibration = [], []
        for j, m in enumerate(range(first, first + count)):
            flat = np.concatenate([values[j], scenario.master_inputs(gearset, m)])
            rows.append(drivetrain_row(wiring, flat, scenario.time(m)))
            if state["previous_frame"] is not None:
                vibration.append(vibration_rows(state["previous_frame"], flat[wiring.signal], m - 2, K, H, state["delay"]))
            state["previous_frame"] = flat[wiring.gearbox_frame]
        files.add_drivetrain(np.array(rows))
        if vibration:
            files.add_vibration(np.concatenate(vibration), wiring.layout)

    done = 0  # execution.step() calls made: the observer then serves points 0..done-1
    first = 0  # the first point not yet written
    try:
        bar = sample_progress(scenario.steps, "drivetrain (libcosim)", progress)
        for first in range(0, scenario.steps + 1, _BLOCK):
            last = min(first + _BLOCK, scenario.steps + 1)  # communication points first..last-1
            while done < last:
                # Point t_m is observed once the step from t_m has run: the last point needs
                # one step beyond the run (its failure leaves the run one point short).
                system.step(scenario.master_inputs(gearset, done), t=scenario.time(done))
                done += 1
                bar.update(1)
            write(first, last - first)
    except FmuError as failure:
        error = str(failure)
        try:
            write(first, done - first)  # the points observed before the failure
        except FmuError:
            pass
    finally:
        if bar is not None:
            bar.close()
        system.release()
        files.close()
    data = summary(gearset, scenario, files, master="libcosim", wall_time=clock.perf_counter() - started, error=error)
    write_summary(out_dir, data)
    return data


class _Execution:
    """One libcosim execution of the drivetrain: load, observe, override the master's inputs, step, release."""

    def __init__(self, structure: bytes, wiring: DrivetrainWiring, *, buffer_size: int):
        from libcosimpy.CosimEnums import CosimVariableType
        from libcosimpy.CosimLogging import CosimLogLevel, log_output_level
        from libcosimpy.CosimManipulator import CosimManipulator
        from libcosimpy.CosimObserver import CosimObserver

        from .libcosim_master import load_execution, slave_tables

        log_output_level(CosimLogLevel.WARNING)
        self.execution = load_execution(structure, "the drivetrain")
        self.observer = self.override = None
        self.wiring = wiring
        self._real = CosimVariableType.REAL
        try:
            execution = self.execution
            self.slaves, self.refs = slave_tables(execution)
            self.observer = CosimObserver.create_time_series(buffer_size=buffer_size)
            execution.add_observer(self.observer)
            for name in INSTANCES:
                for variable in wiring.outputs[name]:
                    self.observer.start_time_series(self.slaves[name], self.refs[name][variable], self._real)
            self._delay_ref = self.refs["gearbox"][wiring.delay_variable]
            self.observer.start_time_series(self.slaves["gearbox"], self._delay_ref, CosimVariableType.INTEGER)
            self.override = CosimManipulator.create_override()
            execution.add_manipulator(self.override)
            self._inputs = [(self.slaves[name], self.refs[name][variable]) for name, variable in MASTER_INPUTS]
        except BaseException:
            self.release()
            raise

    def step(self, master_inputs, *, t: float) -> None:
        """Override the master's inputs and run one step (the first call also initialises)."""
        for (slave, reference), value in zip(self._inputs, master_inputs):
            self.override.slave_real_values(slave, [reference], [float(value)])
        if not self.execution.step():
            raise FmuError(
                f"libcosim: the step from t = {t!r} s failed (an FMU refused it; its message is in the log above)"
            )

    def delay(self) -> int:
        """The gearbox's acquisition delay (samples), constant after initialisation."""
        _, _, values = self.observer.time_series_integer_samples(self.slaves["gearbox"], self._delay_ref, 0, 2)
        return int(values[0])

    def values(self, first: int, count: int) -> np.ndarray:
        """The observed outputs of samples first..first+count-1, in the wiring's flat order: (count, size)."""
        out = np.empty((count, self.wiring.size))
        for name in INSTANCES:
            span = self.wiring.span(name)
            for j, variable in enumerate(self.wiring.outputs[name]):
                # libcosimpy 0.0.6 returns one sample fewer than asked for: ask for one more.
                _, steps, values = self.observer.time_series_real_samples(
                    self.slaves[name], self.refs[name][variable], first, count + 1
                )
                if len(steps) < count or steps[0] != first:
                    raise FmuError(f"libcosim observer returned {len(steps)} samples from {steps[:1]} for {first}..")
                out[:, span.start + j] = values[:count]
        return out

    def release(self) -> None:
        """Drop the execution, observer and manipulator now (libcosimpy frees them in __del__)."""
        self.execution = self.observer = self.override = None
