"""Sweep benchmark: `planetfmu sweep` throughput on 1 and 2 local workers, per-record overhead, memory per worker.

Run with ``.venv/bin/python benchmarks/sweep.py`` (about two minutes here).

* Throughput: a plan of ``--records`` records of ``--duration`` s (default
  12 x 1 s at 50 kHz, speeds 2000-2300 rpm, noise and tacho) run by
  :func:`planetfmu.sweep.run_sweep` on a LocalCluster (127.0.0.1) of 1, then
  2 worker processes, into a fresh store each time; the wall time covers the
  whole call (every record's checks, the store's layout, the records), not
  the cluster's start.  Records/s and samples/s (per channel) follow.
  Each figure is the best of ``--repeats`` rounds (this machine is shared
  and noisy).  ``machine_scaling_2_over_1`` is the ceiling any scheduler
  has here: the same records simulated by both workers at once, without the
  sweep, against one worker alone.
* Overhead: the 1-worker sweep's wall time against ``simulate`` of the same
  records one after the other on that worker (best of as many rounds): what
  checking, the store's layout, scheduling, the tacho, the noise and the
  Zarr writes add, as a fraction of the simulation.
* Memory: one ``--long-duration`` s record (default 60 s) on a fresh
  1-worker cluster; the worker's peak resident set (ru_maxrss) before and
  after, against the record's size held whole (channels x samples x 8 B).

The last line is JSON with these figures.
"""

from __future__ import annotations

import argparse
import json
import os
import resource
import tempfile
import time
from pathlib import Path

from dask.distributed import Client, LocalCluster

from planetfmu.sweep import expand, plan_from_dict, run_sweep


def _cluster(workers: int) -> LocalCluster:
    return LocalCluster(n_workers=workers, threads_per_worker=1, processes=True, host="127.0.0.1",
                        dashboard_address="127.0.0.1:0", silence_logs=40)


def _plan(records: int, duration: float):
    speeds = [2000.0 + 300.0 * i / max(records - 1, 1) for i in range(records)]
    return plan_from_dict({
        "base": {},
        "run": {"duration": duration},
        "grid": {"operation.input_speed_rpm": speeds},
        "noise": {"rms": 1.0, "seed": 1},
    })


def _simulate_all(configs: list[dict], duration: float) -> float:
    """Wall time (s) of ``simulate`` of every config in turn, as one worker would run them."""
    from planetfmu.config.schema import gearset_from_dict
    from planetfmu.runs.batch import simulate

    started = time.perf_counter()
    for config in configs:
        simulate(gearset_from_dict(config), duration=duration, fixed_frame=False)  # as the sweep runs it
    return time.perf_counter() - started


def _warm(client, path: Path) -> None:
    """A one-record sweep first: the one-off imports of the client and the workers stay out of the figures."""
    run_sweep(_plan(1, 0.01), path, client=client)


def _peak_rss_bytes() -> int:
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss * 1024  # Linux reports KiB


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--records", type=int, default=12, help="records of the throughput plan (default 12)")
    parser.add_argument("--duration", type=float, default=1.0, help="s per throughput record (default 1)")
    parser.add_argument("--repeats", type=int, default=2, help="rounds of each throughput figure, best kept (default 2)")
    parser.add_argument("--long-duration", type=float, default=60.0, help="s of the memory record (default 60)")
    args = parser.parse_args()
    plan = _plan(args.records, args.duration)
    samples = round(args.duration * plan.run.sample_rate)
    figures: dict[str, float] = {"records": args.records, "record_s": args.duration}
    configs = [spec.config for spec in expand(plan)]
    with tempfile.TemporaryDirectory() as folder:
        for workers in (1, 2):
            with _cluster(workers) as cluster, Client(cluster) as client:
                _warm(client, Path(folder) / f"warm{workers}.zarr")
                walls = []
                for round_ in range(args.repeats):
                    started = time.perf_counter()
                    summary = run_sweep(plan, Path(folder) / f"w{workers}-{round_}.zarr", client=client)
                    walls.append(time.perf_counter() - started)
                    assert summary.completed == args.records and not summary.failed, summary.lines()
                wall = min(walls)
                figures[f"records_per_s_{workers}w"] = args.records / wall
                figures[f"samples_per_s_{workers}w"] = args.records * samples / wall
                if workers == 2:
                    # The machine's own ceiling: both workers simulating half the records at once, no sweep.
                    names = list(client.scheduler_info()["workers"])
                    rounds = []
                    for _ in range(args.repeats):
                        started = time.perf_counter()
                        client.gather([client.submit(_simulate_all, configs[i::2], args.duration, pure=False,
                                                     workers=[name]) for i, name in enumerate(names)])
                        rounds.append(time.perf_counter() - started)
                    figures["simulate_alone_s_2w"] = min(rounds)
                if workers == 1:
                    # The same records by `simulate` alone on that worker, best of as many rounds.
                    alone = min(client.submit(_simulate_all, configs, args.duration, pure=False).result()
                                for _ in range(args.repeats))
                    figures["simulate_s_per_record"] = alone / args.records
                    figures["sweep_s_per_record_1w"] = wall / args.records
                    figures["overhead_fraction"] = wall / alone - 1.0
        figures["scaling_2w_over_1w"] = figures["records_per_s_2w"] / figures["records_per_s_1w"]
        figures["machine_scaling_2_over_1"] = figures["simulate_s_per_record"] * args.records / figures["simulate_alone_s_2w"]
        long_plan = plan_from_dict({"base": {}, "run": {"duration": args.long_duration}, "noise": {"rms": 1.0, "seed": 1}})
        with _cluster(1) as cluster, Client(cluster) as client:
            _warm(client, Path(folder) / "warm-long.zarr")
            before = next(iter(client.run(_peak_rss_bytes).values()))
            started = time.perf_counter()
            summary = run_sweep(long_plan, Path(folder) / "long.zarr", client=client)
            figures["long_record_wall_s"] = time.perf_counter() - started
            assert summary.completed == 1, summary.lines()
            after = next(iter(client.run(_peak_rss_bytes).values()))
        whole = len(long_plan.run.channels) * round(args.long_duration * long_plan.run.sample_rate) * 8
        figures["long_record_s"] = args.long_duration
        figures["worker_peak_rss_before_mb"] = before / 1e6
        figures["worker_peak_rss_after_mb"] = after / 1e6
        figures["worker_peak_rss_growth_mb"] = (after - before) / 1e6
        figures["long_record_whole_mb"] = whole / 1e6
    figures["cores"] = os.cpu_count() or 1
    print(json.dumps({key: round(value, 4) if isinstance(value, float) else value for key, value in figures.items()}))


if __name__ == "__main__":
    main()
