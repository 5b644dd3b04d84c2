"""Frames: a stream of ``frame_size`` K returns K samples per communication step.

The truth is the batch record of :func:`planetfmu.simulate` at the sample rate
K/h (docs/time.md, "Frames"): frame sample j (0-based over the whole stream)
is the record's sample j + 1 without anti-aliasing and j + 1 - D with it.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

import planetfmu as pf
from planetfmu.config import GearSet
from planetfmu.dynamics.channels import ChannelLayout
from planetfmu.dynamics.kinematics import carrier_speed
from planetfmu.errors import InputError
from planetfmu.runs.stream import GearboxStream, StreamFrame, StreamOutputs

from golden_cases import STREAM_STEPS

GEARSET = GearSet()
SPEED = GEARSET.operation.input_speed  # rad/s
TORQUE = GEARSET.operation.input_torque  # N*m
SAMPLE = 20e-6  # s, the sample interval h/K: K/h = 50 kHz
D = 17  # acquisition delay (samples)
NAN = float("nan")


def _inputs(k: int, change: int) -> tuple[float, float]:
    """Inputs of step k (rad/s, N*m): they change at step ``change``."""
    return (SPEED, TORQUE) if k < change else (0.9 * SPEED, 1.5 * TORQUE)


def _frames(stream: GearboxStream, steps: int, h: float, change: int, first: int = 0) -> list[StreamFrame]:
    return [stream.step_frame(h, *_inputs(k, change)) for k in range(first, first + steps)]


def _rows(frames: list[StreamFrame]) -> list:
    return [(f.values.tolist(), f.carrier_angle_frame.tolist(), f.carrier_angle, f.carrier_speed) for f in frames]


def _state(stream: GearboxStream) -> str:
    return json.dumps(stream.get_state(), sort_keys=True)


def _channels(record) -> np.ndarray:
    """The record's engine channels in ChannelLayout order."""
    return np.column_stack(
        [record.ring_acc_x, record.ring_acc_y, record.sun_mesh_force, record.ring_mesh_force, record.v]
    )


def _relative_rms(actual: np.ndarray, expected: np.ndarray) -> float:
    """Largest relative RMS error over the columns (-)."""
    return float(np.max(np.sqrt(np.mean((actual - expected) ** 2, axis=0) / np.mean(expected**2, axis=0))))


@pytest.mark.parametrize("antialias", [False, True], ids=["point", "antialias"])
@pytest.mark.parametrize("K", [1, 5, 50])
def test_concatenated_frames_are_the_batch_record(K, antialias):
    h = K * SAMPLE
    steps = 400 // K
    change = steps // 2  # a step boundary, also a sample instant of the record
    stream = GearboxStream(GEARSET, antialias=antialias, frame_size=K)
    frames = _frames(stream, steps, h, change)
    assert all(f.values.shape == (K, ChannelLayout(GEARSET.geometry.planets).count) for f in frames)
    values = np.concatenate([f.values for f in frames])
    angles = np.concatenate([f.carrier_angle_frame for f in frames])
    n = values.shape[0]
    speed, torque = zip(_inputs(0, change), _inputs(change, change))
    schedule = pf.InputSchedule(np.array([0.0, change * h]), np.array(speed), np.array(torque))
    record = pf.simulate(
        GEARSET, sample_rate=K / h, antialias=antialias, duration=(n + 1) * SAMPLE, inputs=schedule
    )
    delay = D if antialias else 0
    assert stream.delay_samples == delay
    j = np.arange(n)
    m = j + 1 - delay
    valid = m >= 0
    assert valid.sum() > n / 2 and m[-1] == n - delay < record.time.size
    assert _relative_rms(values[valid], _channels(record)[m[valid]]) < 1e-9
    assert _relative_rms(angles[valid, None], record.carrier_angle[m[valid], None]) < 1e-9
    # The record's inputs changed at the sample the comparison reaches past the change.
    assert record.input_speed[change * K] == speed[1] and record.input_speed[change * K - 1] == speed[0]


