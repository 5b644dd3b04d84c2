"""Each master script in simulations/ runs through the FMUs on a short span and gives the physics it claims."""

from __future__ import annotations

import importlib.util
import math
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from planetfmu.config import GearSet
from planetfmu.fmi.build import build_fmus

SIMULATIONS = Path(__file__).resolve().parent.parent / "simulations"
# Graja et al., Table 1: sun and ring teeth, planets, transducer radii (m).
ZS, ZR, N = 39, 93, 4
R_RING, R_CARRIER = 0.186, 0.132


def load(name):
    spec = importlib.util.spec_from_file_location(f"simulation_{name}", SIMULATIONS / f"{name}.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def mf_coefficients(summed: bool, orders: int = 12, samples: int = 4096) -> np.ndarray:
    """|Fourier coefficient| of Graja et al.'s eq. (2) (summed over the N planets or of one), index m + orders."""
    theta = 2 * math.pi * np.arange(samples) / samples

    def mf(t):
        return 1.0 / np.sqrt(R_RING**2 + R_CARRIER**2 - 2 * R_RING * R_CARRIER * np.sin(t))

    values = sum(mf(theta + 2 * math.pi * i / N) for i in range(N)) if summed else mf(theta)
    c = np.abs(np.fft.fft(values)) / samples
    return np.concatenate([c[-orders:], c[: orders + 1]])


def db(ratio):
    return 20 * math.log10(ratio)


@pytest.fixture(scope="module")
def fmu_dir(tmp_path_factory):
    out = tmp_path_factory.mktemp("fmus")
    build_fmus(GearSet(), out)
    return out


def test_paper_reproduction(fmu_dir, tmp_path):
    # Through the FMUs, 2 revolutions: the report says where the record came
    # from, and the Table 3 family around 3000 Hz has the levels the summed
    # eq. (2) gives (McFadden & Smith 1985; -22.0, -36.6, -50.2 dB), the
    # 2000 Hz family none (Parker 2000: planet modes only).
    result = load("paper_reproduction").run(tmp_path, revolutions=2, fmu_dir=fmu_dir, progress=False)
    assert [p.name for p in result["figures"]] == sorted(p.name for p in tmp_path.glob("fig*.png"))
    assert len(result["figures"]) == 10  # the paper's nine and Fig. 16 (carrier and fixed frame)
    assert "fmpy master" in (tmp_path / "report.md").read_text()
    lines = result["analysis"].lines["paper"]
    c = mf_coefficients(summed=True)
    for m in (4, 8, 12):
        for sign in (1, -1):
            level = db(lines[3, sign * m].amplitude / lines[3, 0].amplitude)
            # One revolution is analysed (9300 samples, 0.1 short of two): 0.05 dB
            # covers its leakage (measured 0.016 dB).
            assert level == pytest.approx(db(c[m + 12] / c[12]), abs=0.05), sign * m
    assert max(lines[2, m].amplitude for m in range(-12, 13)) < 1e-6 * lines[3, 0].amplitude


def test_sideband_couplings(fmu_dir):
    # 3 whole revolutions; the 0.05 makes sure the record, rounded to whole
    # samples, still holds the third (3 revolutions are 13950.15 samples).
    result = load("sideband_couplings").run(revolutions=3.05, harmonics=(1, 3), fmu_dir=fmu_dir)
    # docs/model.md, 'Sidebands' rules, with the acquisition's margin (>= 50 dB;
    # measured -68 to -78 dB, the leakage floor of 3 analysed revolutions).
    for coupling in ("paper", "per-planet"):
        assert all(margin < -50 for margin in result[coupling]["forbidden_margin_db"].values()), coupling
    summed, single = mf_coefficients(summed=True), mf_coefficients(summed=False)
    # Paper coupling: sidebands m*f_c, m a multiple of N, relative to the mesh
    # line as the summed MF's coefficients (0.05 dB: leakage, measured 0.01 dB).
    paper = {(l.harmonic, l.order): l.amplitude for l in result["paper"]["lines"]}
    for k in (1, 3):
        for m in (-8, -4, 4, 8):
            assert db(paper[k, m] / paper[k, 0]) == pytest.approx(db(summed[m + 12] / summed[12]), abs=0.05), (k, m)
    # Per-planet coupling: only (k*Zr + m) multiples of N, each with one MF's
    # coefficient; k = 1 keeps -1, +3, -5, +7, strongest at -1 and asymmetric
    # (McFadden & Smith 1985; Inalpolat & Kahraman 2009).
    planet = {(l.harmonic, l.order): l.amplitude for l in result["per-planet"]["lines"]}
    for k, reference in ((1, -1), (3, 1)):
        allowed = [m for m in range(-12, 13) if (k * ZR + m) % N == 0]
        assert reference in allowed and max(allowed, key=lambda m: planet[k, m]) == reference
        for m in allowed:
            expected = db(single[m + 12] / single[reference + 12])
            assert db(planet[k, m] / planet[k, reference]) == pytest.approx(expected, abs=0.05), (k, m)
    assert db(planet[1, 1] / planet[1, -1]) < -60  # the mirror of the strongest sideband is absent


def test_torque_step(fmu_dir):
    # Static load sharing (Lin & Parker 1999; docs/model.md): each planet's
    # ring mesh carries T/(N r_bs) on average, r_bs = Zs m cos(20 deg)/2 the
    # sun's base radius: 1023.2 N at 150 N*m, 2046.5 N at 300 N*m.
    result = load("torque_step").run(duration=0.1, step_time=0.05, fmu_dir=fmu_dir)
    base_radius = ZS * 2e-3 / 2 * math.cos(math.radians(20))
    # Each window holds 10 mesh cycles to within a sample, and the force
    # swings by +/-50 % over a cycle; that leaves ~1e-3 in the mean (measured 2e-4).
    assert result["mean_force_before"] == pytest.approx(150 / (N * base_radius), rel=2e-3)
    assert result["mean_force_after"] == pytest.approx(300 / (N * base_radius), rel=2e-3)
    # Every planet carries the same share, on its sun and ring mesh alike (moment
    # balance of the planet); one planet's mean is less averaged (measured 1.4e-3).
    record = result["record"]
    after = record.time > 0.09
    for force in (record.ring_mesh_force[after], record.sun_mesh_force[after]):
        assert force.mean(axis=0) == pytest.approx(np.full(N, 300 / (N * base_radius)), rel=5e-3)


def test_run_up_script_command_line():
    # The run-up study (physics in tests/test_run_up.py): its options are
    # documented, and bad input ends with status 2 and one line, no traceback.
    script = str(SIMULATIONS / "run_up.py")
    result = subprocess.run([sys.executable, script, "--help"], capture_output=True, text=True, check=True)
    for option in ("--duration", "--start", "--end", "--spectrogram", "--order-map", "--frame-size", "--step",
                   "--fmu-dir"):
        assert option in result.stdout, option
    bad = subprocess.run([sys.executable, script, "--duration", "-1"], capture_output=True, text=True)
    assert bad.returncode == 2 and "duration must be" in bad.stderr and "Traceback" not in bad.stderr
    schedule = load("run_up").ramp_schedule(GearSet(), start_fraction=0.1, end_fraction=1.0, duration=10.0, step=1e-3)
    # 10 s at 1 ms: a new speed every step, the mid-step speed of the 10 % -> 100 % ramp.
    assert schedule.times.size == 10_000
    full = GearSet().operation.input_speed
    points = np.arange(10_000) * 1e-3
    assert schedule.input_speed == pytest.approx(full * (0.1 + 0.9 * (points + 5e-4) / 10.0), rel=1e-12)
    # Each row starts on its communication point, m*1 ms exactly ...
    assert np.array_equal(schedule.times, points)
    # ... and sampled at the instants k/fs the master uses (an ulp either side
    # of m*1 ms), every step gets its own speed.
    fs = 50 / 1e-3
    speeds, _ = schedule.at(np.arange(0, 500_000, 50) / fs)
    assert np.array_equal(speeds, schedule.input_speed)


def test_manufacturing_errors(tmp_path):
    # Cyclic symmetry forbids the paper coupling's even mesh harmonics (healthy: numerical noise).  A carrier
    # run-out brings 2*f_mesh back, in proportion to the run-out (the model is linear in it: doubling gives
    # +6.02 dB); a sun run-out brings it back shifted by the sun's turn relative to the carrier, f_sun - f_c
    # (docs/faults.md).  Own FMU directory: each case's build carries its gear set.
    from planetfmu.config import Errors

    cases = {"carrier 10": Errors(carrier_eccentricity=10e-6), "carrier 20": Errors(carrier_eccentricity=20e-6),
             "sun 10": Errors(sun_eccentricity=10e-6)}
    result = load("manufacturing_errors").run(revolutions=2, fmu_dir=tmp_path / "fmus", cases=cases)
    # f_sun - f_c = f_sun*Zr/(Zs + Zr) with the ring fixed; the paper's input speed is 2183.6 rpm.
    shift = result["frequencies"]["second harmonic + sun turn"] - result["frequencies"]["second harmonic"]
    assert shift == pytest.approx(2183.6 / 60 * ZR / (ZS + ZR), rel=1e-4)
    levels = result["levels"]
    assert levels["healthy"]["second harmonic"] < -120
    assert levels["carrier 10"]["second harmonic"] > -40 > -55 > levels["carrier 10"]["second harmonic + sun turn"]
    assert levels["carrier 20"]["second harmonic"] - levels["carrier 10"]["second harmonic"] == pytest.approx(6.02, abs=0.05)
    assert levels["sun 10"]["second harmonic + sun turn"] > -40 > -55 > levels["sun 10"]["second harmonic"]
