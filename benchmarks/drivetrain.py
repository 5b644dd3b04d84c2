"""Drivetrain benchmark: wall time of the five-FMU drivetrain against its simulated time, per master and per FMU.

Run with ``.venv/bin/python benchmarks/drivetrain.py`` (about three minutes
here; ``--duration`` shortens it).

* The default scenario (docs/drivetrain.md, 'The system': a run-up from rest
  in 2 s, a load step at 4 s, 1 ms steps, K = 50 frames, anti-aliasing on)
  under fmpy and under libcosim, each end to end (building is done before
  the clock starts): wall time, real-time factor, and the steady power ratio
  it reports.
* Where the fmpy master's time goes: the same run with each FMU's
  ``fmi2DoStep`` timed (the gearbox's share is the vibration model; the
  rest is pythonfmu, fmpy and the master's own work), and the CSV writing.

Ratios, not absolute times, carry over: this machine is slow and shared.
The last line is JSON with these figures.
"""

from __future__ import annotations

import argparse
import json
import tempfile
import time
from pathlib import Path

from planetfmu.config import GearSet
from planetfmu.masters.drivetrain import prepare, run
from planetfmu.masters.drivetrain_scenario import INSTANCES, DrivetrainScenario


def _timed_do_step(timings: dict):
    """Wrap FmuInstance.call so each FMU's fmi2DoStep time is summed into ``timings`` (s)."""
    from planetfmu.masters import fmu_instance

    original = fmu_instance.FmpyInstance.call

    def call(self, function, *args):
        if getattr(function, "__name__", "") != "doStep":
            return original(self, function, *args)
        started = time.perf_counter()
        try:
            return original(self, function, *args)
        finally:
            name = self.instance_name.split("#")[0]
            timings[name] = timings.get(name, 0.0) + time.perf_counter() - started

    fmu_instance.FmpyInstance.call = call
    return lambda: setattr(fmu_instance.FmpyInstance, "call", original)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--duration", type=float, default=6.0, help="simulated time in s (default 6)")
    parser.add_argument("--no-libcosim", action="store_true", help="skip the libcosim run")
    args = parser.parse_args()
    gearset = GearSet()
    scale = args.duration / 6.0
    scenario = DrivetrainScenario(duration=args.duration, ramp_time=2.0 * scale, load_step_time=4.0 * scale)
    figures: dict = {"simulated_s": args.duration}
    with tempfile.TemporaryDirectory() as folder:
        fmu_dir = Path(folder) / "fmus"
        prepare(gearset, scenario, fmu_dir)  # build outside the clock
        masters = ["fmpy"] + ([] if args.no_libcosim else ["libcosim"])
        for master in masters:
            started = time.perf_counter()
            data = run(gearset, scenario, Path(folder) / master, master=master, fmu_dir=fmu_dir)
            wall = time.perf_counter() - started
            figures[f"{master}_wall_s"] = wall
            figures[f"{master}_realtime_factor"] = args.duration / wall
            ratio = (data.get("steady") or {}).get("power_ratio")
            figures[f"{master}_power_ratio_minus_1"] = None if ratio is None else ratio - 1
        timings: dict = {}
        restore = _timed_do_step(timings)
        try:
            started = time.perf_counter()
            run(gearset, scenario, Path(folder) / "timed", master="fmpy", fmu_dir=fmu_dir)
            wall = time.perf_counter() - started
        finally:
            restore()
        for name in INSTANCES:
            figures[f"do_step_share_{name}"] = timings.get(name, 0.0) / wall
        figures["master_and_files_share"] = 1 - sum(timings.values()) / wall
    print(json.dumps({key: float(f"{value:.4g}") if isinstance(value, float) else value for key, value in figures.items()}))


if __name__ == "__main__":
    main()
