"""Scenario sweeps on Dask into Zarr: records against `simulate`, determinism, resume, dead workers, bad plans.

Every cluster here listens on 127.0.0.1 only.  Records are short (0.05-0.3 s)
so the file runs in about a minute on two cores.
"""

from __future__ import annotations

import math
import os
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

import numpy as np
import pytest

xr = pytest.importorskip("xarray")
zarr = pytest.importorskip("zarr")
distributed = pytest.importorskip("dask.distributed")

from planetfmu.cli import main  # noqa: E402
from planetfmu.config import RPM, GearSet  # noqa: E402
from planetfmu.config.schema import gearset_from_dict  # noqa: E402
from planetfmu.dynamics.kinematics import kinematics  # noqa: E402
from planetfmu.errors import ConfigError, InputError  # noqa: E402
from planetfmu.runs.batch import simulate  # noqa: E402
from planetfmu.runs.record_io import read_record  # noqa: E402
from planetfmu.sweep import (  # noqa: E402
    COMPLETE, FAILED, PENDING, config_toml, expand, load_plan, plan_from_dict, record_config, run_sweep,
    simulate_command,
)
from planetfmu.sweep.compute import tacho  # noqa: E402

PLAN_2X2X2 = """
[base.operation]
input_torque = 150.0
[[base.fault]]
member = "sun"
tooth = 3
kind = "crack"
severity = 0.2

[run]
duration = 0.05

[grid]
"operation.input_speed_rpm" = [1500, 2183.6]
"operation.input_torque" = [100, 200]
"fault.1.severity" = [0.1, 0.3]

[noise]
rms = 0.5
seed = 7
"""


def _cluster(workers: int, processes: bool = True):
    from dask.distributed import LocalCluster

    # In-process workers talk over inproc:// (no socket); worker processes over 127.0.0.1.
    where = {"host": "127.0.0.1"} if processes else {}
    return LocalCluster(n_workers=workers, threads_per_worker=1, processes=processes, dashboard_address="127.0.0.1:0",
                        silence_logs=50, **where)


@pytest.fixture(scope="module")
def client():
    from dask.distributed import Client

    with _cluster(2) as cluster, Client(cluster) as c:
        yield c


@pytest.fixture(scope="module")
def grid_store(tmp_path_factory, client):
    folder = tmp_path_factory.mktemp("grid")
    (folder / "plan.toml").write_text(PLAN_2X2X2)
    plan = load_plan(folder / "plan.toml")
    summary = run_sweep(plan, folder / "d.zarr", client=client)
    return plan, folder / "d.zarr", summary


# Dask starts workers with one BLAS thread (OMP/OPENBLAS/MKL_NUM_THREADS=1), and a
# multithreaded BLAS rounds differently; the references run the same way, in a
# fresh process: `simulate` with the record's config and the store's run options.
ONE_BLAS_THREAD = {"OMP_NUM_THREADS": "1", "OPENBLAS_NUM_THREADS": "1", "MKL_NUM_THREADS": "1"}
CHANNELS = ("signal", "ring_acc_x", "ring_acc_y", "carrier_angle", "input_speed", "input_torque")
_REFERENCE_SCRIPT = """
import sys, numpy as np, xarray as xr
from planetfmu.config.schema import gearset_from_dict
from planetfmu.runs.batch import simulate
from planetfmu.sweep import record_config
ds = xr.open_zarr(sys.argv[1])
a = ds.attrs
duration = a["duration"] if a["duration"] != "" else None
out = {}
for i in range(ds.sizes["record"]):
    r = simulate(gearset_from_dict(record_config(ds, i)), duration=duration,
                 revolutions=None if duration else a["revolutions"], sample_rate=a["sample_rate"],
                 coupling=a["coupling"], antialias=bool(a["antialias"]))
    out.update({f"{name}_{i}": getattr(r, name) for name in %r})
np.savez(sys.argv[2], **out)
""" % (CHANNELS,)


def _references(path) -> dict[str, np.ndarray]:
    out = Path(path).with_suffix(".references.npz")
    subprocess.run([sys.executable, "-c", _REFERENCE_SCRIPT, str(path), str(out)], check=True,
                   env={**os.environ, **ONE_BLAS_THREAD})
    with np.load(out) as data:
        return dict(data)


