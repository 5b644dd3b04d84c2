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


def test_a_state_saved_while_interpolating_restores_into_an_exact_engine():
    source = Engine(GEARSET)
    source.step(1e-4, 0.95 * SPEED, TORQUE)
    assert source.interpolating
    exact, reference = Engine(GEARSET, exact_speed=True), Engine(GEARSET, exact_speed=True)
    reference.step(1e-4, 0.95 * SPEED, TORQUE)
    exact.set_state(source.get_state())
    assert not exact.interpolating
    # From then on the exact path: a new speed is decomposed, the phase follows it.
    for _ in range(30):
        a, b = exact.step(1e-4, 0.8 * SPEED, TORQUE), reference.step(1e-4, 0.8 * SPEED, TORQUE)
    assert exact.phase == pytest.approx(reference.phase, rel=1e-12)
    assert _relative_rms(a, b) < BOUND


def test_a_refused_step_builds_nothing():
    engine = Engine(GEARSET)
    engine.step(1e-3, 0.96 * SPEED, TORQUE)
    before = engine.get_state(), list(engine._cache), list(engine._nodes)
    with pytest.raises(InputError, match="input_torque"):
        engine.step(0.03, 0.951 * SPEED, float("nan"))  # long enough to reach the hold
    with pytest.raises(InputError, match="input_torque"):
        engine.step_means(0.03, 0.951 * SPEED, float("nan"), 8)
    assert (engine.get_state(), list(engine._cache), list(engine._nodes)) == before


@pytest.mark.parametrize(
    "change",
    [
        lambda s: s.update(weights=[2.0, -1.0]),
        lambda s: s.update(block_left=None),
        lambda s: s["tracks"][1].update(phase=[s["tracks"][1]["phase"][0] + 0.5, 0.0]),
        lambda s: s.update(nodes=[s["nodes"][0] + 3, s["nodes"][1] + 3]),
        lambda s: s["tracks"][0].update(z_real=[float("nan")] * len(s["tracks"][0]["z_real"])),
    ],
    ids=["weights", "no-block", "clocks", "nodes", "nan"],
)
def test_inconsistent_states_are_refused_and_change_nothing(change):
    engine = Engine(GEARSET)
    engine.step(3e-4, 0.97 * SPEED, TORQUE)
    state = json.loads(json.dumps(engine.get_state()))
    change(state)
    before = engine.get_state(), list(engine._nodes)
    with pytest.raises(InputError, match="not an engine state"):
        engine.set_state(state)
    assert (engine.get_state(), list(engine._nodes)) == before


def test_a_long_call_after_a_speed_change_matches_the_exact_path():
    fast, exact = Engine(GEARSET), Engine(GEARSET, exact_speed=True)
    times = np.arange(1, 5001) / 50e3
    a = fast.advance(0.1, 0.9 * SPEED, TORQUE, sample_times=times).values
    b = exact.advance(0.1, 0.9 * SPEED, TORQUE, sample_times=times).values
    assert not fast.interpolating  # exact after the 20 ms hold, within the call
    assert _relative_rms(a, b) < BOUND
    edges = np.arange(8 * 5000 + 1) / 400e3
    a = fast.advance(0.1, 0.85 * SPEED, TORQUE, mean_edges=edges).values
    b = exact.advance(0.1, 0.85 * SPEED, TORQUE, mean_edges=edges).values
    assert _relative_rms(a, b) < BOUND


# ----- a speed that changes within one call (Engine.advance_profile) ---------------------------------
def test_a_held_profile_on_the_exact_path_equals_advance():
    times = np.arange(1, 501) / 50e3
    a = Engine(GEARSET, exact_speed=True).advance(0.01, sample_times=times)
    b = Engine(GEARSET, exact_speed=True).advance_profile([0.0, 0.004, 0.01], [SPEED, SPEED], TORQUE, sample_times=times)
    assert np.max(np.abs(a.values - b.values)) < 1e-12 * np.abs(a.values).max()
    assert np.allclose(a.carrier_angle, b.carrier_angle, rtol=0, atol=1e-12)


def test_a_ramp_advances_the_phase_by_its_exact_integral():
    from planetfmu.dynamics.kinematics import carrier_speed, mesh_frequency

    engine = Engine(GEARSET, input_speed=0.5 * SPEED)
    slope = 2000.0  # rad/s^2
    engine.advance_profile([0.0, 0.01], [0.5 * SPEED], TORQUE, slopes=[slope])
    per_speed = mesh_frequency(GEARSET, carrier_speed(GEARSET, 1.0))  # Hz per rad/s of sun speed
    exact = per_speed * (0.5 * SPEED * 0.01 + 0.5 * slope * 0.01**2)
    assert engine.phase == pytest.approx(exact, rel=1e-13)
    assert engine.input_speed == pytest.approx(0.5 * SPEED + slope * 0.01, rel=1e-14)


