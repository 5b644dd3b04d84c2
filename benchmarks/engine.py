"""Engine benchmark: the paper scenario against scipy's BDF on the same equations.

Run with ``make bench`` or ``.venv/bin/python benchmarks/engine.py``.

1. The paper scenario at library level: N = 4, 16 carrier revolutions
   (about 1.49 s), 50 kHz, point samples of every channel (the engine), and
   the same run with anti-aliased acquisition (engine + filter + sensor),
   with and without the fixed-frame acceleration (``fixed_frame=False``).
2. In the same process, scipy.integrate.solve_ivp (BDF, rtol 1e-6, exact
   Jacobian of each stiffness segment) on the same reduced equations over a
   short span, scaled per simulated second.

The last line is JSON: realtime_factor (simulated seconds per wall second of
the engine run), speedup_vs_bdf (BDF wall time per simulated second over the
engine's), and the other measured figures.
"""

from __future__ import annotations

import os

# Targets are stated for one core: keep BLAS from spreading the small matrix
# products over threads (set before numpy is imported).
for _variable in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_variable, "1")

import argparse  # noqa: E402
import json  # noqa: E402
import time  # noqa: E402

import numpy as np  # noqa: E402
import scipy.integrate  # noqa: E402

from planetfmu.config import GearSet  # noqa: E402
from planetfmu.dynamics.engine import Engine  # noqa: E402
from planetfmu.dynamics.kinematics import kinematics  # noqa: E402
from planetfmu.runs.batch import record_length, simulate  # noqa: E402
from timing import best_of  # noqa: E402


def engine_run(gearset: GearSet, samples: int, sample_rate: float) -> None:
    engine = Engine(gearset)
    engine.advance(samples / sample_rate, sample_times=np.arange(1, samples + 1) / sample_rate)


def bdf_run(gearset: GearSet, span: float, sample_rate: float):
    """BDF on the engine's reduced first-order equations; returns (wall s, ring acc y samples)."""
    engine = Engine(gearset)
    dyn = engine.dynamics(gearset.operation.input_speed)
    torque = gearset.operation.input_torque
    schedule = engine.schedule
    reduced = engine.reduced  # the same reduced equations the engine integrates
    damping = reduced._damping + dyn.carrier_speed * reduced._gyro
    matrices = [reduced.state_matrix(k, dyn.carrier_speed, damping)[0] for k in schedule.segment_stiffness]
    nr = engine.state_size // 2
    force = np.zeros(engine.state_size)
    force[nr:] = reduced._mass_inv @ reduced._load * torque
    phase0 = engine.phase
    f_mesh = dyn.mesh_frequency

    def segment(t):
        return int(schedule.segment_of(phase0 + f_mesh * t)[0])

    def rhs(t, x):
        return matrices[segment(t)] @ x + force

    def jac(t, x):
        return matrices[segment(t)]

    x0 = engine.physical_state()
    times = np.arange(1, int(round(span * sample_rate)) + 1) / sample_rate
    start = time.perf_counter()
    solution = scipy.integrate.solve_ivp(
        rhs, (0.0, times[-1]), x0, method="BDF", rtol=1e-6, atol=1e-12, jac=jac, t_eval=times
    )
    wall = time.perf_counter() - start
    ring_y = [(reduced.output_map(schedule.segment_stiffness[segment(t)], matrices[segment(t)])) for t in times]
    acc = np.array([H[1] @ x + h[1] * torque for (H, h), x in zip(ring_y, solution.y.T)])
    exact = Engine(gearset).advance(times[-1], sample_times=times).values[:, 1]
    error = float(np.sqrt(np.mean((acc - exact) ** 2) / np.mean(exact**2)))
    return wall, error, solution.nfev


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=3, help="timed repetitions, best kept (default 3)")
    parser.add_argument("--bdf-span", type=float, default=0.005, help="simulated span for BDF in s (default 0.005)")
    args = parser.parse_args()
    gearset = GearSet()
    sample_rate = 50e3
    samples = record_length(gearset, sample_rate=sample_rate)
    simulated = samples / sample_rate
    engine_wall = best_of(args.repeats, lambda: engine_run(gearset, samples, sample_rate))
    acquisition_wall = best_of(args.repeats, lambda: simulate(gearset, sample_rate=sample_rate))
    lean_wall = best_of(args.repeats, lambda: simulate(gearset, sample_rate=sample_rate, fixed_frame=False))
    bdf_wall, bdf_error, bdf_evaluations = bdf_run(gearset, args.bdf_span, sample_rate)
    result = {
        "scenario": f"N=4, 16 revolutions ({simulated:.4f} s), {sample_rate:g} Hz, f_mesh {kinematics(gearset).mesh_frequency_hz:.2f} Hz",
        "engine_wall_s": round(engine_wall, 4),
        "realtime_factor": round(simulated / engine_wall, 2),
        "acquisition_wall_s": round(acquisition_wall, 4),
        "acquisition_realtime_factor": round(simulated / acquisition_wall, 2),
        "acquisition_without_fixed_frame_wall_s": round(lean_wall, 4),
        "acquisition_without_fixed_frame_realtime_factor": round(simulated / lean_wall, 2),
        "bdf_span_s": args.bdf_span,
        "bdf_wall_s": round(bdf_wall, 3),
        "bdf_wall_per_simulated_s": round(bdf_wall / args.bdf_span, 2),
        "bdf_rhs_evaluations": int(bdf_evaluations),
        "bdf_relative_rms_error": bdf_error,
        "speedup_vs_bdf": round((bdf_wall / args.bdf_span) / (engine_wall / simulated), 1),
    }
    for key, value in result.items():
        print(f"{key:32s} {value}")
    print(json.dumps(result))


if __name__ == "__main__":
    main()