def _noise(dataset, index: int, samples: int) -> np.ndarray:
    rms = float(dataset.noise_rms[index])
    return np.random.default_rng(int(dataset.seed[index])).standard_normal(samples) * rms


def _assert_records_equal_simulate(path, noisy: bool = True):
    ds = xr.open_zarr(path)
    references = _references(path)
    for index in range(ds.sizes["record"]):
        assert int(ds.status[index]) == COMPLETE
        k = references[f"signal_{index}"].size
        assert int(ds.samples[index]) == k
        assert "signal" in ds
        for name in (name for name in CHANNELS if name in ds):
            expected = references[f"{name}_{index}"]
            if name == "signal" and noisy:
                expected = expected + _noise(ds, index, k)
            stored = ds[name][index].values
            np.testing.assert_array_equal(stored[:k], expected, err_msg=f"{name} of record {index}")
            assert np.all(np.isnan(stored[k:]))
    return ds


def test_grid_records_equal_simulate_bit_for_bit(grid_store):
    plan, path, summary = grid_store
    assert (summary.records, summary.completed, summary.failed) == (8, 8, [])
    _assert_records_equal_simulate(path)


def test_xarray_reads_labels_as_coordinates(grid_store):
    plan, path, _ = grid_store
    ds = xr.open_zarr(path)
    assert ds.sizes["record"] == 8
    assert ds.signal.dims == ("record", "time")
    assert ds.signal.chunks[0] == (1,) * 8
    for name in ("operation.input_speed_rpm", "operation.input_torque", "fault.1.severity", "input_speed_rpm",
                 "input_torque_nm", "sensor_angle_deg", "fault_member", "fault_tooth", "fault_kind",
                 "fault_severity", "seed", "status", "samples", "noise_rms"):
        assert name in ds.coords, name
    # The grid in plan order, the last key fastest.
    np.testing.assert_array_equal(ds["input_speed_rpm"].values, [1500] * 4 + [2183.6] * 4)
    np.testing.assert_array_equal(ds["input_torque_nm"].values, [100, 100, 200, 200] * 2)
    np.testing.assert_array_equal(ds["fault_severity"].values, [0.1, 0.3] * 4)
    assert list(ds["fault_member"].values) == ["sun"] * 8 and set(ds["fault_tooth"].values) == {3}
    assert ds.sensor_angle_deg.values[0] == pytest.approx(gearset_from_dict({}).sensor.angle / math.pi * 180)
    assert ds.attrs["plan_digest"] == plan.digest and ds.attrs["format"] == "planetfmu sweep"
    assert ds.attrs["sample_rate"] == 50000.0 and ds.attrs["coupling"] == "paper" and ds.attrs["antialias"] == 1
    assert ds.signal.attrs["units"] == "m/s^2" and ds.time.attrs["units"] == "s"
    # Selection by label works as for any xarray dataset.
    mask = ((ds.input_speed_rpm == 1500) & (ds.fault_severity == 0.3)).compute()
    assert ds.isel(record=mask.values).sizes["record"] == 2
    # Noise seeds differ per record.
    assert len(set(ds.seed.values.tolist())) == 8


def test_tacho_has_one_pulse_per_input_shaft_revolution(grid_store):
    _, path, _ = grid_store
    ds = xr.open_zarr(path)
    fs = ds.attrs["sample_rate"]
    for index in range(8):
        f_sun = kinematics(gearset_from_dict(record_config(ds, index))).sun_frequency_hz
        k = int(ds.samples[index])
        pulses = np.flatnonzero(ds.tacho[index].values[:k] == 1.0)
        revolutions = np.arange(math.floor((k - 1) / fs * f_sun) + 1)
        np.testing.assert_array_equal(pulses, np.ceil(revolutions * fs / f_sun - 1e-9).astype(int))
        assert set(np.unique(ds.tacho[index].values[:k])) <= {0.0, 1.0}


def test_tacho_chunks_join_to_the_whole():
    angle = np.linspace(0, 40, 1001)
    whole, _ = tacho(angle, 0.25, -1.0)
    first, last = tacho(angle[:333], 0.25, -1.0)
    second, _ = tacho(angle[333:], 0.25, last)
    np.testing.assert_array_equal(whole, np.concatenate([first, second]))
    assert whole[0] == 1.0 and whole.sum() == math.floor(40 / 0.25 / (2 * math.pi)) + 1


