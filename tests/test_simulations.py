"""Each master script in simulations/ runs on a short span and gives the physics it claims."""

from __future__ import annotations

import importlib.util
from pathlib import Path

import numpy as np
import pytest

from planetfmu.config import GearSet
from planetfmu.fmi.build import build_fmus
from planetfmu.dynamics.kinematics import carrier_speed

SIMULATIONS = Path(__file__).resolve().parent.parent / "simulations"


def load(name):
    spec = importlib.util.spec_from_file_location(f"simulation_{name}", SIMULATIONS / f"{name}.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


@pytest.fixture(scope="module")
def fmu_dir(tmp_path_factory):
    out = tmp_path_factory.mktemp("fmus")
    build_fmus(GearSet(), out)
    return out


def test_paper_reproduction(fmu_dir, tmp_path):
    result = load("paper_reproduction").run(tmp_path, revolutions=2, fmu_dir=fmu_dir, progress=False)
    assert (tmp_path / "report.md").exists() and len(result["figures"]) == 9
    assert "fmpy master" in (tmp_path / "report.md").read_text()


def test_sideband_couplings(fmu_dir):
    result = load("sideband_couplings").run(revolutions=4, harmonics=(1, 3), fmu_dir=fmu_dir)
    # docs/model.md, 'Sidebands' rules, with the acquisition's margin (>= 50 dB).
    for coupling in ("paper", "per-planet"):
        assert all(margin < -50 for margin in result[coupling]["forbidden_margin_db"].values()), coupling


def test_torque_step(fmu_dir):
    result = load("torque_step").run(duration=0.1, step_time=0.05, fmu_dir=fmu_dir)
    # Static load sharing is linear in the torque: twice the torque, twice the mean force.
    assert result["mean_force_after"] / result["mean_force_before"] == pytest.approx(2.0, rel=0.02)


def test_run_up(fmu_dir):
    result = load("run_up").run(start_rpm=1500, end_rpm=1600, duration=0.02, hold=5e-3, fmu_dir=fmu_dir)
    recorded, commanded = result["recorded_carrier_speed"][2:-2], result["commanded_carrier_speed"][2:-2]
    # np.gradient mixes the samples on both sides: keep only samples whose
    # neighbours share their commanded speed.
    change = np.abs(np.diff(commanded)) > 0
    steady = ~(np.append(change, False) | np.insert(change, 0, False))
    assert recorded[steady] == pytest.approx(commanded[steady], rel=1e-9)
    gs = GearSet()
    assert commanded[-1] > commanded[0] and commanded[0] == pytest.approx(carrier_speed(gs, 1500 * np.pi / 30), rel=1e-9)
