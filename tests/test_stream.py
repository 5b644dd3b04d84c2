"""The streaming gearbox: a refused step changes nothing, time and state are the stream's own.

Every refused call must leave the stream exactly as it was, so "refused step,
then valid steps" equals an undisturbed stream bit for bit (the same code path
runs the same arithmetic).
"""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from planetfmu.config import GearSet
from planetfmu.errors import InputError
from planetfmu.runs.stream import GearboxStream
from planetfmu.signals.acquisition import AntiAliasFilter

H = 2e-5  # s
SPEED = GearSet().operation.input_speed  # rad/s
TORQUE = 150.0  # N*m
NAN, INF = float("nan"), float("inf")

# (step size, input speed, input torque) of a step the stream must refuse.
REFUSED = {
    "nan step": (NAN, SPEED, TORQUE),
    "inf step": (INF, SPEED, TORQUE),
    "zero step": (0.0, SPEED, TORQUE),
    "negative step": (-H, SPEED, TORQUE),
    "nan speed": (H, NAN, TORQUE),
    "negative speed": (H, -1.0, TORQUE),
    "inf torque": (H, SPEED, INF),
    "unstable speed": (H, 20000.0, TORQUE),  # beyond the centripetal stability limit
}


def _run(stream: GearboxStream, steps: int, h: float = H) -> list[tuple]:
    rows = []
    for k in range(steps):
        out = stream.step(h, SPEED if k < 20 else 0.9 * SPEED, TORQUE if k < 30 else 200.0)
        rows.append((out.carrier_angle, out.carrier_speed, out.values.tolist()))
    return rows


def _state(stream: GearboxStream) -> str:
    return json.dumps(stream.get_state(), sort_keys=True)


@pytest.fixture(scope="module")
def undisturbed():
    """40 steps of an undisturbed stream per antialias setting, and its final state."""
    runs = {}
    for antialias in (False, True):
        stream = GearboxStream(GearSet(), antialias=antialias)
        runs[antialias] = (_run(stream, 40), _state(stream))
    return runs


@pytest.mark.parametrize("antialias", [False, True], ids=["point", "antialias"])
@pytest.mark.parametrize("refused", sorted(REFUSED))
def test_a_refused_first_step_changes_nothing(undisturbed, antialias, refused):
    stream = GearboxStream(GearSet(), antialias=antialias)
    before = _state(stream)
    with pytest.raises(InputError):
        stream.step(*REFUSED[refused])
    assert _state(stream) == before
    rows, final = undisturbed[antialias]
    assert _run(stream, 40) == rows  # bit for bit
    assert _state(stream) == final


LATER = [(antialias, refused) for antialias in (False, True) for refused in sorted(REFUSED)] + [(True, "changed step")]


@pytest.mark.parametrize("antialias, refused", LATER, ids=[f"{'antialias' if a else 'point'}-{r}" for a, r in LATER])
def test_a_refused_later_step_changes_nothing(antialias, refused):
    disturbed, reference = GearboxStream(GearSet(), antialias=antialias), GearboxStream(GearSet(), antialias=antialias)
    _run(disturbed, 5)
    _run(reference, 5)
    before = _state(disturbed)
    call = (2 * H, SPEED, TORQUE) if refused == "changed step" else REFUSED[refused]
    with pytest.raises(InputError):
        disturbed.step(*call)
    assert _state(disturbed) == before
    assert _run(disturbed, 40) == _run(reference, 40)


@pytest.mark.parametrize("antialias", [False, True], ids=["point", "antialias"])
def test_nan_step_size_is_refused_by_name(antialias):
    stream = GearboxStream(GearSet(), antialias=antialias)
    _run(stream, 3)
    with pytest.raises(InputError, match="step size must be a finite number > 0 s, got nan"):
        stream.step(NAN, SPEED, TORQUE)


def test_a_changed_step_with_antialias_names_both_sizes():
    stream = GearboxStream(GearSet(), antialias=True)
    stream.step(H, SPEED, TORQUE)
    with pytest.raises(InputError, match=r"step size must stay 2e-05 s with anti-aliasing on .*got 4e-05"):
        stream.step(2 * H, SPEED, TORQUE)
    # The ulp-rounded step of a nanosecond master is the same step.
    stream.step(H * (1 + 1e-15), SPEED, TORQUE)


