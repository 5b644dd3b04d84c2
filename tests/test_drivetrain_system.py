"""The five-FMU drivetrain under fmpy and libcosim: physics of the system, the two masters, the files.

Oracles: lossless power balance of the gear set in steady state; the PI
controller's zero steady-state error (integral action); the mesh force's
proportionality to the transmitted torque; a second master (libcosim, the
same Jacobi scheme); the library's own simulate() driven by the recorded
speed and torque history.
"""

from __future__ import annotations

import dataclasses
import json
import zipfile

import numpy as np
import pytest

import planetfmu as pf
from planetfmu.config import Damping, GearSet
from planetfmu.errors import InputError
from planetfmu.masters.drivetrain import prepare, run, write_system
from planetfmu.masters.drivetrain_scenario import DrivetrainScenario
from planetfmu.masters.libcosim_master import libcosim_available
from planetfmu.reports.drivetrain_figures import read_table

GS = GearSet()
# Shorter than the default: a 1 s ramp, a load step at 2.5 s.  After each
# the speed error decays about tenfold per 0.5 s (measured on the default
# run: 1.5e-2 at the end of its ramp, 1e-3 0.5 s later, 7e-5 after 1 s).
SCENARIO = DrivetrainScenario(duration=3.5, ramp_time=1.0, load_step_time=2.5, steady_window=0.5)


def relative_rms(actual, expected) -> float:
    scale = np.sqrt(np.mean(np.asarray(expected) ** 2))
    return float(np.sqrt(np.mean((np.asarray(actual) - expected) ** 2)) / (scale if scale > 0 else 1.0))


@pytest.fixture(scope="module")
def fmu_dir(tmp_path_factory):
    return tmp_path_factory.mktemp("drivetrain_fmus")


@pytest.fixture(scope="module")
def fmpy_run(fmu_dir, tmp_path_factory):
    out = tmp_path_factory.mktemp("drivetrain_fmpy")
    return out, run(GS, SCENARIO, out, master="fmpy", fmu_dir=fmu_dir)


@pytest.fixture(scope="module")
def libcosim_run(fmu_dir, fmpy_run, tmp_path_factory):
    if not libcosim_available():
        pytest.skip("libcosimpy is not installed")
    out = tmp_path_factory.mktemp("drivetrain_libcosim")
    return out, run(GS, SCENARIO, out, master="libcosim", fmu_dir=fmu_dir)


def test_power_in_equals_power_out_in_steady_state(fmpy_run):
    out, data = fmpy_run
    steady = data["steady"]
    assert data["completed"] and data["error"] is None
    assert abs(steady["power_ratio"] - 1) < 1e-4  # measured 6e-6: the model's constrained rigid rotation
    assert steady["power_balanced_1e-4"] is True
    assert abs(steady["torque_balance"]) < 1e-4  # sun + ring = carrier
    assert json.loads((out / "summary.json").read_text()) == json.loads(json.dumps(data))


def test_the_speed_follows_the_command(fmpy_run):
    out, data = fmpy_run
    table = read_table(out / "drivetrain.csv")
    # Integral action leaves no steady-state error: 1 s after the load step it
    # is down to 1e-4 (the PI's slow mode decays tenfold per 0.5 s).
    assert abs(table["motor_speed"][-1] / table["speed_command"][-1] - 1) < 2e-4
    assert abs(data["steady"]["speed_error"]) < 1e-3  # the window's mean, from 0.5 s after the step
    settled = (table["time"] > 2.0) & (table["time"] < SCENARIO.load_step_time)
    np.testing.assert_allclose(table["motor_speed"][settled], table["speed_command"][settled], rtol=1e-3)
    ratio = 39 / 132
    np.testing.assert_allclose(table["carrier_speed"], ratio * np.concatenate([[0.0], table["motor_speed"][:-1]]),
                               rtol=1e-12, atol=1e-12)  # the carrier at t_m turned at the sun speed held over the step


def test_the_load_step_raises_the_mean_mesh_force_in_the_load_ratio(fmpy_run):
    _, data = fmpy_run
    step = data["load_step"]
    # Same speed before and after (fan law unchanged), load 1 + 0.2: the mesh
    # force follows the transmitted torque.  The fan law's torque goes as w^2,
    # so the windows' speed errors (below 1e-3) allow 2e-3.
    assert step["ratio"] == pytest.approx(1.2, rel=2e-3)


def test_both_masters_write_the_same_files(fmpy_run, libcosim_run):
    # Both run the Jacobi scheme: no shift between the records (docs/drivetrain.md).
    for name in ("drivetrain.csv", "vibration.csv"):
        a, b = read_table(fmpy_run[0] / name), read_table(libcosim_run[0] / name)
        assert a.keys() == b.keys() and a["time"].shape == b["time"].shape
        for column in a:
            assert relative_rms(b[column], a[column]) < 1e-9, (name, column)
    assert libcosim_run[1]["steady"]["power_ratio"] == pytest.approx(fmpy_run[1]["steady"]["power_ratio"], abs=1e-9)


