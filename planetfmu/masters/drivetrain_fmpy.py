"""fmpy master of the drivetrain: five FMUs in a fixed-step Jacobi co-simulation.

At every communication point t_m = m*H the master reads every FMU's outputs,
sets every input from them (:func:`.drivetrain_scenario.flange_connections`,
:func:`.drivetrain_scenario.vibration_connections`) and from the scenario
(the motor's speed command, the load's external torque), then steps every
FMU from t_m to t_m+1.  This is the scheme of libcosim's fixed-step
algorithm, so both masters run the same sequence of FMI calls on the same
values: their records agree with no shift (docs/drivetrain.md).  The sensor
makes its frame of step m+1 from the gearbox's frame of step m.
"""

from __future__ import annotations

import time as clock
from pathlib import Path

import numpy as np

from ..config import GearSet
from ..errors import FmuError
from .drivetrain_record import DrivetrainFiles, DrivetrainWiring, drivetrain_row, summary, vibration_rows, write_summary
from .drivetrain_scenario import INSTANCES, MASTER_INPUTS, DrivetrainScenario
from .fmu_instance import FmuInstance, RealPort

__all__ = ["run"]


def _instances(fmus: dict[str, Path]) -> dict[str, FmuInstance]:
    made: dict[str, FmuInstance] = {}
    try:
        for name in INSTANCES:
            made[name] = FmuInstance(fmus[name], name)
    except BaseException:
        for instance in made.values():
            instance.close()
        raise
    return made


def run(gearset: GearSet, scenario: DrivetrainScenario, fmus: dict[str, Path], parameters: dict[str, dict],
        out_dir, *, progress: bool = False) -> dict:
    """Run the drivetrain with fmpy and write drivetrain.csv, vibration.csv and summary.json into ``out_dir``.

    Parameters
    ----------
    gearset : GearSet
    scenario : DrivetrainScenario
    fmus : dict
        Instance name -> FMU path (frame size ``scenario.frame_size``).
    parameters : dict
        Instance name -> {variable: start value} set in initialisation mode
        (parameters and the inputs' initial values).
    out_dir : str or Path
    progress : bool
        Show a progress bar on stderr.

    Returns
    -------
    dict
        The summary (also written); ``completed`` is False, and ``error`` the
        FMU's message, if an FMU stopped the run.
    """
    from ..runs.batch import sample_progress

    wiring = DrivetrainWiring(gearset, scenario)
    files = DrivetrainFiles(out_dir, gearset.geometry.planets)
    K, H = scenario.frame_size, scenario.step
    started = clock.perf_counter()
    error = None
    instances = {}
    bar = None
    rows, vibration = [], []
    try:
        instances = _instances(fmus)
        for name in INSTANCES:
            instances[name].initialise(parameters[name])
        delay = instances["gearbox"].integer(wiring.delay_variable)
        out_ports = {n: RealPort(i.fmu, i.refs(wiring.outputs[n])) for n, i in instances.items()}
        in_ports = {n: RealPort(i.fmu, i.refs(wiring.inputs[n])) for n, i in instances.items()}
        values = np.empty(wiring.size + len(MASTER_INPUTS))
        previous_frame = None
        bar = sample_progress(scenario.steps, "drivetrain (fmpy)", progress)
        for m in range(scenario.steps + 1):
            for name in INSTANCES:
                values[wiring.span(name)] = out_ports[name].get()
            values[wiring.size:] = scenario.master_inputs(gearset, m)
            rows.append(drivetrain_row(wiring, values, scenario.time(m)))
            if previous_frame is not None:
                vibration.append(vibration_rows(previous_frame, values[wiring.signal], m - 2, K, H, delay))
            previous_frame = values[wiring.gearbox_frame]
            if len(rows) >= 100 or m == scenario.steps:
                files.add_drivetrain(np.array(rows))
                files.add_vibration(np.concatenate(vibration) if vibration else np.zeros((0, 0)), wiring.layout)
                rows, vibration = [], []
            if m == scenario.steps:
                break
            for name in INSTANCES:
                in_ports[name].set(values[wiring.gather[name]])
            t = scenario.time(m)
            for name in INSTANCES:
                instance = instances[name]
                instance.call(instance.fmu.doStep, t, H)
            bar.update(1)
    except FmuError as failure:
        error = str(failure)
        if rows:
            files.add_drivetrain(np.array(rows))
        if vibration:
            files.add_vibration(np.concatenate(vibration), wiring.layout)
    finally:
        if bar is not None:
            bar.close()
        for instance in instances.values():
            instance.close()
        files.close()
    data = summary(gearset, scenario, files, master="fmpy", wall_time=clock.perf_counter() - started, error=error)
    write_summary(out_dir, data)
    return data
