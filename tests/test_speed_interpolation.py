"""Speed interpolation (planetfmu.dynamics.speed_interpolation) against the exact path.

The truth is the exact path (``exact_speed=True``): a modal decomposition at
every distinct speed, the state carried over at each change.  The issue's
bound for the interpolated path is 1e-6 of the signal's RMS; docs/time.md
("Changing speed") gives the measured errors (2e-7 on the ramp below with the
default node spacing of 1 rad/s of carrier speed and 1 ms blocks; the error
scales with spacing^2 and block length).
"""

from __future__ import annotations

import json

import numpy as np
import pytest

import planetfmu as pf
from planetfmu.config import GearSet
from planetfmu.dynamics.engine import Engine
from planetfmu.dynamics.speed_interpolation import HOLD, NODE_SPACING, bracket
from planetfmu.errors import InputError

GEARSET = GearSet()
SPEED = GEARSET.operation.input_speed  # rad/s
TORQUE = GEARSET.operation.input_torque  # N*m
BOUND = 1e-6  # of the RMS: the accuracy bound for continuous speed


def _ramp(duration: float, step: float, start: float, end: float) -> pf.InputSchedule:
    """Sun speed from ``start`` to ``end`` (rad/s) over ``duration`` (s), a new value every ``step`` (s)."""
    t = np.arange(round(duration / step)) * step
    return pf.InputSchedule(t, start + (end - start) * t / duration, np.full(t.size, TORQUE))


def _relative_rms(actual, expected) -> float:
    return float(np.sqrt(np.mean((actual - expected) ** 2) / np.mean(expected**2)))


def _errors(fast, exact) -> dict[str, float]:
    names = ("signal", "ring_acc_x", "ring_acc_y", "carrier_angle")
    errors = {name: _relative_rms(getattr(fast, name), getattr(exact, name)) for name in names}
    errors["v"] = max(_relative_rms(a, b) for a, b in zip(fast.v.T, exact.v.T))
    return errors


def test_bracket_weights_reproduce_the_speed():
    for speed in (0.0, 0.3, NODE_SPACING, 17.25, 67.56):
        j, w = bracket(speed)
        assert 0 <= w < 1
        assert (1 - w) * j * NODE_SPACING + w * (j + 1) * NODE_SPACING == pytest.approx(speed, abs=1e-12)


@pytest.mark.parametrize("antialias", [True, False], ids=["antialias", "point"])
def test_a_ramp_changing_every_millisecond_matches_the_exact_path(antialias):
    # The top of a run-up (90 % -> 100 % of the paper's speed in 0.1 s, 5x the
    # acceleration of simulations/run_up.py), where the error is largest.
    inputs = _ramp(0.1, 1e-3, 0.9 * SPEED, SPEED)
    fast = pf.simulate(GEARSET, duration=0.1, inputs=inputs, antialias=antialias)
    exact = pf.simulate(GEARSET, duration=0.1, inputs=inputs, antialias=antialias, exact_speed=True)
    errors = _errors(fast, exact)
    assert max(errors.values()) < BOUND, errors
    assert errors["carrier_angle"] < 1e-14  # the mesh phase is exact on both paths


def test_a_speed_changing_every_sample_matches_the_exact_path():
    inputs = _ramp(4e-3, 20e-6, 0.25 * SPEED, 0.26 * SPEED)
    fast = pf.simulate(GEARSET, duration=4e-3, inputs=inputs, antialias=False)
    exact = pf.simulate(GEARSET, duration=4e-3, inputs=inputs, antialias=False, exact_speed=True)
    errors = _errors(fast, exact)
    assert max(errors.values()) < BOUND, errors


def test_a_constant_speed_never_interpolates():
    fast, exact = Engine(GEARSET), Engine(GEARSET, exact_speed=True)
    for _ in range(60):
        assert np.array_equal(fast.step(2e-5, SPEED, TORQUE), exact.step(2e-5, SPEED, TORQUE))
        fast.step(2e-5, SPEED, 1.2 * TORQUE)  # a torque change is no speed change
        exact.step(2e-5, SPEED, 1.2 * TORQUE)
    assert not fast.interpolating


def test_a_held_speed_goes_exact_after_the_hold():
    fast, exact = Engine(GEARSET), Engine(GEARSET, exact_speed=True)
    h = 1e-3
    steps = round(HOLD / h)
    new = 0.8 * SPEED
    for k in range(steps + 10):
        a, b = fast.step(h, new, TORQUE), exact.step(h, new, TORQUE)
        assert fast.interpolating == (k < steps - 1), k
    assert _relative_rms(a, b) < BOUND
    # Exact from then on: one decomposition at the held speed, cached.
    assert new in fast._cache


def test_state_restores_bit_for_bit_while_interpolating():
    engine = Engine(GEARSET)
    for k in range(7):
        engine.step(3e-4, SPEED * (1 - 0.01 * k), TORQUE)
    assert engine.interpolating
    saved = json.loads(json.dumps(engine.get_state()))
    twin = Engine(GEARSET)
    twin.set_state(saved)
    for k in range(8):  # through a block end and a node change
        speed = SPEED * (0.93 - 0.01 * k)
        assert np.array_equal(engine.step(3e-4, speed, TORQUE), twin.step(3e-4, speed, TORQUE))
    assert engine.get_state() == twin.get_state()


def test_exact_speed_must_be_a_bool():
    with pytest.raises(InputError, match="exact_speed must be True or False"):
        Engine(GEARSET, exact_speed="yes")
