"""A load step driven from outside, as another FMU would drive it: the mesh forces follow the torque.

    python simulations/torque_step.py
"""

from __future__ import annotations

import numpy as np

from planetfmu.config import GearSet
from planetfmu.masters import cosimulate
from planetfmu.fmi.build import DEFAULT_FMU_DIR
from planetfmu.runs.inputs import InputSchedule


def run(*, duration=0.4, step_time=0.2, torque_before=150.0, torque_after=300.0, fmu_dir=DEFAULT_FMU_DIR, gearset=None) -> dict:
    """Drive the gearbox FMU with a torque step and measure the mean ring-mesh force before and after it.

    Parameters
    ----------
    duration : float
        Record length (s).
    step_time : float
        Instant of the step (s).
    torque_before, torque_after : float
        Input torque on the sun before and after the step (N*m).
    fmu_dir : str or Path
        Where the FMUs are (built if missing or stale).
    gearset : GearSet, optional
        Default the paper's Table 1; the speed stays at its operating point.

    Returns
    -------
    dict
        ``record``; ``mean_force_before`` and ``mean_force_after``: the ring-mesh
        force averaged over all planets and the last 20 % of each span (N).
    """
    gearset = gearset or GearSet()
    speed = gearset.operation.input_speed
    inputs = InputSchedule(np.array([0.0, step_time]), np.array([speed, speed]), np.array([torque_before, torque_after]))
    record = cosimulate(gearset, fmu_dir=fmu_dir, duration=duration, inputs=inputs)
    before = (record.time > 0.8 * step_time) & (record.time < step_time)
    after = record.time > step_time + 0.8 * (duration - step_time)
    return {
        "record": record,
        "mean_force_before": float(record.ring_mesh_force[before].mean()),
        "mean_force_after": float(record.ring_mesh_force[after].mean()),
    }


if __name__ == "__main__":
    result = run()
    print(f"mean ring-mesh force {result['mean_force_before']:.1f} N -> {result['mean_force_after']:.1f} N")
