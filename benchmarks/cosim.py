"""Co-simulation benchmark: the FMI chain against a trivial pair of FMUs with the same variables.

Run with ``make bench`` or ``.venv/bin/python benchmarks/cosim.py``.

The fmpy master of ``planetfmu cosim`` runs PlanetaryGearbox + RingSensor on
the paper scenario (N = 4, 16 carrier revolutions, 20 us communication step)
and, in the same process, the same master over two pass-through pythonfmu
FMUs with the same variables (benchmarks/trivial_fmus/), so the ratio shows
what the model adds over the FMI plumbing.  Both with and without the
anti-aliased acquisition.  Then the same with 50-sample frames at a 1 ms
step against two pass-through frame FMUs (trivial_*_frames.py) whose
variables sit behind the same vectorised access as the real slaves', as
marginal wall time per step (the difference of two run lengths, so that
start-up is left out).  The last line is JSON: realtime_factor and
ratio_vs_trivial_pair are for the default (anti-aliasing on).
"""

from __future__ import annotations

import os

for _variable in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_variable, "1")  # one core, as the targets are stated

import argparse  # noqa: E402
import json  # noqa: E402
import tempfile  # noqa: E402
import time  # noqa: E402
from pathlib import Path  # noqa: E402

from planetfmu.config import GearSet  # noqa: E402
from planetfmu.masters import cosimulate  # noqa: E402
from planetfmu.fmi.build import build_fmu, build_fmus  # noqa: E402
from planetfmu.runs.batch import record_length  # noqa: E402

TRIVIAL = Path(__file__).resolve().parent / "trivial_fmus"


def timed(function) -> float:
    start = time.perf_counter()
    function()
    return time.perf_counter() - start


def frame_figures(gearset, folder: Path, span: float, result: dict) -> None:
    """K = 50 frames at a 1 ms step: the model chain against the trivial frame pair, marginal ms per step."""
    K, H = 50, 1e-3
    real = build_fmus(gearset, folder / "model_k50", frame_size=K)
    trivial = (
        build_fmu(TRIVIAL / "trivial_gearbox_frames.py", "PlanetaryGearbox", gearset, folder / "trivial_k50", frame_size=K)[0],
        build_fmu(TRIVIAL / "trivial_sensor_frames.py", "RingSensor", gearset, folder / "trivial_k50", frame_size=K)[0],
    )
    lengths = (0.02, 0.02 + span)  # two run lengths: their difference leaves out the start-up

    def per_step(fmus, antialias):
        walls = [
            min(timed(lambda: cosimulate(gearset, duration=length, frame_size=K, step=H, antialias=antialias, fmus=fmus))
                for _ in range(2))
            for length in lengths
        ]
        return (walls[1] - walls[0]) / span * H  # s per step

    for antialias in (True, False):
        tag = "" if antialias else "_point_sampled"
        model, baseline = per_step((real.gearbox, real.sensor), antialias), per_step(trivial, antialias)
        result[f"frames_k50_model_ms_per_step{tag}"] = round(model * 1e3, 3)
        result[f"frames_k50_trivial_ms_per_step{tag}"] = round(baseline * 1e3, 3)
        result[f"frames_k50_realtime_factor{tag}"] = round(H / model, 3)
        result[f"frames_k50_ratio_vs_trivial_pair{tag}"] = round(model / baseline, 2)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--revolutions", type=float, default=16.0, help="carrier revolutions (default 16)")
    parser.add_argument("--frame-span", type=float, default=0.3,
                        help="simulated seconds of the K = 50 frame runs beyond the shortest (default 0.3)")
    args = parser.parse_args()
    gearset = GearSet()
    sample_rate = 50e3
    simulated = record_length(gearset, revolutions=args.revolutions, sample_rate=sample_rate) / sample_rate
    with tempfile.TemporaryDirectory() as folder:
        folder = Path(folder)
        real = build_fmus(gearset, folder / "model")
        trivial = (
            build_fmu(TRIVIAL / "trivial_gearbox.py", "PlanetaryGearbox", gearset, folder / "trivial")[0],
            build_fmu(TRIVIAL / "trivial_sensor.py", "RingSensor", gearset, folder / "trivial")[0],
        )
        result = {"scenario": f"N=4, {args.revolutions:g} revolutions ({simulated:.4f} s), 20 us step, fmpy master"}
        for antialias in (True, False):
            tag = "" if antialias else "_point_sampled"

            def run(fmus):
                return cosimulate(gearset, revolutions=args.revolutions, antialias=antialias, fmus=fmus)

            model = timed(lambda: run((real.gearbox, real.sensor)))
            baseline = timed(lambda: run(trivial))
            result[f"model_wall_s{tag}"] = round(model, 3)
            result[f"trivial_pair_wall_s{tag}"] = round(baseline, 3)
            result[f"realtime_factor{tag}"] = round(simulated / model, 3)
            result[f"ratio_vs_trivial_pair{tag}"] = round(model / baseline, 3)
            result[f"model_us_per_step{tag}"] = round(model / simulated * 20, 1)
            result[f"trivial_us_per_step{tag}"] = round(baseline / simulated * 20, 1)
        frame_figures(gearset, folder, args.frame_span, result)
    for key, value in result.items():
        print(f"{key:36s} {value}")
    print(json.dumps(result))


if __name__ == "__main__":
    main()