def test_one_worker_gives_the_same_bytes_as_two(grid_store, tmp_path):
    from dask.distributed import Client

    plan, path, _ = grid_store
    with _cluster(1) as cluster, Client(cluster) as one:
        run_sweep(plan, tmp_path / "one.zarr", client=one)
    a, b = xr.open_zarr(path), xr.open_zarr(tmp_path / "one.zarr")
    for name in ("signal", "tacho", "carrier_angle", "noise_rms", "seed"):
        np.testing.assert_array_equal(a[name].values, b[name].values)


def test_reproduce_a_record_with_planetfmu_simulate(grid_store, tmp_path):
    _, path, _ = grid_store
    ds = xr.open_zarr(path)
    index = 5
    config = tmp_path / "record.toml"
    config.write_text(config_toml(record_config(ds, index)))
    command = simulate_command(ds, index, config_file=str(config), out=str(tmp_path / "r.npz"))
    assert command.startswith("planetfmu simulate ")
    subprocess.run([sys.executable, "-m", "planetfmu.cli", *command.split()[1:]], check=True,
                   env={**os.environ, **ONE_BLAS_THREAD}, capture_output=True)
    record = read_record(tmp_path / "r.npz").columns
    k = int(ds.samples[index])
    np.testing.assert_array_equal(record["signal"] + _noise(ds, index, k), ds.signal[index].values[:k])


def test_rerun_skips_complete_records(grid_store, client):
    plan, path, _ = grid_store
    summary = run_sweep(plan, path, client=client)
    assert (summary.skipped, summary.completed) == (8, 0)


def test_a_different_plan_is_refused(grid_store, client):
    plan, path, _ = grid_store
    other = plan_from_dict({**_plan_dict(PLAN_2X2X2), "noise": {"rms": 0.5, "seed": 8}})
    with pytest.raises(InputError, match="another plan"):
        run_sweep(other, path, client=client)
    before = xr.open_zarr(path).attrs["plan_digest"]
    assert before == plan.digest


def test_a_path_that_is_not_a_sweep_store_is_refused(tmp_path, client):
    (tmp_path / "x.zarr").mkdir()
    (tmp_path / "x.zarr" / "notes.txt").write_text("mine")
    with pytest.raises(InputError, match="not a planetfmu sweep dataset"):
        run_sweep(plan_from_dict(_plan_dict(PLAN_2X2X2)), tmp_path / "x.zarr", client=client)


def _plan_dict(text: str) -> dict:
    import tomllib

    return tomllib.loads(text)


def test_bad_plan_lists_every_problem_at_once():
    data = {
        "base": {"operation": {"input_speed_rpm": 2000}, "bogus": {"x": 1}},
        "run": {"duration": 0.1, "revolutions": 3, "channels": ["signal", "nope"], "sample_rate": -1},
        "grid": {"operation.input_speed": [1, 2], "fault.1.severity": [0.1], "sensor.angle": []},
        "random": {"count": 0, "seed": 1, "sensor.angle": [10, 5]},
        "noise": {"rms": 1.0, "snr_db": 3.0, "seed": 1},
        "extra": {},
    }
    with pytest.raises(ConfigError) as caught:
        plan_from_dict(data)
    text = "\n".join(caught.value.problems)
    for expected in ("[extra]", "duration or revolutions", "run.sample_rate", "'nope'", "'input_speed'",
                     "names fault 1", "'sensor.angle' must be a non-empty list", "random.count", "low < high",
                     "exactly one of rms", "[base] unknown section [bogus]"):
        assert expected in text, expected
    assert len(caught.value.problems) >= 11
    with pytest.raises(ConfigError, match=r"in both \[grid\] and \[random\]"):
        plan_from_dict({"base": {}, "grid": {"sensor.angle": [1.0]}, "random": {"count": 1, "seed": 1,
                                                                                "sensor.angle": [0, 5]}})


