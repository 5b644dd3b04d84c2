"""Sideband lines of the transducer signal: where they are, and how strong (docs/model.md, 'Sidebands').

At constant speed the model's vibrations in the carrier frame are periodic
in the mesh cycle, so they hold lines at k*f_mesh only; eq. (3) multiplies
them by the modulation functions, periodic in the carrier angle.  That is
McFadden & Smith's (1985) model of the planet-pass modulation, and it
predicts every sideband from two spectra:

* ``paper`` coupling: the ring's y acceleration Y times the sum of the N
  shifted MFs, a function of N*theta_c: the line k*f_mesh + m*f_c has
  amplitude (R_r - R_c)*|Y_k|*|C_m|, C_m the Fourier coefficients of the sum,
  zero unless N divides m;
* ``per-planet`` coupling: planet i's own vibration is planet 1's, shifted by
  Zr*(i-1)/N mesh cycles, times its own MF; the N phases add up only where
  N divides k*Zr + m, to N*(R_r - R_c)*|V1_k|*|A_m|, A_m the coefficients of
  one MF (McFadden & Smith 1985; Inalpolat & Kahraman 2009).

The tests check the simulated lines against these predictions, with the MF
computed here from Graja et al.'s eq. (2) as printed.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from planetfmu.dynamics.kinematics import kinematics
from planetfmu.signals.sensor import coupled_vibrations, sensor_signal
from planetfmu.runs.batch import simulate
from planetfmu.signals.spectrum import amplitude_spectrum, sideband_lines

# Graja et al., Table 3 (Hz): H2 = 3000 Hz and its +/-4, 8, 12 f_c sidebands.
TABLE3_AROUND_3000 = [2871, 2914, 2957, 3000, 3043, 3086, 3129]
# Graja et al., Table 1: tooth count of the ring, planets, transducer radii (m).
ZR, N = 93, 4
R_RING, R_CARRIER = 0.186, 0.132
FS = 50e3


def mf_coefficients(summed: bool, orders: int = 12, samples: int = 4096) -> np.ndarray:
    """|Fourier coefficient| of eq. (2) over the carrier angle, m = -orders..orders (1/m).

    Eq. (2) as printed, MF = 1/sqrt(R_r^2 + R_c^2 - 2 R_r R_c sin(theta_c));
    ``summed``: the sum over the N planets at theta_c + 2 pi i/N.
    """
    theta = 2 * math.pi * np.arange(samples) / samples

    def mf(t):
        return 1.0 / np.sqrt(R_RING**2 + R_CARRIER**2 - 2 * R_RING * R_CARRIER * np.sin(t))

    values = sum(mf(theta + 2 * math.pi * i / N) for i in range(N)) if summed else mf(theta)
    c = np.abs(np.fft.fft(values)) / samples
    return np.concatenate([c[-orders:], c[: orders + 1]])  # index m + orders


@pytest.fixture(scope="module")
def runs(paper_gearset):
    """16 revolutions (1.488 s) with and without acquisition: the base record and each coupling's signal."""
    out = {}
    for antialias in (True, False):
        base = simulate(paper_gearset, revolutions=16, antialias=antialias)
        out["base", antialias] = base
        for coupling in ("paper", "per-planet"):
            v = coupled_vibrations(coupling, base.ring_acc_y, base.v)
            out[coupling, antialias] = sensor_signal(base.mf, v, paper_gearset.sensor)
    return out


def spectrum_of(gearset, signal):
    return amplitude_spectrum(signal, FS, kinematics(gearset).carrier_frequency_hz)


def lines_of(gearset, signal, harmonics=(1, 2, 3)):
    kin = kinematics(gearset)
    return sideband_lines(
        spectrum_of(gearset, signal),
        mesh_frequency=kin.mesh_frequency_hz,
        carrier_frequency=kin.carrier_frequency_hz,
        ring_teeth=gearset.geometry.ring_teeth,
        planets=gearset.geometry.planets,
        harmonics=harmonics,
        orders=12,
    )


def worst_forbidden_db(lines, rule, harmonic):
    allowed = [l.amplitude for l in lines if l.harmonic == harmonic and getattr(l, rule)]
    forbidden = [l.amplitude for l in lines if l.harmonic == harmonic and not getattr(l, rule)]
    return 20 * math.log10(max(forbidden) / max(allowed))


