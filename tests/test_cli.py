"""Command line: outputs, JSON keys, and one-line errors with exit status 2."""

from __future__ import annotations

import json
import subprocess
import sys

import pytest

from planetfmu.cli import main


def run(capsys, *args):
    code = main(list(args))
    out, err = capsys.readouterr()
    return code, out, err


def test_info_json(capsys):
    code, out, _ = run(capsys, "info", "--json")
    data = json.loads(out)
    assert code == 0
    assert set(data) == {
        "sun_frequency_hz",
        "carrier_frequency_hz",
        "mesh_frequency_hz",
        "planet_pass_frequency_hz",
        "ratio",
        "sun_fault_frequency_hz",
        "planet_fault_frequency_hz",
        "ring_fault_frequency_hz",
        "hunting_period_s",
    }
    assert data["ratio"] == pytest.approx(0.2955, abs=5e-5)  # the paper's r


def test_modes_json(capsys):
    code, out, _ = run(capsys, "modes", "--json")
    modes = json.loads(out)["modes"]
    assert code == 0 and modes[0] == {"frequency_hz": 0.0, "type": "rotational", "multiplicity": 1}
    assert {m["type"] for m in modes} == {"rotational", "translational", "planet"}
    code, out, _ = run(capsys, "modes", "--json", "--speed-rpm", "2183.6")
    assert code == 0 and len(json.loads(out)["modes"]) > len(modes)  # pairs split


def test_simulate_and_sidebands(capsys, tmp_path):
    record = tmp_path / "run.csv"
    code, out, _ = run(capsys, "simulate", "--revolutions", "2", "--out", str(record))
    assert code == 0 and "wrote" in out
    header = record.read_text().splitlines()[0]
    assert header == ("time,signal,ring_acc_x,ring_acc_y,carrier_angle,v_1,v_2,v_3,v_4,mf_1,mf_2,mf_3,mf_4,"
                      "ring_acc_fixed_x,ring_acc_fixed_y")
    table = tmp_path / "lines.csv"
    code, out, _ = run(capsys, "sidebands", str(record), "--harmonics", "3", "--orders", "4", "--out", str(table))
    assert code == 0 and "3*GMF + 4*fc" in out
    rows = table.read_text().splitlines()
    assert rows[0].startswith("frequency_hz,harmonic,order,label") and len(rows) == 1 + 9


def test_simulate_with_input_file(capsys, tmp_path):
    inputs = tmp_path / "in.csv"
    inputs.write_text("time,input_speed,input_torque\n0,228.7,150\n0.005,200,100\n")
    record = tmp_path / "run.csv"
    code, _, _ = run(capsys, "simulate", "--duration", "0.01", "--no-antialias", "--input-file", str(inputs), "--out", str(record))
    assert code == 0 and len(record.read_text().splitlines()) == 1 + 500


def test_simulate_interpolates_the_input_file_linearly(capsys, tmp_path):
    import numpy as np

    from planetfmu.runs.record_io import read_record

    inputs = tmp_path / "in.csv"
    inputs.write_text("time,input_speed,input_torque\n0,200,150\n0.01,201,150\n")
    record = tmp_path / "run.npz"
    code, _, _ = run(capsys, "simulate", "--duration", "0.01", "--input-file", str(inputs), "--interpolate", "linear",
                     "--exact-speed", "--out", str(record))
    assert code == 0
    loaded = read_record(record)
    assert loaded.metadata["input_interpolation"] == "linear" and loaded.metadata["exact_speed"] is True
    from planetfmu.config import GearSet
    from planetfmu.dynamics.kinematics import carrier_speed

    t = loaded.columns["time"]  # the speed ramps 200 -> 201 rad/s: the angle is its exact integral
    exact = carrier_speed(GearSet(), 1.0) * (200 * t + 50 * t**2)
    assert np.max(np.abs(loaded.columns["carrier_angle"] - exact)) < 1e-12 * exact[-1]


def test_simulate_without_the_fixed_frame_writes_the_other_columns(capsys, tmp_path):
    from planetfmu.runs.record_io import read_record

    full, lean = tmp_path / "full.npz", tmp_path / "lean.npz"
    for path, extra in ((full, []), (lean, ["--no-fixed-frame"])):
        code, _, _ = run(capsys, "simulate", "--duration", "0.005", *extra, "--out", str(path))
        assert code == 0
    full_columns, lean_columns = read_record(full).columns, read_record(lean).columns
    assert set(full_columns) - set(lean_columns) == {"ring_acc_fixed_x", "ring_acc_fixed_y"}
    assert all((lean_columns[name] == full_columns[name]).all() for name in lean_columns)