@pytest.mark.parametrize("antialias", [False, True], ids=["point", "antialias"])
def test_frame_size_1_is_todays_stream_bit_for_bit(antialias):
    today, framed = GearboxStream(GEARSET, antialias=antialias), GearboxStream(GEARSET, antialias=antialias, frame_size=1)
    for k in range(40):
        inputs = _inputs(k, 20)
        out, frame = today.step(SAMPLE, *inputs), framed.step_frame(SAMPLE, *inputs)
        assert isinstance(out, StreamOutputs)
        assert frame.values.tolist() == [out.values.tolist()]
        assert frame.carrier_angle_frame.tolist() == [out.carrier_angle]
        # K = 1 keeps today's scalars: delayed like the values with antialias.
        assert (frame.carrier_angle, frame.carrier_speed) == (out.carrier_angle, out.carrier_speed)
    assert _state(today) == _state(framed)
    assert "frame_size" not in today.get_state()  # today's state format
    assert isinstance(framed.step(SAMPLE, SPEED, TORQUE), StreamOutputs)


@pytest.mark.parametrize("antialias", [False, True], ids=["point", "antialias"])
def test_frame_size_1_matches_the_golden_stream_written_before_frames(antialias):
    # tests/golden holds the stream of before frames (tests/golden_cases.py, "stream_*"),
    # on the exact path (a decomposition at each new speed).
    golden = np.load(Path(__file__).parent / "golden" / "records.npz")
    name = "stream_antialias" if antialias else "stream_point"
    stream = GearboxStream(GEARSET, antialias=antialias, frame_size=1, exact_speed=True)
    frames = [
        stream.step_frame(2e-5, SPEED if k < 30 else 0.9 * SPEED, 150.0 if k < 40 else 200.0)
        for k in range(STREAM_STEPS)
    ]
    current = {
        "values": np.concatenate([f.values for f in frames]),
        "carrier_angle": np.concatenate([f.carrier_angle_frame for f in frames]),
        "carrier_speed": np.array([f.carrier_speed for f in frames]),
    }
    assert np.array_equal(current["carrier_angle"], [f.carrier_angle for f in frames])
    for column, value in current.items():
        reference = golden[f"{name}/{column}"]
        assert value.shape == reference.shape
        # Bit for bit on the machine that wrote it; 1e-12 of RMS as tests/test_golden.py allows across machines.
        assert np.max(np.abs(value - reference)) <= 1e-12 * np.sqrt(np.mean(reference**2)), column


@pytest.mark.parametrize("antialias", [False, True], ids=["point", "antialias"])
def test_scalars_are_the_undelayed_end_of_step_state(antialias):
    K, h = 5, 5 * SAMPLE
    stream = GearboxStream(GEARSET, antialias=antialias, frame_size=K)
    previous = None
    for k in range(30):
        frame = stream.step(h, *_inputs(k, 10))
        assert isinstance(frame, StreamFrame)
        assert frame.carrier_angle == stream.engine.carrier_angle
        # The new speed shows in the step it is applied, not D samples later.
        assert frame.carrier_speed == carrier_speed(GEARSET, _inputs(k, 10)[0])
        if antialias:  # the frame's angles lag the end of the step by D samples
            lag = frame.carrier_angle - frame.carrier_angle_frame[-1]
            assert lag == pytest.approx(D * SAMPLE * frame.carrier_speed, rel=1e-9) if k >= 14 else lag > 0
        else:
            assert frame.carrier_angle_frame[-1] == pytest.approx(frame.carrier_angle, rel=1e-12)
        if previous is not None:
            assert np.all(np.diff(np.append(previous, frame.carrier_angle_frame)) > 0)
        previous = frame.carrier_angle_frame
    assert stream.delay_steps == (D / K if antialias else 0)


# (step size, speed, torque) of a call a K = 5 stream of h = 1e-4 s must refuse.
REFUSED = {
    "nan step": (NAN, SPEED, TORQUE),
    "zero step": (0.0, SPEED, TORQUE),
    "nan speed": (5 * SAMPLE, NAN, TORQUE),
    "negative speed": (5 * SAMPLE, -1.0, TORQUE),
    "inf torque": (5 * SAMPLE, SPEED, float("inf")),
    "unstable speed": (5 * SAMPLE, 20000.0, TORQUE),
}


# The step size is fixed only with antialias, and only once a step has been made.
REFUSALS = [
    (antialias, before, refused)
    for antialias in (False, True)
    for before in (0, 3)
    for refused in sorted(REFUSED) + ["wrong time"] + (["changed step"] if antialias and before else [])
]


