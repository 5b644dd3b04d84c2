"""Shared fixtures and reference gear sets."""

from __future__ import annotations

import math

import pytest

from planetfmu.config import Body, GearSet, Geometry, Mesh


def lin_parker_gearset(planets: int) -> GearSet:
    """Lin & Parker's (1999, J. Vib. Acoust. 121:316-321) example system, their Table 1.

    Masses sun 0.40, ring 2.35, carrier 5.43, planet 0.66 kg; I/r^2 sun 0.39,
    ring 3.00, carrier 6.29, planet 0.61 kg; k_sp = k_rp = 5e8 N/m; all
    bearings 1e8 N/m; ring torsional 1e9 N/m, sun and carrier 0; pressure
    angle 24.6 deg (values as collected in docs/model.md, 'Dynamics').  Tooth
    counts do not enter the modes; they are chosen so the set can be assembled.
    """
    teeth = {3: (30, 30, 90), 4: (32, 30, 92), 5: (35, 30, 95)}[planets]
    constant = Mesh(stiffness_max=5e8, stiffness_min=5e8, contact_ratio=1.5)
    return GearSet(
        geometry=Geometry(
            planets=planets,
            sun_teeth=teeth[0],
            planet_teeth=teeth[1],
            ring_teeth=teeth[2],
            pressure_angle=math.radians(24.6),
        ),
        sun=Body(mass=0.40, equivalent_mass=0.39),
        ring=Body(mass=2.35, equivalent_mass=3.00, torsional_stiffness=1e9),
        carrier=Body(mass=5.43, equivalent_mass=6.29),
        planet=Body(mass=0.66, equivalent_mass=0.61),
        sun_planet=constant,
        ring_planet=constant,
    )


@pytest.fixture(scope="session")
def paper_gearset() -> GearSet:
    """The paper's Table 1 with the documented default assumptions."""
    return GearSet()