# The predictions hold to 4e-5 (measured); 1e-3 leaves room for the Hann
# leakage of the record's rounding to whole samples (0.2 sample in 74401).
PREDICTION_RTOL = 1e-3


@pytest.mark.parametrize("harmonic", [1, 3])
def test_paper_coupling_lines_are_the_ring_vibration_times_the_summed_mf(paper_gearset, runs, harmonic):
    lines = lines_of(paper_gearset, runs["paper", True])
    assert worst_forbidden_db(lines, "paper_rule", harmonic) < -50  # measured about -100 dB
    f_mesh = kinematics(paper_gearset).mesh_frequency_hz
    ring = spectrum_of(paper_gearset, runs["base", True].ring_acc_y).amplitude_at(harmonic * f_mesh)
    c = mf_coefficients(summed=True)
    for line in lines:
        if line.harmonic == harmonic and line.order % N == 0:
            predicted = (R_RING - R_CARRIER) * ring * c[line.order + 12]
            assert line.amplitude == pytest.approx(predicted, rel=PREDICTION_RTOL), line.label


def test_table3_lines_around_3000_hz(paper_gearset, runs):
    # Graja et al., Table 3 lists 3000 Hz +/- 4, 8, 12 f_c: the simulated lines
    # sit there, at the levels the summed MF sets (-22.0, -36.6, -50.2 dB).
    lines = lines_of(paper_gearset, runs["paper", True], harmonics=(3,))
    family = sorted((l for l in lines if l.order % N == 0), key=lambda l: l.frequency_hz)
    assert [l.frequency_hz for l in family] == pytest.approx(TABLE3_AROUND_3000, abs=1.0)  # paper rounds to 1 Hz
    mesh = next(l for l in family if l.order == 0)
    c = mf_coefficients(summed=True)
    for line in family:
        level = 20 * math.log10(line.amplitude / mesh.amplitude)
        assert level == pytest.approx(20 * math.log10(c[line.order + 12] / c[12]), abs=0.01), line.label
    assert [round(20 * math.log10(c[m + 12] / c[12]), 1) for m in (4, 8, 12)] == [-22.0, -36.6, -50.2]
    others = [l for l in lines if l.order % N]
    assert max(l.level_db for l in others) < min(l.level_db for l in family) - 40


def test_second_mesh_harmonic_does_not_reach_the_ring(paper_gearset, runs):
    # Parker (2000), docs/model.md, 'Mesh phasing': for Zs = 39, N = 4 the 2nd mesh
    # harmonic excites planet modes only, in which the ring does not move; the
    # paper coupling (the ring's y acceleration) therefore has no 2000 Hz family.
    base = runs["base", True]
    f_mesh = kinematics(paper_gearset).mesh_frequency_hz
    planet = spectrum_of(paper_gearset, base.v[:, 0])
    ring = spectrum_of(paper_gearset, base.ring_acc_y)
    # The harmonic is excited: planet 1's own vibration holds it at more than
    # half its 3rd-harmonic amplitude (measured 5.8 of 10.7 m/s^2) ...
    assert planet.amplitude_at(2 * f_mesh) > 0.5 * planet.amplitude_at(3 * f_mesh)
    # ... but the ring's translation, which holds the odd harmonics (translational
    # modes, (l*Zs +/- 1)/N an integer), has none of it: 7e-8 against 20 m/s^2.
    assert ring.amplitude_at(2 * f_mesh) < 1e-6 * ring.amplitude_at(3 * f_mesh)
    assert ring.amplitude_at(f_mesh) > 0.1 * ring.amplitude_at(3 * f_mesh)
    lines = lines_of(paper_gearset, runs["paper", True])
    strongest = max(l.amplitude for l in lines)
    second = max(l.amplitude for l in lines if l.harmonic == 2)
    assert 20 * math.log10(second / strongest) < -100


