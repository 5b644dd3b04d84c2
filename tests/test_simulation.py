"""Library-level runs: sampling, chunking, inputs, record layout."""

from __future__ import annotations

import numpy as np
import pytest

from planetfmu.errors import InputError
from planetfmu.runs.inputs import InputSchedule
from planetfmu.dynamics.kinematics import kinematics
from planetfmu.runs.batch import record_length, simulate


def test_default_record_is_16_revolutions_at_50_khz(paper_gearset):
    # The documented default: 16 carrier revolutions ~ 1.49 s at 50 kHz.
    n = record_length(paper_gearset)
    assert n == round(16 / kinematics(paper_gearset).carrier_frequency_hz * 50e3)
    assert n / 50e3 == pytest.approx(1.488, abs=1e-3)


def test_sample_instants_are_k_over_fs(paper_gearset):
    record = simulate(paper_gearset, duration=0.01, antialias=False)
    assert np.array_equal(record.time, np.arange(500) / 50e3)
    assert record.carrier_angle[0] == 0.0
    omega_c = 2 * np.pi * kinematics(paper_gearset).carrier_frequency_hz
    assert record.carrier_angle == pytest.approx(omega_c * record.time, rel=1e-12, abs=1e-15)


@pytest.mark.parametrize("antialias, chunk", [(True, 137), (False, 137), (True, 1), (False, 1)])
def test_chunking_does_not_change_the_record(paper_gearset, antialias, chunk):
    one = simulate(paper_gearset, duration=0.004, antialias=antialias, chunk_samples=100000)
    many = simulate(paper_gearset, duration=0.004, antialias=antialias, chunk_samples=chunk)
    for name, column in one.columns().items():
        assert many.columns()[name] == pytest.approx(column, rel=1e-10, abs=1e-12), name


def test_columns_layout(paper_gearset):
    record = simulate(paper_gearset, duration=0.001)
    names = list(record.columns())
    assert names == ["time", "signal", "ring_acc_x", "ring_acc_y", "carrier_angle"] + [
        f"v_{i}" for i in range(1, 5)
    ] + [f"mf_{i}" for i in range(1, 5)] + ["ring_acc_fixed_x", "ring_acc_fixed_y"]  # added last (docs/usage.md)


def _low_pass(x, fs, cutoff=5e3):
    spectrum = np.fft.rfft(x)
    spectrum[np.fft.rfftfreq(x.size, 1 / fs) > cutoff] = 0
    return np.fft.irfft(spectrum, x.size)


def test_acquisition_converges_to_the_unaliased_signal(paper_gearset):
    # Point samples at 50 kHz are badly aliased (mesh harmonic 51 folds onto
    # 1000 Hz).  Point samples at a rate R alias less, as 1/R; their content
    # below 5 kHz must approach the 50 kHz anti-aliased record.
    from planetfmu.dynamics.engine import Engine

    duration = 0.1
    acquired = _low_pass(simulate(paper_gearset, duration=duration).ring_acc_y, 50e3)
    errors = []
    for rate in (1.6e6, 6.4e6):
        n = int(round(duration * rate))
        fine = Engine(paper_gearset).advance(duration, sample_times=np.arange(n) / rate).values[:, 1]
        reference = _low_pass(fine, rate)[:: int(rate / 50e3)]
        inner = slice(500, -500)  # away from the ends of the periodic FFT filter
        diff = reference[inner] - acquired[inner]
        errors.append(np.sqrt(np.mean(diff**2) / np.mean(reference[inner] ** 2)))
    assert errors[1] < errors[0] / 2.5  # first-order convergence in 1/R
    assert errors[1] < 3e-3


def test_constant_schedule_equals_operating_point(paper_gearset):
    op = paper_gearset.operation
    plain = simulate(paper_gearset, duration=0.005)
    scheduled = simulate(
        paper_gearset, duration=0.005, inputs=InputSchedule.constant(op.input_speed, op.input_torque)
    )
    assert np.array_equal(plain.signal, scheduled.signal)


def test_torque_step_from_input_schedule(paper_gearset, tmp_path):
    path = tmp_path / "inputs.csv"
    path.write_text("time,input_torque\n0,150\n0.01,300\n")
    inputs = InputSchedule.from_csv(path, paper_gearset)
    record = simulate(paper_gearset, duration=0.02, inputs=inputs, antialias=False)
    assert np.all(record.input_torque[record.time < 0.01] == 150)
    assert np.all(record.input_torque[record.time >= 0.01] == 300)
    before = simulate(paper_gearset, duration=0.02, antialias=False)
    # Held inputs: the sample at t = 0.01 closes the last 150 N*m step.  The two
    # runs batch their mesh cycles differently (one call or two), so they agree
    # to round-off (measured 5e-13 N of ~1e3 N), not bit for bit; a torque
    # applied one step early would differ by about half the mesh force.
    same = record.time <= 0.01
    scale = np.abs(before.ring_mesh_force).max()
    assert np.abs(record.ring_mesh_force[same] - before.ring_mesh_force[same]).max() <= 1e-14 * scale * 100
    assert record.ring_mesh_force[-1].mean() > 1.5 * before.ring_mesh_force[-1].mean()


@pytest.mark.parametrize(
    "text, fragment",
    [
        ("speed,input_torque\n0,1\n", "first column must be 'time'"),
        ("time,input_power\n0,1\n", "must be input_speed and/or one torque"),
        ("time,input_torque,load_torque\n0,1,2\n", "input_torque .on the sun. or load_torque"),
        ("time,input_speed\n0,10\n0,20\n", "strictly increasing"),
        ("time,input_speed\n0,-5\n", "input_speed must be >= 0"),
        ("time,input_torque\n0,nan\n", "input_torque must be finite"),
        ("time,input_torque\n0,abc\n", "could not convert"),
        ("time,input_torque\n", "at least one row"),
    ],
)
def test_bad_input_files(tmp_path, text, fragment):
    path = tmp_path / "in.csv"
    path.write_text(text)
    with pytest.raises(InputError, match=fragment):
        InputSchedule.from_csv(path)


@pytest.mark.parametrize(
    "kwargs, fragment",
    [
        (dict(duration=1.0, revolutions=2.0), "either duration or revolutions"),
        (dict(duration=-1.0), "duration must be a finite number > 0"),
        (dict(sample_rate=0.0), "sample_rate must be a finite number > 0"),
        (dict(coupling="both"), "coupling must be one of"),
        (dict(start="moving"), "start must be one of"),
    ],
)
def test_bad_options(paper_gearset, kwargs, fragment):
    with pytest.raises(InputError, match=fragment):
        simulate(paper_gearset, **kwargs)


def test_schedule_rows_on_communication_points_take_effect_there():
    # Rows at m*1 ms and samples at k/fs: computed instants land an ulp either
    # side of a row; each row must apply from its own sample on (found by the
    # run-up study: 43 of 300 steps took the previous speed).
    import planetfmu as pf

    rows = np.arange(300) * 1e-3
    speeds = 100.0 + np.arange(300)
    schedule = pf.InputSchedule(rows, speeds, np.full(300, 150.0))
    k = np.arange(300 * 50)
    speed, _ = schedule.at(k / 50e3)
    assert np.array_equal(speed, speeds[k // 50])
