"""The golden cases: short runs whose results must not move (see tests/golden/regenerate.py)."""

from __future__ import annotations

import numpy as np

import planetfmu as pf

DURATION = 0.01  # s: 10 mesh cycles, 500 samples at 50 kHz
STREAM_STEPS = 60


def _batch(coupling: str, antialias: bool, inputs=None) -> dict[str, np.ndarray]:
    record = pf.simulate(
        pf.GearSet(), duration=DURATION, coupling=coupling, antialias=antialias, inputs=inputs, exact_speed=True
    )
    columns = dict(record.columns())
    columns["sun_mesh_force"] = record.sun_mesh_force
    columns["ring_mesh_force"] = record.ring_mesh_force
    return columns


def _schedule():
    speed = pf.GearSet().operation.input_speed
    return pf.InputSchedule(np.array([0.0, 0.004]), np.array([speed, 0.8 * speed]), np.array([150.0, 300.0]))


def _stream(antialias: bool) -> dict[str, np.ndarray]:
    stream = pf.GearboxStream(pf.GearSet(), antialias=antialias, exact_speed=True)
    speed = pf.GearSet().operation.input_speed
    angles, speeds, values = [], [], []
    for k in range(STREAM_STEPS):
        out = stream.step(2e-5, speed if k < 30 else 0.9 * speed, 150.0 if k < 40 else 200.0)
        angles.append(out.carrier_angle)
        speeds.append(out.carrier_speed)
        values.append(np.array(out.values))
    return {"carrier_angle": np.array(angles), "carrier_speed": np.array(speeds), "values": np.array(values)}


CASES = {
    "paper_antialias": lambda: _batch("paper", True),
    "paper_point": lambda: _batch("paper", False),
    "per_planet_antialias": lambda: _batch("per-planet", True),
    "per_planet_point": lambda: _batch("per-planet", False),
    "schedule_antialias": lambda: _batch("paper", True, _schedule()),
    "stream_antialias": lambda: _stream(True),
    "stream_point": lambda: _stream(False),
}


def run_case(name: str) -> dict[str, np.ndarray]:
    """Every column of the golden case ``name``."""
    return CASES[name]()