@pytest.mark.parametrize("harmonic", [1, 2, 3])
def test_per_planet_lines_are_the_planet_vibration_times_one_mf(paper_gearset, runs, harmonic):
    # McFadden & Smith 1985: only (k*Zr + m) multiple of N survive, each at
    # N*(R_r - R_c)*|V1_k|*|A_m|.
    lines = lines_of(paper_gearset, runs["per-planet", True])
    assert worst_forbidden_db(lines, "per_planet_rule", harmonic) < -50
    f_mesh = kinematics(paper_gearset).mesh_frequency_hz
    planet = spectrum_of(paper_gearset, runs["base", True].v[:, 0]).amplitude_at(harmonic * f_mesh)
    a = mf_coefficients(summed=False)
    allowed = [l for l in lines if l.harmonic == harmonic and (harmonic * ZR + l.order) % N == 0]
    assert len(allowed) == 6  # 25 orders, one in four
    for line in allowed:
        predicted = N * (R_RING - R_CARRIER) * planet * a[line.order + 12]
        assert line.amplitude == pytest.approx(predicted, rel=PREDICTION_RTOL), line.label
    mesh = next(l for l in lines if l.harmonic == harmonic and l.order == 0)
    if (harmonic * ZR) % N:
        assert mesh.level_db < -80  # suppressed mesh frequency


def test_first_harmonic_sidebands_are_asymmetric(paper_gearset, runs):
    # Zr = 93, N = 4, k = 1: m = -1, +3, -5, +7 survive (docs/model.md,
    # 'Sidebands'), strongest nearest the suppressed mesh line and weaker with
    # |m| (Inalpolat & Kahraman 2009); their mirror images are absent.
    lines = {l.order: l for l in lines_of(paper_gearset, runs["per-planet", True], harmonics=(1,))}
    survivors = [-1, 3, -5, 7]
    assert all(lines[m].per_planet_rule for m in survivors)
    levels = [lines[m].level_db for m in survivors]
    assert levels == sorted(levels, reverse=True) and levels[-1] > -60
    assert max(lines, key=lambda m: lines[m].amplitude) == -1
    for m in survivors:
        assert lines[-m].level_db < lines[m].level_db - 60, m  # measured: 70 dB and more


def test_point_sampling_aliases_and_acquisition_removes_it(paper_gearset, runs):
    # Why acquisition exists: without it the harmonics of the stiffness jumps
    # above the Nyquist frequency fold into the forbidden bins, only a few tens
    # of dB down.
    plain = lines_of(paper_gearset, runs["paper", False])
    filtered = lines_of(paper_gearset, runs["paper", True])
    assert worst_forbidden_db(plain, "paper_rule", 1) > -50
    assert worst_forbidden_db(filtered, "paper_rule", 1) < worst_forbidden_db(plain, "paper_rule", 1) - 30
    # The error of point sampling near the mesh line is those folded harmonics:
    # 49 and 51 f_mesh land at |fs - l f_mesh| = 1000.5 and 999.5 Hz, between
    # bins (fs is no multiple of f_c); its two largest bins are next to them.
    f_mesh = kinematics(paper_gearset).mesh_frequency_hz
    error = spectrum_of(paper_gearset, runs["paper", False] - runs["paper", True])
    band = np.flatnonzero((error.frequency > 900) & (error.frequency < 1100))
    top = band[np.argsort(error.amplitude[band])[-2:]]
    folded = np.abs(FS - np.array([49, 51]) * f_mesh)
    assert folded == pytest.approx([1000.51, 999.47], abs=0.01)
    for index in top:
        assert np.min(np.abs(error.frequency[index] - folded)) < error.resolution


def test_spectrum_amplitude_of_a_sinusoid():
    fs, fc = 50e3, 10.0
    t = np.arange(int(8 * fs / fc)) / fs
    x = 3.0 * np.sin(2 * np.pi * 1000.0 * t) + 0.5 * np.cos(2 * np.pi * 1040.0 * t) + 2.0
    spectrum = amplitude_spectrum(x, fs, fc)
    assert spectrum.revolutions == 8
    assert spectrum.amplitude_at(1000.0) == pytest.approx(3.0, rel=1e-9)
    assert spectrum.amplitude_at(1040.0) == pytest.approx(0.5, rel=1e-9)
    assert spectrum.amplitude_at(0.0) == pytest.approx(2.0, rel=1e-9)
    assert spectrum.amplitude_at(1020.0) < 1e-9