def test_records_that_would_fail_are_listed_before_any_work(tmp_path, client):
    # damping.stiffness_coefficient = 1e-7 s is parametrically unstable at 2183.6 rpm (docs/stability.md).
    plan = plan_from_dict({
        "base": {},
        "run": {"duration": 0.05},
        "grid": {"damping.stiffness_coefficient": [1e-7, 2e-8],
                 "mesh.sun_planet.stiffness_max": [1e3, GearSet().sun_planet.stiffness_max]},
    })
    with pytest.raises(ConfigError) as caught:
        run_sweep(plan, tmp_path / "d.zarr", client=client)
    problems = caught.value.problems
    assert any(p.startswith("records 0, 2: mesh.sun_planet.stiffness_min must be <=") for p in problems)
    assert any("record 1 (damping.stiffness_coefficient=1e-07" in p and "unstable" in p.lower() for p in problems)
    assert not (tmp_path / "d.zarr").exists()


def test_random_draws_are_seeded_and_in_range():
    plan = plan_from_dict({
        "base": {"fault": [{"member": "ring", "tooth": 1, "severity": 0.2}]},
        "run": {"duration": 0.05},
        "grid": {"fault.1.kind": ["crack", "spall"]},
        "random": {"count": 5, "seed": 3, "operation.input_speed_rpm": [1000, 3000], "fault.1.tooth": [1, 40]},
    })
    a, b = expand(plan), expand(plan)
    assert len(a) == 10 and [r.values for r in a] == [r.values for r in b]
    assert [r.values["fault.1.kind"] for r in a] == ["crack"] * 5 + ["spall"] * 5
    speeds = [r.values["operation.input_speed_rpm"] for r in a]
    teeth = [r.values["fault.1.tooth"] for r in a]
    assert all(1000 <= s < 3000 for s in speeds) and len(set(speeds)) == 10
    assert all(isinstance(t, int) and 1 <= t <= 40 for t in teeth)
    assert a[3].config["fault"][0]["tooth"] == teeth[3]


def test_failed_record_is_stored_with_its_reason_and_the_sweep_goes_on(tmp_path, monkeypatch):
    from dask.distributed import Client

    import planetfmu.runs.batch as batch

    real = batch.iter_simulation

    def failing(gearset, **options):
        if abs(gearset.operation.input_speed / RPM - 1500) < 1e-6:
            raise RuntimeError("solver exploded")
        return real(gearset, **options)

    monkeypatch.setattr(batch, "iter_simulation", failing)
    plan = plan_from_dict({"base": {}, "run": {"duration": 0.05, "channels": ["signal", "v"]},
                           "grid": {"operation.input_speed_rpm": [1500, 2000]}, "noise": {"snr_db": 10.0, "seed": 2}})
    with _cluster(1, processes=False) as cluster, Client(cluster) as local:
        summary = run_sweep(plan, tmp_path / "d.zarr", client=local)
        assert summary.completed == 1 and summary.failed == [(0, "RuntimeError: solver exploded")]
        assert any("record 0 failed: RuntimeError: solver exploded" in line for line in summary.lines())
        ds = xr.open_zarr(tmp_path / "d.zarr")
        assert list(ds.status.values) == [FAILED, COMPLETE]
        assert ds.failure.values[0] == "RuntimeError: solver exploded"
        assert np.all(np.isnan(ds.signal[0].values))
        # SNR noise: the level follows the noise-free record's RMS; per-planet channels over (record, time, planet).
        clean = simulate(gearset_from_dict(record_config(ds, 1)), duration=0.05)
        level = float(ds.noise_rms[1])
        assert level == pytest.approx(np.sqrt(np.mean(clean.signal**2)) / 10 ** 0.5, rel=1e-12)
        np.testing.assert_array_equal(ds.signal[1].values, clean.signal + _noise(ds, 1, clean.signal.size))
        assert ds.v.dims == ("record", "time", "planet")
        np.testing.assert_array_equal(ds.v[1].values, clean.v)
        # A rerun retries the failed record (it may have failed for a passing reason).
        monkeypatch.setattr(batch, "iter_simulation", real)
        again = run_sweep(plan, tmp_path / "d.zarr", client=local)
        assert (again.skipped, again.completed, again.failed) == (1, 1, [])
    assert list(xr.open_zarr(tmp_path / "d.zarr").status.values) == [COMPLETE, COMPLETE]


