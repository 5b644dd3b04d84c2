"""Start-up benchmark: how long `planetfmu info` and `import planetfmu` take.

Run with ``make bench`` or ``.venv/bin/python benchmarks/startup.py``.

Each command runs ``--repeats`` times in a fresh interpreter; the figures are
the median wall times, with the bare interpreter (``python -c pass``) and
``import numpy`` measured in the same run for scale, since these machines are
shared and noisy.  The last line is JSON.
"""

from __future__ import annotations

import argparse
import json
import statistics
import subprocess
import sys
import time
from pathlib import Path

SCRIPT = Path(sys.executable).with_name("planetfmu")


def median_wall_time(command: list[str], repeats: int) -> float:
    """Median wall time of ``repeats`` runs of ``command`` (s)."""
    times = []
    for _ in range(repeats):
        start = time.perf_counter()
        subprocess.run(command, check=True, stdout=subprocess.DEVNULL)
        times.append(time.perf_counter() - start)
    return statistics.median(times)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=9, help="runs per command (default 9)")
    args = parser.parse_args()
    python = [sys.executable]
    figures = {
        "python_s": median_wall_time(python + ["-c", "pass"], args.repeats),
        "import_numpy_s": median_wall_time(python + ["-c", "import numpy"], args.repeats),
        "import_planetfmu_s": median_wall_time(python + ["-c", "import planetfmu"], args.repeats),
        "planetfmu_info_s": median_wall_time([str(SCRIPT), "info"], args.repeats),
        "planetfmu_info_json_s": median_wall_time([str(SCRIPT), "info", "--json"], args.repeats),
    }
    for name, value in figures.items():
        print(f"{name:24s} {value:6.3f} s")
    print(json.dumps(figures))


if __name__ == "__main__":
    main()
