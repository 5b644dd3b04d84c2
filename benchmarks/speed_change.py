"""Continuous speed benchmark: a run whose speed changes every step against one at constant speed.

Run with ``.venv/bin/python benchmarks/speed_change.py [--duration S] [--repeats N]``.

Side by side in one process, each the same length (default 1 s) of the
paper's gear set at 50 kHz through :func:`planetfmu.simulate`:

1. constant speed (the paper's operating point);
2. a ramp from 90 % to 100 % of that speed with a new value every 1 ms (a
   motor FMU's speed at a 1 ms communication step);
3. the same ramp with a new value every 20 us sample;
4. the exact path (``exact_speed=True``, one modal decomposition per
   distinct speed) on a short span of ramp 2, scaled per simulated second,
   and the errors of ramps 2 and 3 against it (ramp 3 over 4 ms).

each with anti-aliased acquisition (the default) and with point values; then
ramp 2 against constant speed through the FMU chain (fmpy master, 50-sample
frames at a 1 ms step; the marginal cost per step, from two run lengths, so
that the FMUs' start-up does not dilute the ratio), unless ``--no-fmus``.
The last line is JSON: the wall times, real-time factors (simulated seconds
per wall second), the ratios of each ramp to the constant-speed run, and the
interpolated ramp's error against the exact path (relative RMS of the signal).
"""

from __future__ import annotations

import os

for _variable in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_variable, "1")

import argparse  # noqa: E402
import json  # noqa: E402

import numpy as np  # noqa: E402

from planetfmu.config import GearSet  # noqa: E402
from planetfmu.runs.batch import simulate  # noqa: E402
from planetfmu.runs.inputs import InputSchedule  # noqa: E402
from timing import best_of  # noqa: E402

SAMPLE_RATE = 50e3  # Hz


def ramp(gearset: GearSet, duration: float, step: float) -> InputSchedule:
    """90 % -> 100 % of the operating speed over ``duration`` (s), a new value every ``step`` (s)."""
    speed, torque = gearset.operation.input_speed, gearset.operation.input_torque
    t = np.arange(round(duration / step)) * step
    return InputSchedule(t, speed * (0.9 + 0.1 * t / duration), np.full(t.size, torque))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--duration", type=float, default=1.0, help="simulated seconds per run (default 1)")
    parser.add_argument("--exact-span", type=float, default=0.05, help="simulated seconds of the exact path (default 0.05)")
    parser.add_argument("--repeats", type=int, default=2, help="timed repetitions, best kept (default 2)")
    parser.add_argument("--no-fmus", action="store_true", help="skip the FMU chain (K = 50 frames at 1 ms)")
    args = parser.parse_args()
    gearset = GearSet()
    D = args.duration
    runs = {
        "constant": None,
        "ramp_1ms": ramp(gearset, D, 1e-3),
        "ramp_20us": ramp(gearset, D, 1 / SAMPLE_RATE),
    }
    result: dict[str, object] = {"scenario": f"paper gear set, {D:g} s at {SAMPLE_RATE:g} Hz, ramp 90 -> 100 % speed"}
    for antialias in (True, False):
        mode = "antialias" if antialias else "point"
        walls = {}
        for name, inputs in runs.items():
            walls[name] = best_of(
                args.repeats, lambda: simulate(gearset, duration=D, inputs=inputs, antialias=antialias)
            )
            result[f"{mode}_{name}_wall_s"] = round(walls[name], 3)
            result[f"{mode}_{name}_realtime_factor"] = round(D / walls[name], 2)
        for name in ("ramp_1ms", "ramp_20us"):
            result[f"{mode}_{name}_cost_vs_constant"] = round(walls[name] / walls["constant"], 2)
        span = args.exact_span
        short = ramp(gearset, span, 1e-3)
        exact_wall = best_of(1, lambda: simulate(gearset, duration=span, inputs=short, antialias=antialias, exact_speed=True))
        result[f"{mode}_exact_ramp_1ms_wall_per_simulated_s"] = round(exact_wall / span, 2)
        result[f"{mode}_exact_cost_vs_constant"] = round(exact_wall / span / (walls["constant"] / D), 1)
        fast = simulate(gearset, duration=span, inputs=short, antialias=antialias)
        exact = simulate(gearset, duration=span, inputs=short, antialias=antialias, exact_speed=True)
        result[f"{mode}_interpolation_error"] = float(
            np.sqrt(np.mean((fast.signal - exact.signal) ** 2) / np.mean(exact.signal**2))
        )
        # A new speed every sample: one engine call for the whole run, blocks at their mean speed.
        per_sample = ramp(gearset, 4e-3, 1 / SAMPLE_RATE)
        fast = simulate(gearset, duration=4e-3, inputs=per_sample, antialias=antialias)
        exact = simulate(gearset, duration=4e-3, inputs=per_sample, antialias=antialias, exact_speed=True)
        result[f"{mode}_per_sample_error"] = float(
            np.sqrt(np.mean((fast.signal - exact.signal) ** 2) / np.mean(exact.signal**2))
        )
    if not args.no_fmus:
        # The same through the FMU chain at a 1 ms step with 50-sample frames (how a motor FMU's speed arrives).
        import shutil
        import tempfile

        from planetfmu.masters import cosimulate

        fmu_dir = tempfile.mkdtemp(prefix="planetfmu_bench_")
        spans = (0.02, 0.02 + max(min(D, 0.3), 0.02))  # the marginal cost per step: the difference of two lengths
        cosimulate(gearset, fmu_dir=fmu_dir, duration=0.002, frame_size=50, step=1e-3)  # build once
        for antialias in (True, False):
            mode = "antialias" if antialias else "point"
            per_step = {}
            for name in ("constant", "ramp_1ms"):
                walls = [
                    best_of(args.repeats, lambda: cosimulate(
                        gearset, fmu_dir=fmu_dir, duration=span, frame_size=50, step=1e-3, antialias=antialias,
                        inputs=None if name == "constant" else ramp(gearset, span, 1e-3),
                    ))
                    for span in spans
                ]
                per_step[name] = (walls[1] - walls[0]) / (spans[1] - spans[0])  # s per simulated s = ms per 1 ms step
            result[f"fmu_k50_{mode}_constant_ms_per_step"] = round(per_step["constant"], 2)
            result[f"fmu_k50_{mode}_ramp_ms_per_step"] = round(per_step["ramp_1ms"], 2)
            result[f"fmu_k50_{mode}_ramp_cost_vs_constant"] = round(per_step["ramp_1ms"] / per_step["constant"], 2)
        shutil.rmtree(fmu_dir, ignore_errors=True)  # the FMUs built for this run
    for key, value in result.items():
        print(f"{key:44s} {value}")
    print(json.dumps(result))


if __name__ == "__main__":
    main()
