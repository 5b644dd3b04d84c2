"""Record-file benchmark: `planetfmu simulate` writing CSV or NPZ, against the library run alone.

Run with ``make bench`` or ``.venv/bin/python benchmarks/record_files.py``.

A 64-revolution run of the paper's gear set (about 6 s simulated, 297,603
samples at 50 kHz): the library's ``simulate`` alone, then the command line
writing ``.csv`` and ``.npz``, side by side in one process, each the best of
``--repeats`` rounds (these machines are shared and noisy).  The last line is
JSON: wall times (s), the marginal real-time factor of each file format
(simulated seconds per wall second of the whole command) and the file sizes.
"""

from __future__ import annotations

import argparse
import json
import tempfile
from pathlib import Path

from planetfmu.cli import main as cli
from planetfmu.config import GearSet
from planetfmu.runs.batch import record_length, simulate
from timing import best_of


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--revolutions", type=float, default=64.0, help="carrier revolutions (default 64)")
    parser.add_argument("--repeats", type=int, default=3, help="rounds, best kept (default 3)")
    args = parser.parse_args()
    gearset = GearSet()
    simulated = record_length(gearset, revolutions=args.revolutions) / 50e3
    simulate(gearset, revolutions=1)  # one-off costs of the first run in a process
    figures = {"simulated_s": simulated}
    figures["library_s"] = best_of(args.repeats, lambda: simulate(gearset, revolutions=args.revolutions))
    with tempfile.TemporaryDirectory() as folder:
        for fmt in ("csv", "npz"):
            out = Path(folder) / f"record.{fmt}"
            argv = ["simulate", "--revolutions", str(args.revolutions), "--out", str(out)]
            figures[f"simulate_{fmt}_s"] = best_of(args.repeats, lambda: cli(argv))
            figures[f"{fmt}_realtime_factor"] = simulated / figures[f"simulate_{fmt}_s"]
            figures[f"{fmt}_megabytes"] = out.stat().st_size / 1e6
    for name, value in figures.items():
        print(f"{name:24s} {value:10.3f}")
    print(json.dumps(figures))


if __name__ == "__main__":
    main()