LONG_PLAN = """
[base]
[run]
duration = 0.25
channels = ["signal", "tacho"]
[grid]
"operation.input_speed_rpm" = [1800, 1900, 2000, 2100, 2200, 2300]
"""


def _complete(path) -> int:
    try:
        return int(np.sum(zarr.open_group(path, mode="r")["status"][:] == COMPLETE))
    except Exception:  # the store is not made yet
        return 0


def _complete_error(path) -> str:
    """Why :func:`_complete` reads 0 (for a failure message)."""
    try:
        return f"{int(np.sum(zarr.open_group(path, mode='r')['status'][:] == COMPLETE))} complete"
    except Exception as error:
        return f"{type(error).__name__}: {error}"


# 16 records of 0.5 s: several seconds of work, so the interrupt lands mid-sweep on a fast machine too.
INTERRUPTED_PLAN = LONG_PLAN.replace("2300]", "2300, 2400, 2500, 2600, 2700, 2800, 2900, 3000, 3100, 3200, 3300]").replace(
    "duration = 0.25", "duration = 0.5")


def test_ctrl_c_then_rerun_completes_the_store(tmp_path, client):
    (tmp_path / "plan.toml").write_text(INTERRUPTED_PLAN)
    out = tmp_path / "d.zarr"
    command = [sys.executable, "-m", "planetfmu.cli", "sweep", str(tmp_path / "plan.toml"), "--out", str(out),
               "--workers", "1"]
    # A shell runs background jobs with SIGINT ignored, and children inherit that (Python then keeps it
    # ignored): give the sweep the default disposition, as a terminal's Ctrl-C finds it.
    process = subprocess.Popen(command, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                               start_new_session=True, preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL))
    try:
        deadline = time.monotonic() + 60
        while _complete(out) < 2 and time.monotonic() < deadline and process.poll() is None:
            time.sleep(0.05)
        assert process.poll() is None, f"the sweep ended before 2 records were seen complete: {_complete_error(out)}"
        process.send_signal(signal.SIGINT)
        _, stderr = process.communicate(timeout=60)
    finally:
        if process.poll() is None:
            os.killpg(process.pid, signal.SIGKILL)
    assert process.returncode == 130, stderr
    assert "rerun the same command to resume" in stderr and "Traceback" not in stderr
    done = _complete(out)
    assert 2 <= done < 16
    status = zarr.open_group(out, mode="r")["status"][:]
    assert set(status.tolist()) <= {PENDING, COMPLETE}
    summary = run_sweep(load_plan(tmp_path / "plan.toml"), out, client=client)
    assert (summary.skipped, summary.completed) == (done, 16 - done)
    _assert_records_equal_simulate(out, noisy=False)


def test_a_killed_worker_has_its_records_retried(tmp_path):
    from dask.distributed import Client

    plan = plan_from_dict(_plan_dict(LONG_PLAN))
    with _cluster(2) as cluster, Client(cluster) as c:
        pids = c.run(os.getpid)
        result = {}
        sweep = threading.Thread(target=lambda: result.update(summary=run_sweep(plan, tmp_path / "d.zarr", client=c)))
        sweep.start()
        killed = None
        deadline = time.monotonic() + 60
        while killed is None and time.monotonic() < deadline:
            for worker, keys in c.processing().items():
                if any(str(key).startswith("record-") for key in keys):
                    killed = worker
                    break
            time.sleep(0.02)
        assert killed is not None
        time.sleep(0.1)  # mid-record
        os.kill(pids[killed], signal.SIGKILL)
        sweep.join(timeout=120)
    summary = result["summary"]
    assert (summary.completed, summary.failed) == (6, [])
    _assert_records_equal_simulate(tmp_path / "d.zarr", noisy=False)


def test_records_of_revolutions_differ_in_length_and_pad_with_nan(tmp_path, client):
    plan = plan_from_dict({"base": {}, "run": {"revolutions": 2.0, "channels": ["signal", "carrier_angle"]},
                           "grid": {"operation.input_speed_rpm": [2183.6, 1500.0]}})
    run_sweep(plan, tmp_path / "d.zarr", client=client)
    ds = _assert_records_equal_simulate(tmp_path / "d.zarr", noisy=False)
    lengths = [int(k) for k in ds.samples.values]
    assert lengths[0] < lengths[1] == ds.sizes["time"]
    assert ds.attrs["revolutions"] == 2.0 and ds.attrs["duration"] == ""