@pytest.mark.parametrize(
    "antialias, before, refused",
    REFUSALS,
    ids=[f"{'antialias' if a else 'point'}-{'later' if b else 'first'}-{r}" for a, b, r in REFUSALS],
)
def test_a_refused_step_changes_nothing(antialias, before, refused):
    K, h = 5, 5 * SAMPLE
    disturbed = GearboxStream(GEARSET, antialias=antialias, frame_size=K)
    reference = GearboxStream(GEARSET, antialias=antialias, frame_size=K)
    _frames(disturbed, before, h, 20)
    _frames(reference, before, h, 20)
    saved = _state(disturbed)
    with pytest.raises(InputError):
        if refused == "changed step":
            disturbed.step(2 * h, SPEED, TORQUE)
        elif refused == "wrong time":
            disturbed.step(h, SPEED, TORQUE, at=disturbed.time + h)
        else:
            disturbed.step(*REFUSED[refused])
    assert _state(disturbed) == saved
    assert _rows(_frames(disturbed, 40, h, 20, before)) == _rows(_frames(reference, 40, h, 20, before))
    assert _state(disturbed) == _state(reference)


@pytest.mark.parametrize("antialias", [False, True], ids=["point", "antialias"])
def test_state_round_trips_through_json_bit_for_bit(antialias):
    K, h = 5, 5 * SAMPLE
    stream = GearboxStream(GEARSET, antialias=antialias, frame_size=K, start_time=2.0)
    _frames(stream, 10, h, 15)
    saved, saved_time = json.loads(_state(stream)), stream.time
    assert len(saved["angles"]) == (D if antialias else 0)
    reference = _rows(_frames(stream, 20, h, 15, 10))
    fresh = GearboxStream(GEARSET, antialias=antialias, frame_size=K)
    fresh.set_state(saved)
    assert fresh.time == saved_time
    assert _rows(_frames(fresh, 20, h, 15, 10)) == reference
    assert _state(fresh) == _state(stream)


def test_a_state_that_does_not_fit_is_refused_and_changes_nothing():
    K, h = 5, 5 * SAMPLE
    stream = GearboxStream(GEARSET, antialias=True, frame_size=K)
    _frames(stream, 3, h, 20)
    before = _state(stream)
    short = json.loads(before)
    short["angles"] = short["angles"][1:]  # a short delay line would shift every reported angle
    with pytest.raises(InputError, match="angles must hold the 17 sample angles"):
        stream.set_state(short)
    with pytest.raises(InputError, match="^the state belongs to a stream of frame_size 1, this one.s is 5$"):
        stream.set_state(GearboxStream(GEARSET, antialias=True).get_state())
    with pytest.raises(InputError, match="^the state belongs to a stream of frame_size 5, this one.s is 1$"):
        GearboxStream(GEARSET, antialias=True).set_state(json.loads(before))
    assert _state(stream) == before


def test_start_time_and_the_communication_point_hold_for_frames():
    K, h = 5, 5 * SAMPLE
    stream = GearboxStream(GEARSET, antialias=True, frame_size=K, start_time=0.5)
    reference = GearboxStream(GEARSET, antialias=True, frame_size=K)
    for k in range(50):
        frame = stream.step(h, SPEED, TORQUE, at=0.5 + k * h)  # a master counting k*h
        expected = reference.step(h, SPEED, TORQUE)
        assert frame.values.tolist() == expected.values.tolist()
    assert stream.time == pytest.approx(0.5 + 50 * h, rel=1e-15)
    with pytest.raises(InputError, match="communication point must be the end of the last step"):
        stream.step(h, SPEED, TORQUE, at=stream.time - h)


@pytest.mark.parametrize("frame_size", [0, -3, 2.0, 1.5, True, "5", None])
def test_a_bad_frame_size_is_refused_by_name(frame_size):
    with pytest.raises(InputError, match=r"frame_size must be an integer >= 1 \(samples per step\), got"):
        GearboxStream(GEARSET, frame_size=frame_size)


def test_point_frames_may_change_the_step_size():
    # Without antialias the step size is free: samples at t + k*h/K of each step.
    stream = GearboxStream(GEARSET, frame_size=4)
    first = stream.step(4 * SAMPLE, SPEED, TORQUE)
    second = stream.step(8 * SAMPLE, SPEED, TORQUE)
    spacing = np.diff(np.append(first.carrier_angle_frame, second.carrier_angle_frame))
    expected = carrier_speed(GEARSET, SPEED) * SAMPLE * np.array([1, 1, 1, 2, 2, 2, 2])
    assert spacing == pytest.approx(expected, rel=1e-9)
