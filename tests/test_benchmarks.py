"""The benchmark scripts keep running (their figures are for `make bench`, not asserted here).

Each runs on a short span and must end with its JSON line; the engine
benchmark's BDF run is a second, independent integration of the same
equations, so its agreement with the engine is checked too.
"""

from __future__ import annotations

import json
import math
import subprocess
import sys
from pathlib import Path

import pytest

BENCHMARKS = Path(__file__).resolve().parent.parent / "benchmarks"


def run_benchmark(script: str, *options: str) -> dict:
    result = subprocess.run(
        [sys.executable, str(BENCHMARKS / script), *options], capture_output=True, text=True, timeout=300, check=True
    )
    return json.loads(result.stdout.strip().splitlines()[-1])


def test_engine_benchmark_runs_and_bdf_agrees():
    figures = run_benchmark("engine.py", "--repeats", "1", "--bdf-span", "0.001")
    # scipy's BDF at rtol 1e-6 against the exact engine: agreement to its own tolerance.
    assert figures["bdf_relative_rms_error"] < 1e-4
    assert figures["realtime_factor"] > 0 and figures["speedup_vs_bdf"] > 0


@pytest.mark.parametrize(
    "script, options",
    [
        ("startup.py", ("--repeats", "1")),
        ("cosim.py", ("--revolutions", "0.1", "--frame-span", "0.01")),
        ("record_files.py", ("--revolutions", "1", "--repeats", "1")),
    ],
)
def test_benchmark_runs(script, options):
    figures = run_benchmark(script, *options)
    assert figures and all(isinstance(value, (int, float, str)) for value in figures.values())


def test_excitations_benchmark_runs_every_case():
    # 190 steps pass 1.036 times the paper's speed, where every error case must still keep its teeth in contact.
    figures = run_benchmark("excitations.py", "--revolutions", "0.2", "--steps", "190", "--repeats", "1")
    cases = {"healthy", "sun_crack", "transmission_error", "sun_runout", "carrier_runout", "all_errors"}
    assert set(figures["ratio_to_healthy"]) == cases
    assert all(value > 0 for ratios in figures["ratio_to_healthy"].values() for value in ratios.values())


def test_speed_change_benchmark_runs_and_the_interpolation_holds_its_bound():
    figures = run_benchmark("speed_change.py", "--duration", "0.01", "--exact-span", "0.004", "--repeats", "1")
    errors = [value for key, value in figures.items() if key.endswith("_error")]
    assert len(errors) == 4 and max(errors) < 1e-6  # docs/time.md, section 7
    # A marginal cost over this short span is noise-dominated: only check that it was measured.
    assert math.isfinite(figures["fmu_k50_antialias_ramp_cost_vs_constant"])


@pytest.mark.parametrize("scenario", ["mix", "fmpy-cli", "six-bad"])
def test_soak_benchmark_runs_its_scenarios(scenario):
    # Two processes each: every check inside them (refusals with their
    # statuses, bit-for-bit restored states, the fmpy CLI's 47 result lines)
    # holds, and they leave no temporary file (their counts are the figures).
    figures = run_benchmark("soak.py", "--scenario", scenario, "--runs", "2", "--libcosim-runs", "1")
    masters = [figures[label] for label in ("fmpy", "libcosim", "fmpy-cli", "six-bad") if label in figures]
    assert masters and sum(master["runs"] for master in masters) >= 2
    for master in masters:
        assert master["wrong"] == 0 and master["leaked_temporary_files"] == 0 and master["hangs"] == 0


def test_drivetrain_benchmark_runs():
    figures = run_benchmark("drivetrain.py", "--duration", "0.05", "--no-libcosim")
    assert figures["fmpy_realtime_factor"] > 0
    assert 0 < figures["do_step_share_gearbox"] < 1
