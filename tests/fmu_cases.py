"""What the FMU chain tests share: the operating point, the input schedule and the error measure.

tests/test_fmu_frames.py (frames against the batch record) and
tests/test_fmi3.py (FMI 3 against FMI 2) run the same 20 ms with a speed
and torque change at 10 ms, a communication point of every step size they use.
"""

from __future__ import annotations

import numpy as np

import planetfmu as pf
from planetfmu.config import GearSet

GEARSET = GearSet()
N = GEARSET.geometry.planets
SPEED = GEARSET.operation.input_speed  # rad/s
TORQUE = GEARSET.operation.input_torque  # N*m
DURATION = 0.02  # s
CHANGE = 0.01  # s, a step boundary where the schedule changes
SCHEDULE = pf.InputSchedule(np.array([0.0, CHANGE]), np.array([SPEED, 0.9 * SPEED]), np.array([TORQUE, 1.5 * TORQUE]))


def relative_rms(actual, expected) -> float:
    """Largest relative RMS error over the columns (-); a column of zeros counts its plain RMS."""
    actual, expected = np.atleast_2d(np.asarray(actual).T).T, np.atleast_2d(np.asarray(expected).T).T
    scale = np.mean(expected**2, axis=0)
    return float(np.max(np.sqrt(np.mean((actual - expected) ** 2, axis=0) / np.where(scale > 0, scale, 1.0))))


def gearbox_ring_acc_y(fmu, parameters: dict, steps: int = 200, step: float = 2e-5) -> np.ndarray:
    """ring_acc_y (m/s^2) after each of ``steps`` steps of ``step`` (s) of the gearbox FMU at ``fmu``,
    initialised with ``parameters`` (raises FmuError if the FMU refuses them)."""
    from planetfmu.masters.fmu_instance import FmuInstance

    instance = FmuInstance(fmu, "gearbox")
    try:
        instance.initialise(parameters)
        ref = instance.refs(["ring_acc_y"])[0]
        out = []
        for k in range(steps):
            instance.call(instance.fmu.doStep, k * step, step)
            out.append(instance.fmu.getReal([ref])[0])
        return np.array(out)
    finally:
        instance.close()