@pytest.mark.parametrize(
    "args, fragment",
    [
        (["simulate", "--out"], "expected one argument"),
        (["simulate", "--duration", "-1", "--out", "x.csv"], "duration must be a finite number > 0"),
        (["simulate", "--duration", "1", "--revolutions", "2", "--out", "x.csv"], "not allowed with argument"),
        (["simulate", "--coupling", "both", "--out", "x.csv"], "invalid choice"),
        (["simulate", "--sample-rate", "fast", "--out", "x.csv"], "invalid float value"),
        (["simulate", "--input-file", "missing.csv", "--out", "x.csv"], "cannot read input file"),
        (["simulate", "--interpolate", "linear", "--out", "x.csv"], "--interpolate linear needs an --input-file"),
        (["simulate", "--interpolate", "cubic", "--out", "x.csv"], "invalid choice"),
        (["simulate", "--out", "no/such/folder/x.csv"], "does not exist"),
        (["info", "--config", "missing.toml"], "cannot read config file"),
        (["sidebands", "missing.csv"], "cannot read"),
        (["sidebands", "x.csv", "--harmonics", "1,a"], "--harmonics must be comma-separated integers"),
        (["modes", "--speed-rpm", "-5"], "--speed-rpm must be a finite number >= 0"),
        (["frobnicate"], "invalid choice"),
        (["simulate", "--duration", "0.001", "--sample-rate", "1", "--out", "x.csv"], "at least 2"),
        (["build-fmus", "--out", "x.csv"], "cannot use"),
        (["paper", "--library", "--out", "x.csv"], "cannot use"),
        (["stability", "--points", "1"], "--points must be an integer from 2"),
        (["stability", "--points", "many"], "invalid int value"),
        (["stability", "--rpm-range", "3000", "1000"], "--rpm-range must be two finite speeds 0 < A < B"),
        (["stability", "--rpm-range", "0", "1000"], "--rpm-range must be two finite speeds 0 < A < B"),
        (["stability", "--rpm-range", "1000"], "expected 2 arguments"),
        (["stability", "--plot", "chart.jpg"], "--plot must name a .png file"),
        (["stability", "--plot", "no/such/folder/c.png"], "does not exist"),
        # A typo of a step would ask for 5e298 samples: refused by name, not a numpy traceback.
        (["cosim", "--frame-size", "5", "--step", "1e-300", "--duration", "0.01", "--out", "y.csv"], "at most 1e+12"),
        (["simulate", "--sample-rate", "1e300", "--out", "y.csv"], "at most 1e+12"),
        # An explicit --sample-rate that disagrees with K/H is refused even when it is the default's value.
        (["cosim", "--frame-size", "5", "--step", "0.001", "--sample-rate", "50000", "--duration", "0.01", "--out", "y.csv"],
         "--sample-rate must be --frame-size/--step = 5000 Hz"),
        (["build-fmus", "--step", "0.001", "--out", "fmus"], "give them with --system"),
        (["build-fmus", "--system", "--step", "0.001", "--sample-rate", "1234", "--out", "fmus"], "not both"),
    ],
)
def test_bad_input_is_one_line_and_exit_2(capsys, tmp_path, monkeypatch, args, fragment):
    monkeypatch.chdir(tmp_path)
    (tmp_path / "x.csv").write_text("time,signal,carrier_angle\n0,1,0\n")
    code, out, err = run(capsys, *args)
    assert code == 2
    lines = err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("planetfmu: error:") and fragment in lines[0]
    assert "Traceback" not in err


def test_bad_config_lists_every_problem(capsys, tmp_path):
    config = tmp_path / "bad.toml"
    config.write_text("[gearset]\nring_teeth = 90\nplanetz = 4\n[sun]\nmass = -1\n")
    code, _, err = run(capsys, "info", "--config", str(config))
    assert code == 2 and "4 problems" in err and "planetz" in err and "sun.mass" in err


def test_console_script_is_installed():
    result = subprocess.run(
        [sys.executable, "-m", "planetfmu.cli", "info", "--json"], capture_output=True, text=True, check=False
    )
    assert result.returncode == 0 and "mesh_frequency_hz" in result.stdout


@pytest.mark.parametrize("suffix", [".csv", ".npz"])
def test_a_killed_run_leaves_no_file(tmp_path, suffix):
    # SIGTERM (a `kill`, a CI timeout) unwinds like Ctrl-C: the writer removes
    # its temporary files, visible or hidden, and exits 143.
    import signal
    import time

    out = tmp_path / f"long{suffix}"
    process = subprocess.Popen(
        [sys.executable, "-m", "planetfmu.cli", "simulate", "--revolutions", "2000", "--out", str(out)],
        stdout=subprocess.DEVNULL, stderr=subprocess.PIPE,
    )
    deadline = time.monotonic() + 60
    while not any(tmp_path.iterdir()) and time.monotonic() < deadline:  # until the writer has started
        time.sleep(0.05)
    time.sleep(0.5)
    process.send_signal(signal.SIGTERM)
    assert process.wait(timeout=60) == 143
    assert list(tmp_path.iterdir()) == []