def test_held_steps_converge_to_the_ramp():
    # The ramp's switching instants are exact; a staircase of n held steps at
    # the pieces' mid speeds approaches it as n grows (phase error ~ 1/n^2).
    # A gentle ramp keeps both runs in the same 1 ms blocks at the same mean
    # speeds, so only the phase differs.
    times = np.arange(1, 101) / 50e3
    start, slope, span = 0.6 * SPEED, 30.0, 2e-3
    ramp = Engine(GEARSET, input_speed=start).advance_profile([0.0, span], [start], TORQUE, slopes=[slope], sample_times=times)
    errors = []
    for n in (10, 40, 160):
        knots = np.linspace(0.0, span, n + 1)
        mid = start + slope * (knots[:-1] + knots[1:]) / 2
        steps = Engine(GEARSET, input_speed=start).advance_profile(knots, mid, TORQUE, sample_times=times)
        errors.append(_relative_rms(steps.values, ramp.values))
    assert errors[0] / errors[1] > 10 and errors[1] / errors[2] > 10  # 16 for 1/n^2
    assert errors[2] < 2 * errors[0] * (10 / 160) ** 2


@pytest.mark.parametrize(
    "arguments, fragment",
    [
        (dict(knot_times=[0.0, 1e-3], input_speeds=[-1.0]), "input_speeds"),
        (dict(knot_times=[0.0, 1e-3, 1e-3], input_speeds=[SPEED, SPEED]), "increase strictly"),
        (dict(knot_times=[0.0, 1e-3], input_speeds=[10.0], slopes=[-20000.0]), ">= 0 over every piece"),
        (dict(knot_times=[0.0, 1e-3], input_speeds=[SPEED], sample_times=[2e-3]), "sample_times"),
    ],
)
def test_bad_profiles_are_refused_and_change_nothing(arguments, fragment):
    engine = Engine(GEARSET)
    before = engine.get_state()
    with pytest.raises(InputError, match=fragment):
        engine.advance_profile(input_torque=TORQUE, **arguments)
    assert engine.get_state() == before


def test_a_profile_through_an_unstable_speed_is_refused_before_anything_changes():
    import dataclasses

    from planetfmu.config import Damping

    gearset = dataclasses.replace(GEARSET, damping=Damping(stiffness_coefficient=5e-7))
    engine = Engine(gearset)
    engine.step(1e-4, SPEED, TORQUE)
    before = engine.get_state()
    unstable = 4861 * 2 * np.pi / 60  # rad/s: rho 1.15 with this damping (tests/test_stability.py)
    with pytest.raises(InputError, match="unstable"):
        engine.advance_profile([0.0, 1e-3, 2e-3], [SPEED, unstable], TORQUE)
    assert engine.get_state() == before


# ----- input schedules interpolated linearly (--interpolate linear) ------------------------------------
def test_a_linear_schedule_turns_the_carrier_by_the_exact_integral():
    from planetfmu.dynamics.kinematics import carrier_speed

    schedule = pf.InputSchedule(np.array([0.0, 0.02]), np.array([0.5 * SPEED, 0.6 * SPEED]), np.full(2, TORQUE), "linear")
    record = pf.simulate(GEARSET, duration=0.02, inputs=schedule, antialias=False)
    t = record.time
    acceleration = 0.1 * SPEED / 0.02  # rad/s^2 of sun speed
    exact = carrier_speed(GEARSET, 1.0) * (0.5 * SPEED * t + 0.5 * acceleration * t**2)
    assert np.max(np.abs(record.carrier_angle - exact)) < 1e-12 * exact[-1]
    # The recorded speed is the schedule's, linear between the rows.
    assert np.allclose(record.input_speed, 0.5 * SPEED + acceleration * t, rtol=1e-14, atol=0)


def test_linear_interpolation_is_checked_and_the_fmu_masters_refuse_it():
    with pytest.raises(InputError, match="interpolation must be one of hold, linear"):
        pf.InputSchedule(np.array([0.0]), np.array([SPEED]), np.array([TORQUE]), "cubic")
    linear = pf.InputSchedule(np.array([0.0, 0.01]), np.array([SPEED, 0.9 * SPEED]), np.full(2, TORQUE), "linear")
    from planetfmu.runs.batch import prepare_run

    with pytest.raises(InputError, match="interpolation 'linear'.*FMUs cannot take"):
        prepare_run(GEARSET, duration=0.01, revolutions=None, sample_rate=50e3, coupling="paper", inputs=linear, chunk_samples=100)


def test_a_ramp_down_to_exactly_zero_speed_is_accepted():
    # 2 rad/s at -500 rad/s^2 reaches 0 at 4 ms; the blocks cut the ramp where their own end speed comes
    # out a rounding below 0, which must count as 0 (it was refused as a negative mesh frequency).
    engine = Engine(GEARSET, input_speed=2.0)
    samples = engine.advance_profile([0.0, 0.004, 0.006], [2.0, 0.0], TORQUE, slopes=[-500.0, 0.0],
                                     sample_times=np.arange(1, 301) * 2e-5)
    assert engine.input_speed == 0.0 and np.all(np.isfinite(samples.values))
    with pytest.raises(InputError, match=">= 0 over every piece"):  # a real negative speed is still refused
        Engine(GEARSET, input_speed=2.0).advance_profile([0.0, 0.005], [2.0], TORQUE, slopes=[-500.0])
