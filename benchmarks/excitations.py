"""Cost of the damage and error models against the healthy gear set, side by side in one run.

Run with ``.venv/bin/python benchmarks/excitations.py`` (``--revolutions``,
``--repeats``).  Every case is the paper's gear set at its operating point,
simulated for the same span at 50 kHz, with anti-aliased acquisition (the
default) and with point values, and also stepped at 1 ms with a speed that
changes every step (a motor's, +0.02 % per step, interpolated between nodes):

- ``healthy``;
- ``sun_crack``: a 20 % crack on a sun tooth (the fault's period, docs/faults.md);
- ``transmission_error``: 1 um on every mesh; ``sun_runout``: 10 um;
  ``carrier_runout``: 10 um; ``all_errors``: the three together (0.5 um of transmission error and
  5 um of carrier run-out, so that the teeth stay in contact along the changing speed; exciter
  states appended to the modal state, docs/faults.md).

The last line is JSON: wall times (s) and each case's ratio to ``healthy``.
"""

from __future__ import annotations

import os

for _variable in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_variable, "1")  # one core, as the other benchmarks

import argparse  # noqa: E402
import dataclasses  # noqa: E402
import json  # noqa: E402

from planetfmu.config import Errors, GearSet, ToothFault  # noqa: E402
from planetfmu.dynamics.engine import Engine  # noqa: E402
from planetfmu.runs.batch import simulate  # noqa: E402
from timing import best_of  # noqa: E402

PAPER = GearSet()
CASES = {
    "healthy": PAPER,
    "sun_crack": dataclasses.replace(PAPER, faults=(ToothFault("sun", 1, "crack", 0.2),)),
    "transmission_error": dataclasses.replace(PAPER, errors=Errors(sun_planet_transmission_error=(1e-6,) * 4,
                                                                   ring_planet_transmission_error=(1e-6,) * 4)),
    "sun_runout": dataclasses.replace(PAPER, errors=Errors(sun_eccentricity=10e-6)),
    "carrier_runout": dataclasses.replace(PAPER, errors=Errors(carrier_eccentricity=10e-6)),
    # 0.5 um of transmission error: with 1 um, the three together would separate the teeth at 150 N*m
    # once the changing-speed run passes 1.036 times the paper's speed (the engine refuses it).
    "all_errors": dataclasses.replace(PAPER, errors=Errors(sun_planet_transmission_error=(0.5e-6,) * 4,
                                                           ring_planet_transmission_error=(0.5e-6,) * 4,
                                                           sun_eccentricity=10e-6, carrier_eccentricity=5e-6)),
}


def changing_speed(gearset: GearSet, steps: int) -> None:
    """1 ms steps at a speed that rises 0.02 % per step, 50 interval means each (the FMU acquisition path)."""
    engine = Engine(gearset)
    speed, torque = gearset.operation.input_speed, gearset.operation.input_torque
    for k in range(steps):
        engine.step_means(1e-3, speed * (1 + 2e-4 * k), torque, 50)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--revolutions", type=float, default=4.0, help="carrier revolutions (default 4)")
    parser.add_argument("--steps", type=int, default=200, help="1 ms steps of the changing-speed run (default 200)")
    parser.add_argument("--repeats", type=int, default=3, help="timed repetitions, best kept (default 3)")
    args = parser.parse_args()
    walls: dict[str, dict[str, float]] = {}
    for name, gearset in CASES.items():
        walls[name] = {
            "antialias": best_of(args.repeats, lambda g=gearset: simulate(g, revolutions=args.revolutions)),
            "points": best_of(args.repeats, lambda g=gearset: simulate(g, revolutions=args.revolutions, antialias=False)),
            "changing_speed": best_of(args.repeats, lambda g=gearset: changing_speed(g, args.steps)),
        }
        print(f"{name:20s} " + "  ".join(f"{k} {v:.3f} s" for k, v in walls[name].items()), flush=True)
    ratios = {name: {k: round(v / walls["healthy"][k], 3) for k, v in w.items()} for name, w in walls.items()}
    print(json.dumps({"revolutions": args.revolutions, "steps": args.steps, "wall_s": walls, "ratio_to_healthy": ratios}))


if __name__ == "__main__":
    main()
