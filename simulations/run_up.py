"""A run-up through the FMUs: the sun speed climbs in short holds, the mesh frequency follows.

    python simulations/run_up.py

The speed changes every ``hold`` seconds (a staircase), since every new speed
costs one modal decomposition of the model (about 5 ms here).
"""

from __future__ import annotations

import math

import numpy as np

from planetfmu.config import GearSet
from planetfmu.masters import cosimulate
from planetfmu.fmi.build import DEFAULT_FMU_DIR
from planetfmu.runs.inputs import InputSchedule
from planetfmu.dynamics.kinematics import carrier_speed


def run(*, start_rpm=1000.0, end_rpm=2183.6, duration=0.2, hold=2e-3, fmu_dir=DEFAULT_FMU_DIR, gearset=None) -> dict:
    """Record, the commanded and the recorded (from the carrier angle) carrier speed (rad/s)."""
    gearset = gearset or GearSet()
    holds = np.arange(0.0, duration, hold)
    rpm = start_rpm + (end_rpm - start_rpm) * holds / duration
    speeds = rpm * 2 * math.pi / 60
    inputs = InputSchedule(holds, speeds, np.full(holds.size, gearset.operation.input_torque))
    record = cosimulate(gearset, fmu_dir=fmu_dir, duration=duration, inputs=inputs)
    recorded = np.gradient(record.carrier_angle, record.time)
    commanded = np.array([carrier_speed(gearset, s) for s in record.input_speed])
    return {"record": record, "commanded_carrier_speed": commanded, "recorded_carrier_speed": recorded}


if __name__ == "__main__":
    result = run()
    speed = result["recorded_carrier_speed"]
    print(f"carrier speed {speed[1]:.2f} -> {speed[-2]:.2f} rad/s over {result['record'].time[-1]:.3f} s")
