"""Natural frequencies against Lin & Parker (1999), and mode structure."""

from __future__ import annotations

import pytest

from conftest import lin_parker_gearset
from planetfmu.dynamics.modes import Mode, natural_modes

# Lin & Parker 1999, J. Vib. Acoust. 121:316-321, natural frequencies (Hz) of
# their example system (docs/model.md, 'Dynamics').
LIN_PARKER = {
    3: {
        "rotational": [0, 1475.7, 1930.3, 2658.3, 7462.8, 11775.3],
        "translational": [743.2, 1102.4, 1896.0, 2276.4, 6986.3, 9647.9],
        "planet": [],
    },
    4: {
        "rotational": [0, 1536.6, 1970.6, 2625.7, 7773.6, 13071.1],
        "translational": [727.0, 1091.0, 1892.8, 2342.5, 7189.9, 10437.6],
        "planet": [1808.2, 5963.8, 6981.7],
    },
}
# Published values have 5 significant digits (0.05 Hz rounding, <= 7e-5 relative);
# the N = 4 inputs are rounded, up to about 0.04 % (docs/literature.md).
TOLERANCE = {3: 1e-4, 4: 4e-4}


@pytest.mark.parametrize("planets", [3, 4])
def test_lin_parker_published_frequencies(planets):
    modes = natural_modes(lin_parker_gearset(planets))
    for kind, published in LIN_PARKER[planets].items():
        computed = [m.frequency_hz for m in modes if m.type == kind]
        assert len(computed) == len(published), kind
        for value, reference in zip(computed, published):
            if reference == 0:
                assert value == 0
            else:
                assert value == pytest.approx(reference, rel=TOLERANCE[planets]), kind


@pytest.mark.parametrize("planets", [3, 4, 5])
def test_multiplicities(planets):
    # Lin & Parker: rotational single, translational pairs, planet modes N-3 fold.
    expected = {"rotational": 1, "translational": 2, "planet": planets - 3}
    modes = natural_modes(lin_parker_gearset(planets))
    for mode in modes:
        assert mode.multiplicity == expected[mode.type]
    assert sum(m.multiplicity for m in modes) == 3 * (planets + 3)


def test_speed_splits_pairs_continuously(paper_gearset):
    still = natural_modes(paper_gearset)
    slow = natural_modes(paper_gearset, carrier_speed=1e-3)
    pair = next(m for m in still if m.type == "translational")
    near = [m.frequency_hz for m in slow if abs(m.frequency_hz - pair.frequency_hz) < 1.0]
    assert len(near) == 2 and all(f == pytest.approx(pair.frequency_hz, rel=1e-6) for f in near)
    fast = natural_modes(paper_gearset, carrier_speed=67.56)
    split = sorted(m.frequency_hz for m in fast if abs(m.frequency_hz - pair.frequency_hz) < 50)
    assert len(split) == 2 and split[1] - split[0] > 1.0
    assert sum(m.multiplicity for m in fast) == 21


@pytest.mark.parametrize("planets, teeth", [(1, (39, 27, 93)), (2, (39, 27, 93))])
def test_one_or_two_planets_are_labelled_coupled(paper_gearset, planets, teeth):
    # Lin & Parker's mode types rest on the cyclic symmetry of N >= 3 planets;
    # with one or two planets rotation and translation of the central members
    # couple, so elastic modes are "coupled" (the rigid rotation stays rotational).
    import dataclasses

    from planetfmu.config import Geometry

    geometry = Geometry(planets=planets, sun_teeth=teeth[0], planet_teeth=teeth[1], ring_teeth=teeth[2])
    modes = natural_modes(dataclasses.replace(paper_gearset, geometry=geometry))
    assert modes[0] == Mode(0.0, "rotational", 1)
    assert {m.type for m in modes[1:]} == {"coupled"}
    assert sum(m.multiplicity for m in modes) == 3 * (planets + 3)


def test_very_stiff_ring_support_keeps_one_rigid_rotation(paper_gearset):
    # The rigid-body count comes from the structure, not from an eigenvalue
    # threshold relative to the 1e20 N/m support (which took 500 Hz modes for
    # free ones and called the rigid mode translational).
    import dataclasses

    stiff = dataclasses.replace(paper_gearset, ring=dataclasses.replace(paper_gearset.ring, torsional_stiffness=1e20))
    modes = natural_modes(stiff)
    assert modes[0] == Mode(0.0, "rotational", 1)
    assert modes[1].frequency_hz == pytest.approx(natural_modes(paper_gearset)[1].frequency_hz, rel=1e-3)
    moving = natural_modes(stiff, carrier_speed=67.56)
    assert moving[0].frequency_hz == 0.0 and moving[0].multiplicity == 1
    assert sum(m.multiplicity for m in moving) == 21