def test_benchmark_runs(tmp_path):
    script = Path(__file__).resolve().parent.parent / "benchmarks" / "sweep.py"
    result = subprocess.run([sys.executable, str(script), "--records", "2", "--duration", "0.05", "--long-duration",
                             "0.2", "--repeats", "1"], capture_output=True, text=True, timeout=300, check=True)
    import json

    figures = json.loads(result.stdout.strip().splitlines()[-1])
    for key in ("records_per_s_1w", "records_per_s_2w", "samples_per_s_2w", "overhead_fraction",
                "worker_peak_rss_growth_mb", "scaling_2w_over_1w"):
        assert key in figures, key


def _free_port() -> int:
    import socket

    with socket.socket() as probe:
        probe.bind(("127.0.0.1", 0))
        return probe.getsockname()[1]


def test_cli_runs_on_a_dask_scheduler_and_workers_started_apart(tmp_path):
    # As on a cluster (docs/datasets.md, 'Many machines'), all on the loopback interface.
    dask = Path(sys.executable).with_name("dask")
    address = f"tcp://127.0.0.1:{_free_port()}"
    port = address.rsplit(":", 1)[1]
    started = [subprocess.Popen([str(dask), "scheduler", "--host", "127.0.0.1", "--port", port, "--no-dashboard"],
                                stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, start_new_session=True)]
    try:
        started.append(subprocess.Popen(
            [str(dask), "worker", address, "--host", "127.0.0.1", "--no-dashboard", "--nworkers", "1", "--nthreads", "1"],
            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, start_new_session=True))
        (tmp_path / "plan.toml").write_text(LONG_PLAN.replace("0.25", "0.05").replace(", 2000, 2100, 2200, 2300", ""))
        result = subprocess.run([sys.executable, "-m", "planetfmu.cli", "sweep", str(tmp_path / "plan.toml"), "--out",
                                 str(tmp_path / "d.zarr"), "--scheduler", address], capture_output=True, text=True,
                                timeout=120)
        assert result.returncode == 0, result.stderr
        assert "dask dashboard: " in result.stdout and "2 records, 2 written now" in result.stdout
    finally:
        for process in reversed(started):
            os.killpg(process.pid, signal.SIGTERM)
            process.wait(timeout=30)
    _assert_records_equal_simulate(tmp_path / "d.zarr", noisy=False)


def test_cli_bad_plan_exits_2_with_one_line(tmp_path, capsys):
    (tmp_path / "bad.toml").write_text('[base]\n[run]\nduration = -1\n[grid]\n"operation.speed" = [1]\n')
    assert main(["sweep", str(tmp_path / "bad.toml"), "--out", str(tmp_path / "d.zarr")]) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith("planetfmu: error: 2 problems:") and "\n" not in err and "run.duration" in err
    assert main(["sweep", str(tmp_path / "bad.toml"), "--out", str(tmp_path / "d.zarr"), "--workers", "2",
                 "--scheduler", "tcp://127.0.0.1:1"]) == 2
    assert "without --scheduler" in capsys.readouterr().err
    assert main(["sweep", str(tmp_path / "bad.toml"), "--out", str(tmp_path / "d.csv")]) == 2
    assert ".zarr" in capsys.readouterr().err
    assert not (tmp_path / "d.zarr").exists()


def test_the_digest_keeps_the_order_that_numbers_and_draws_the_records():
    # Records are numbered in the grid's key order and drawn in the ranges' order: swapping two keys makes
    # another dataset, so it must be another plan (a resume against the old store is refused).
    one = plan_from_dict({"base": {}, "run": {"duration": 0.05},
                          "grid": {"operation.input_speed_rpm": [1500.0, 2000.0], "operation.input_torque": [100.0, 200.0]}})
    two = plan_from_dict({"base": {}, "run": {"duration": 0.05},
                          "grid": {"operation.input_torque": [100.0, 200.0], "operation.input_speed_rpm": [1500.0, 2000.0]}})
    assert one.digest != two.digest
    draws = [plan_from_dict({"base": {}, "run": {"duration": 0.05},
                             "random": {"count": 2, "seed": 1, **ranges}}).digest
             for ranges in ({"sensor.angle": [0, 90], "operation.input_torque": [50, 150]},
                            {"operation.input_torque": [50, 150], "sensor.angle": [0, 90]})]
    assert draws[0] != draws[1]