def test_the_delay_line_stays_bounded_and_the_carrier_turns():
    # After the fix of a refused first step the delay line keeps D+1 entries
    # and the reported (delayed) carrier angle advances every step.
    stream = GearboxStream(GearSet(), antialias=True)
    with pytest.raises(InputError):
        stream.step(H, NAN, TORQUE)
    angles = [stream.step(H, SPEED, TORQUE).carrier_angle for _ in range(100)]
    assert len(stream.get_state()["history"]) == stream.delay_steps + 1
    increments = np.diff(angles)
    expected = stream.outputs().carrier_speed * H
    assert increments == pytest.approx(np.full(99, expected), rel=1e-9)


@pytest.mark.parametrize("antialias", [False, True], ids=["point", "antialias"])
def test_time_starts_at_start_time_and_follows_the_callers_clock(antialias):
    stream = GearboxStream(GearSet(), antialias=antialias, start_time=0.5)
    assert stream.time == 0.5
    first = stream.step(H, SPEED, TORQUE, at=0.5)
    assert stream.time == 0.5 + H
    # The carrier angle counts from start_time: the same angles as a stream from 0.
    reference = GearboxStream(GearSet(), antialias=antialias)
    assert first.carrier_angle == reference.step(H, SPEED, TORQUE).carrier_angle
    # A master counting k*h (not repeated addition) is a few ulps off: accepted.
    for k in range(2, 200):
        stream.step(H, SPEED, TORQUE, at=0.5 + (k - 1) * H)
    assert stream.time == pytest.approx(0.5 + 199 * H, rel=1e-15)


def test_a_step_from_another_instant_is_refused_and_changes_nothing():
    stream = GearboxStream(GearSet(), antialias=True)
    stream.step(H, SPEED, TORQUE, at=0.0)
    before = _state(stream)
    with pytest.raises(InputError, match=r"communication point must be the end of the last step, 2e-05 s, got 6e-05 s"):
        stream.step(H, SPEED, TORQUE, at=6e-5)  # a skipped step
    with pytest.raises(InputError, match="got 0.0"):
        stream.step(H, SPEED, TORQUE, at=0.0)  # a repeated step
    assert _state(stream) == before
    stream.step(H, SPEED, TORQUE, at=H)


def test_bad_start_time_is_refused():
    with pytest.raises(InputError, match="start_time must be a finite number"):
        GearboxStream(GearSet(), start_time=NAN)


@pytest.mark.parametrize("antialias", [False, True], ids=["point", "antialias"])
def test_state_restores_bit_for_bit_through_json(antialias):
    stream = GearboxStream(GearSet(), antialias=antialias, start_time=1.0)
    _run(stream, 10)
    saved, saved_time = json.loads(_state(stream)), stream.time
    reference = _run(stream, 30)
    fresh = GearboxStream(GearSet(), antialias=antialias)
    fresh.set_state(saved)
    assert fresh.time == saved_time
    assert _run(fresh, 30) == reference
    before = GearboxStream(GearSet(), antialias=antialias)
    before.set_state(json.loads(_state(GearboxStream(GearSet(), antialias=antialias))))  # saved before any step
    assert _run(before, 30) == _run(GearboxStream(GearSet(), antialias=antialias), 30)


def test_a_bad_state_is_refused_and_changes_nothing():
    stream = GearboxStream(GearSet(), antialias=True)
    _run(stream, 3)
    before = _state(stream)
    state = json.loads(before)
    state["fir"]["pending"] = [row[:-1] for row in state["fir"]["pending"]]  # one channel short
    with pytest.raises(InputError, match="pending"):
        stream.set_state(state)
    assert _state(stream) == before
    state = json.loads(before)
    state["history"] = state["history"][1:]  # a short delay line would shift every reported angle
    with pytest.raises(InputError, match="history"):
        stream.set_state(state)
    assert _state(stream) == before


def test_stream_delay_is_the_filters():
    assert GearboxStream(GearSet(), antialias=True).delay_steps == AntiAliasFilter(50e3).delay_samples == 17
    assert GearboxStream(GearSet()).delay_steps == 0
    assert math.isfinite(GearboxStream(GearSet()).outputs().carrier_speed)