def test_the_vibration_record_is_simulate_driven_by_the_recorded_history(fmpy_run):
    out, _ = fmpy_run
    table = read_table(out / "drivetrain.csv")
    vibration = read_table(out / "vibration.csv")
    # Over step m the gearbox held the motor speed and the shaft torque read at t_m.
    g = GS.geometry
    inputs = pf.InputSchedule(
        table["time"], table["motor_speed"], table["shaft_torque"] * g.sun_teeth / (g.sun_teeth + g.ring_teeth)
    )
    fs = SCENARIO.frame_size / SCENARIO.step
    n = vibration["time"].size
    record = pf.simulate(GS, duration=(n - 0.5) / fs, sample_rate=fs, inputs=inputs, antialias=SCENARIO.antialias)
    np.testing.assert_allclose(vibration["time"], record.time[:n], rtol=0, atol=1e-9 / fs)
    expected = {"signal": record.signal, "ring_acc_x": record.ring_acc_x, "ring_acc_y": record.ring_acc_y,
                "carrier_angle_frame": record.carrier_angle}
    for i in range(g.planets):
        expected[f"v_{i + 1}"] = record.v[:, i]
        expected[f"ring_mesh_force_{i + 1}"] = record.ring_mesh_force[:, i]
        expected[f"sun_mesh_force_{i + 1}"] = record.sun_mesh_force[:, i]
    for column, values in expected.items():
        assert relative_rms(vibration[column], values[:n]) < 1e-9, column


@pytest.mark.parametrize("master", ["fmpy", "libcosim"])
def test_an_fmu_that_fails_stops_the_run_and_leaves_readable_files(fmu_dir, tmp_path, master):
    # Low damping (docs/stability.md: b = 1e-7 s is unstable from about 890 rpm
    # on): the run-up reaches an unstable speed and the gearbox refuses it.
    if master == "libcosim" and not libcosim_available():
        pytest.skip("libcosimpy is not installed")
    weak = dataclasses.replace(GS, damping=Damping(stiffness_coefficient=1e-7))
    scenario = dataclasses.replace(SCENARIO, duration=0.4, ramp_time=0.3, steady_window=None)
    data = run(weak, scenario, tmp_path, master=master, fmu_dir=fmu_dir)
    assert data["completed"] is False
    assert "step" in data["error"].lower()
    if master == "fmpy":  # libcosim prints the FMU's message in its own log
        assert "PlanetaryGearbox" in data["error"] and "rpm" in data["error"]
    table = read_table(tmp_path / "drivetrain.csv")
    vibration = read_table(tmp_path / "vibration.csv")
    assert 100 < table["time"].size < scenario.steps + 1  # past the first block: every observed point written
    assert table["time"][-1] == pytest.approx((table["time"].size - 1) * scenario.step)
    assert vibration["time"].size > 0 and np.all(np.isfinite(vibration["signal"]))
    assert json.loads((tmp_path / "summary.json").read_text())["error"] == data["error"]


def test_the_system_files(fmu_dir, tmp_path):
    from fmpy.ssp.simulation import simulate_ssp
    from fmpy.ssp.ssd import Parameter, ParameterSet, read_ssd, read_ssv

    setup = prepare(GS, SCENARIO, fmu_dir)
    osp, ssp = write_system(GS, SCENARIO, setup, fmu_dir)
    text = osp.read_text()
    assert text.count("<VariableGroupConnection>") == 3 and "Algorithm>fixedStep<" in text
    with zipfile.ZipFile(ssp) as archive:
        names = set(archive.namelist())
        archive.extractall(tmp_path)
    assert {f"resources/{p.name}" for p in setup.fmus.values()} <= names
    ssd = read_ssd(str(ssp))
    assert sorted(c.name for c in ssd.system.elements) == sorted(setup.fmus)
    flanges = [c for c in ssd.system.connections if "sensor" not in (c.startElement, c.endElement)]
    assert len(flanges) == 6
    # The package runs: fmpy's SSP runner ignores the packages' bindings, so
    # its parameter sets are handed over as fmpy expects ("<component>.<variable>").
    parameters = []
    for name in setup.fmus:
        for parameter in read_ssv(str(tmp_path / "resources" / f"{name}.ssv")).parameters:
            value = parameter.value
            if parameter.type == "Boolean":
                value = value.strip().lower() == "true"
            parameters.append(Parameter(name=f"{name}.{parameter.name}", type=parameter.type, value=value))
    table = simulate_ssp(str(ssp), stop_time=0.0495, step_size=SCENARIO.step, parameter_set=ParameterSet(parameters=parameters))
    assert len(table) == 50
    assert table["motor.speed"][-1] > 1.0  # the start values hold the command at the target: it runs up
    assert np.all(np.isfinite(table["gearbox.sun_torque"]))


def test_bad_scenarios_list_every_problem():
    with pytest.raises(InputError) as caught:
        DrivetrainScenario(duration=-1, step=1.5e-10, frame_size=0, ramp_time=0, coupling="x")
    message = str(caught.value)
    for name in ("duration", "step", "frame_size", "ramp_time", "coupling"):
        assert name in message
    with pytest.raises(InputError, match="unknown drivetrain scenario option"):
        DrivetrainScenario.with_options(durration=1.0)
    with pytest.raises(InputError, match="frame_size 1 with antialias"):
        DrivetrainScenario(frame_size=1)


def test_cli_runs_the_drivetrain(fmu_dir, tmp_path):
    from planetfmu.cli import main

    status = main(["drivetrain", "--duration", "0.05", "--out", str(tmp_path), "--fmu-dir", str(fmu_dir), "--no-figures"])
    assert status == 0
    assert read_table(tmp_path / "drivetrain.csv")["time"].size == 51
    assert main(["drivetrain", "--duration", "0.0505", "--out", str(tmp_path)]) == 2  # not a whole number of steps


def test_the_figures_are_drawn_from_the_files(fmpy_run):
    from planetfmu.reports.drivetrain_figures import draw_drivetrain

    out, _ = fmpy_run
    paths = draw_drivetrain(GS, SCENARIO, out)
    assert [p.name for p in paths] == ["drivetrain.png", "vibration.png"]
    for path in paths:
        assert path.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and path.stat().st_size > 20_000