def test_random_ranges_are_checked_at_both_ends_whatever_the_seed():
    base = {"fault": [{"member": "sun", "tooth": 3, "kind": "crack", "severity": 0.2}]}
    with pytest.raises(ConfigError) as caught:
        plan_from_dict({"base": base, "run": {"duration": 0.05},
                        "random": {"count": 1, "seed": 1, "fault.1.severity": [0.1, 1.2], "fault.1.tooth": [1, 1000000]}})
    text = str(caught.value)
    assert "'fault.1.severity' = [0.1, 1.2] reaches" in text and "must be < 1" in text
    assert "'fault.1.tooth' = [1, 1000000] reaches 1000000" in text
    # A real range is drawn below its upper end: [0, 1) is a valid severity range.
    plan_from_dict({"base": base, "run": {"duration": 0.05},
                    "random": {"count": 1, "seed": 1, "fault.1.severity": [0.0, 1.0]}})


def test_manufacturing_errors_can_be_swept_by_their_dotted_names():
    plan = plan_from_dict({"base": {}, "run": {"duration": 0.05},
                           "grid": {"errors.sun_eccentricity": [0.0, 5e-6], "errors.ring_planet_transmission_error": [1e-6]}})
    assert plan.swept_keys == ("errors.sun_eccentricity", "errors.ring_planet_transmission_error")
    with pytest.raises(ConfigError, match="unknown key 'sun_runout' in 'errors.sun_runout'.*cannot be swept"):
        plan_from_dict({"base": {}, "run": {"duration": 0.05},
                        "grid": {"errors.sun_runout": [0.0], "errors.planet_position_deg": [0.1]}})


def test_two_sweeps_of_one_plan_into_two_stores_on_one_scheduler_both_complete(tmp_path, client):
    # Dask reuses a task whose key it holds: the keys name the store, so neither sweep takes the other's tasks.
    plan = plan_from_dict({"base": {}, "run": {"duration": 0.02, "channels": ["signal"]},
                           "grid": {"operation.input_speed_rpm": [1500.0, 1700.0, 1900.0]}})
    summaries = {}
    threads = [threading.Thread(target=lambda n=n: summaries.update({n: run_sweep(plan, tmp_path / f"{n}.zarr", client=client)}))
               for n in "ab"]
    for thread in threads:
        thread.start()
    for thread in threads:
        thread.join()
    for n in "ab":
        assert summaries[n].completed == 3 and not summaries[n].failed
        assert _complete(tmp_path / f"{n}.zarr") == 3


def test_cli_a_malformed_scheduler_address_exits_2(tmp_path, capsys):
    (tmp_path / "plan.toml").write_text('[base]\n[run]\nduration = 0.02\n[grid]\n"operation.input_torque" = [100.0]\n')
    for address in ("foo", "tcp://127.0.0.1"):
        assert main(["sweep", str(tmp_path / "plan.toml"), "--out", str(tmp_path / "d.zarr"), "--scheduler", address]) == 2
        err = capsys.readouterr().err.strip()
        assert err.startswith("planetfmu: error: --scheduler") and "\n" not in err


def test_cli_exit_status_is_1_when_records_failed(tmp_path, monkeypatch):
    # The store keeps failed records and the summary lists them; a script sees them in the exit status.
    import planetfmu.sweep.driver as driver

    summaries = {"failed": driver.SweepSummary(store="d.zarr", records=2, completed=1, failed=[(0, "RuntimeError: x")]),
                 "clean": driver.SweepSummary(store="d.zarr", records=2, completed=2)}
    for name, status in (("failed", 1), ("clean", 0)):
        monkeypatch.setattr(driver, "sweep_command", lambda *args, s=summaries[name], **kwargs: s)
        assert main(["sweep", "plan.toml", "--out", str(tmp_path / "d.zarr")]) == status
