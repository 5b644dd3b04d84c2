"""Kinematics against the paper's section 6 and docs/model.md, 'Gear set'."""

from __future__ import annotations

import pytest

from planetfmu.dynamics.kinematics import kinematics


def test_paper_frequencies(paper_gearset):
    kin = kinematics(paper_gearset)
    # Paper, section 6: f_s = 36.39 Hz, r = 0.2955, f_c = 10.75 Hz, GMF = 1000 Hz.
    assert kin.sun_frequency_hz == pytest.approx(36.39, abs=5e-3)
    assert kin.ratio == pytest.approx(0.2955, abs=5e-5)
    assert kin.carrier_frequency_hz == pytest.approx(10.75, abs=5e-3)
    # docs/model.md, 'Gear set': 999.99 Hz and planet-pass 43.01 Hz.
    assert kin.mesh_frequency_hz == pytest.approx(999.99, abs=5e-3)
    assert kin.planet_pass_frequency_hz == pytest.approx(43.01, abs=5e-3)


def test_mesh_frequency_identity(paper_gearset):
    # With a fixed ring, Zr*f_c = Zs*(f_s - f_c).
    kin = kinematics(paper_gearset)
    g = paper_gearset.geometry
    assert g.ring_teeth * kin.carrier_frequency_hz == pytest.approx(
        g.sun_teeth * (kin.sun_frequency_hz - kin.carrier_frequency_hz), rel=1e-14
    )
