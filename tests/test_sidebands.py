"""Sideband selection rules of the transducer signal (docs/model.md, 'Sidebands', Table 3)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from planetfmu.dynamics.kinematics import kinematics
from planetfmu.signals.sensor import coupled_vibrations, sensor_signal
from planetfmu.runs.batch import simulate
from planetfmu.signals.spectrum import amplitude_spectrum, sideband_lines

# The paper's Table 3 (Hz): H2 = 3000 Hz and its +/-4, 8, 12 f_c sidebands.
TABLE3_AROUND_3000 = [2871, 2914, 2957, 3000, 3043, 3086, 3129]


@pytest.fixture(scope="module")
def records(paper_gearset):
    out = {}
    for antialias in (True, False):
        base = simulate(paper_gearset, revolutions=16, antialias=antialias)
        for coupling in ("paper", "per-planet"):
            v = coupled_vibrations(coupling, base.ring_acc_y, base.v)
            out[coupling, antialias] = sensor_signal(base.mf, v, paper_gearset.sensor)
    return out


def lines_of(gearset, signal, harmonics=(1, 2, 3)):
    kin = kinematics(gearset)
    spectrum = amplitude_spectrum(signal, 50e3, kin.carrier_frequency_hz)
    return sideband_lines(
        spectrum,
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


@pytest.mark.parametrize("harmonic", [1, 3])
def test_paper_coupling_lines_only_at_multiples_of_n(paper_gearset, records, harmonic):
    lines = lines_of(paper_gearset, records["paper", True])
    assert worst_forbidden_db(lines, "paper_rule", harmonic) < -50
    # The allowed family is really there (within 60 dB of the mesh line).
    for m in (0, 4, -4, 8, -8):
        line = next(l for l in lines if l.harmonic == harmonic and l.order == m)
        assert line.level_db > -60, line


def test_table3_lines_around_3000_hz(paper_gearset, records):
    # The lines of Table 3 are really in the simulated spectrum: each within
    # 60 dB of the strongest line (measured: 0, -22, -37, -50 dB).
    lines = lines_of(paper_gearset, records["paper", True], harmonics=(3,))
    family = sorted((l for l in lines if l.order in (0, 4, -4, 8, -8, 12, -12)), key=lambda l: l.frequency_hz)
    assert [l.frequency_hz for l in family] == pytest.approx(TABLE3_AROUND_3000, abs=1.0)  # paper rounds to 1 Hz
    assert all(l.level_db > -60 for l in family)
    others = [l for l in lines if l.order % 4]
    assert max(l.level_db for l in others) < min(l.level_db for l in family) - 40


def test_second_mesh_harmonic_does_not_reach_the_ring(paper_gearset, records):
    # Parker (2000), docs/model.md, 'Mesh phasing': for Zs = 39, N = 4 the 2nd mesh
    # harmonic excites planet modes only, in which the ring does not move; the
    # paper coupling (the ring's y acceleration) therefore has no 2000 Hz family.
    lines = lines_of(paper_gearset, records["paper", True])
    strongest = max(l.amplitude for l in lines)
    second = max(l.amplitude for l in lines if l.harmonic == 2)
    assert 20 * math.log10(second / strongest) < -100


@pytest.mark.parametrize("harmonic", [1, 2, 3])
def test_per_planet_coupling_rule(paper_gearset, records, harmonic):
    # McFadden & Smith 1985: only (k*Zr + m) multiple of N.
    lines = lines_of(paper_gearset, records["per-planet", True])
    assert worst_forbidden_db(lines, "per_planet_rule", harmonic) < -50
    mesh = next(l for l in lines if l.harmonic == harmonic and l.order == 0)
    if (harmonic * paper_gearset.geometry.ring_teeth) % 4:
        assert mesh.level_db < -80  # suppressed mesh frequency


def test_first_harmonic_sidebands_are_asymmetric(paper_gearset, records):
    # Zr = 93, N = 4, k = 1: m = -1, +3, -5, +7 survive (docs/model.md, 'Sidebands').
    lines = {l.order: l for l in lines_of(paper_gearset, records["per-planet", True], harmonics=(1,))}
    for m in (-1, 3, -5, 7):
        assert lines[m].per_planet_rule and lines[m].level_db > -60
    for m in (1, -3, 5, -7):
        assert lines[m].level_db < -80


def test_point_sampling_aliases_and_acquisition_removes_it(paper_gearset, records):
    # Why acquisition exists: without it the harmonics of the stiffness jumps
    # above the Nyquist frequency fold into the forbidden bins, only a few tens
    # of dB down.
    plain = lines_of(paper_gearset, records["paper", False])
    filtered = lines_of(paper_gearset, records["paper", True])
    assert worst_forbidden_db(plain, "paper_rule", 1) > -50
    assert worst_forbidden_db(filtered, "paper_rule", 1) < worst_forbidden_db(plain, "paper_rule", 1) - 30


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