def test_unstable_operating_point_is_one_line_and_exit_2(capsys, tmp_path):
    # b = 1e-7 s at the paper's 2183.6 rpm: largest Floquet multiplier 1.25
    # (docs/stability.md).  The run is refused before it starts.
    config = tmp_path / "low_damping.toml"
    config.write_text("[damping]\nstiffness_coefficient = 1e-7\n")
    code, out, err = run(capsys, "simulate", "--config", str(config), "--revolutions", "1", "--out", str(tmp_path / "x.csv"))
    lines = err.strip().splitlines()
    assert code == 2 and len(lines) == 1 and "unstable" in lines[0] and "2183.6 rpm" in lines[0]
    assert not (tmp_path / "x.csv").exists() and out == ""


def test_undamped_config_gets_the_damping_message(capsys, tmp_path):
    config = tmp_path / "undamped.toml"
    config.write_text("[damping]\nstiffness_coefficient = 0.0\nmass_coefficient = 0.0\n")
    code, _, err = run(capsys, "simulate", "--config", str(config), "--revolutions", "1", "--out", str(tmp_path / "x.csv"))
    lines = err.strip().splitlines()
    assert code == 2 and len(lines) == 1 and "undamped" in lines[0] and "centripetal" not in lines[0]


def test_stability_json_and_plot(capsys, tmp_path):
    plot = tmp_path / "chart.png"
    code, out, err = run(capsys, "stability", "--rpm-range", "2000", "2400", "--points", "11", "--json", "--plot", str(plot))
    assert code == 0
    data = json.loads(out)  # one JSON object, nothing else on stdout
    assert set(data) == {"speeds_rpm", "multiplier", "stable", "cause", "zones", "unstable_intervals_rpm", "operating_rpm"}
    assert data["speeds_rpm"] == pytest.approx(list(range(2000, 2401, 40)))
    assert len(data["multiplier"]) == len(data["stable"]) == 11
    assert all(data["stable"]) and max(data["multiplier"]) < 1  # the default damping
    assert data["unstable_intervals_rpm"] == [] and data["operating_rpm"] == pytest.approx(2183.6)
    assert data["zones"], "the range holds predicted zones"
    for zone in data["zones"]:
        assert {"kind", "harmonic", "modes", "rpm", "half_width_rpm", "opens"} <= set(zone)
        assert zone["kind"] in ("primary", "combination") and 2000 <= zone["rpm"] <= 2400
        assert len(zone["modes"]) == (1 if zone["kind"] == "primary" else 2)
    assert plot.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_stability_table_marks_unstable_speeds(capsys, tmp_path):
    config = tmp_path / "low_damping.toml"
    config.write_text("[damping]\nstiffness_coefficient = 1e-7\n")
    code, out, _ = run(capsys, "stability", "--config", str(config), "--rpm-range", "2180", "2190", "--points", "3")
    rows = [line.split() for line in out.splitlines() if line.strip()[:1].isdigit()][:3]
    assert code == 0 and [r[0] for r in rows] == ["2180.00", "2185.00", "2190.00"]
    assert [r[2] for r in rows] == ["no", "no", "no"] and all(float(r[1]) > 1 for r in rows)
    assert "unstable (rpm): 2180-2190" in out and "predicted zones" in out


@pytest.mark.parametrize(
    "args",
    [
        ["modes", "--speed-rpm", "2183.6"],  # 2 kB: fails at the final flush
        ["stability", "--rpm-range", "2000", "2100", "--points", "300"],  # 10 kB: fails while printing
    ],
)
def test_closed_pipe_ends_quietly(args):
    # `planetfmu ... | head`: the reader goes away before the output is written.
    proc = subprocess.Popen(
        [sys.executable, "-m", "planetfmu.cli", *args],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
    )
    proc.stdout.close()  # like `head` that has read enough
    err = proc.stderr.read().decode()
    assert proc.wait(timeout=120) == 0
    assert "error" not in err and "Traceback" not in err and "Exception ignored" not in err


def test_broken_pipe_is_not_reported_as_a_file_problem(monkeypatch, capsys):
    # BrokenPipeError subclasses OSError: caught after OSError it became
    # "cannot use ..." with exit 2.
    class ClosedPipe:
        def write(self, text):
            raise BrokenPipeError(32, "Broken pipe")

        def flush(self):
            raise BrokenPipeError(32, "Broken pipe")

    monkeypatch.setattr(sys, "stdout", ClosedPipe())
    assert main(["info"]) == 0
    assert capsys.readouterr().err == ""
