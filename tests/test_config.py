"""Gear set description: Table 1 defaults, TOML schema and validation."""

from __future__ import annotations

import math
import textwrap

import pytest

from planetfmu.config import GearSet, gearset_from_dict, gearset_to_dict, load_config
from planetfmu.errors import ConfigError


def test_defaults_are_table_1(paper_gearset):
    # Graja et al., Table 1.
    g = paper_gearset.geometry
    assert (g.planets, g.sun_teeth, g.planet_teeth, g.ring_teeth) == (4, 39, 27, 93)
    assert g.module == 2e-3
    assert math.degrees(g.pressure_angle) == pytest.approx(20.0)
    assert (paper_gearset.sun.mass, paper_gearset.planet.mass) == (2.3, 0.885)
    assert (paper_gearset.ring.mass, paper_gearset.carrier.mass) == (2.94, 15.0)
    for body in ("sun", "planet", "ring", "carrier"):
        assert getattr(paper_gearset, body).bearing_stiffness == 1e8
    assert paper_gearset.ring.torsional_stiffness == 1e15
    assert paper_gearset.sun.torsional_stiffness == 0 and paper_gearset.carrier.torsional_stiffness == 0
    assert paper_gearset.operation.input_torque == 150.0
    assert paper_gearset.operation.input_speed * 60 / (2 * math.pi) == pytest.approx(2183.6)
    # Paper's eq. (2) radii and the sin() transducer position.
    assert (paper_gearset.sensor.ring_radius, paper_gearset.sensor.carrier_radius) == (0.186, 0.132)
    assert paper_gearset.sensor.angle == pytest.approx(math.pi / 2)


def test_standard_contact_ratios(paper_gearset):
    # docs/model.md, 'Gear set': standard full-depth teeth give about 1.669 and 1.905.
    assert paper_gearset.contact_ratio("sun_planet") == pytest.approx(1.669, abs=5e-4)
    assert paper_gearset.contact_ratio("ring_planet") == pytest.approx(1.905, abs=5e-4)


def test_geometric_radii(paper_gearset):
    # docs/model.md, 'Gear set': pitch radii 39/27/93 mm, centre distance 66 mm.
    g = paper_gearset.geometry
    assert (g.sun_pitch_radius, g.planet_pitch_radius, g.ring_pitch_radius) == pytest.approx((0.039, 0.027, 0.093))
    assert g.carrier_radius == pytest.approx(0.066)
    assert g.base_radius(g.sun_pitch_radius) == pytest.approx(0.03665, abs=1e-5)


def test_toml_every_section(tmp_path):
    path = tmp_path / "gear.toml"
    path.write_text(
        textwrap.dedent(
            """
            [gearset]
            planets = 3
            sun_teeth = 30
            planet_teeth = 30
            ring_teeth = 90
            module = 0.003
            pressure_angle = 22.5
            [sun]
            mass = 1.5
            equivalent_mass = 0.8
            bearing_stiffness = 2e8
            torsional_stiffness = 0
            [planet]
            mass = 0.5
            [ring]
            torsional_stiffness = 1e12
            [carrier]
            mass = 10
            [mesh.sun_planet]
            stiffness_max = 6e8
            stiffness_min = 3e8
            contact_ratio = 1.6
            [mesh.ring_planet]
            stiffness_max = 7e8
            [damping]
            mass_coefficient = 1.0
            stiffness_coefficient = 2e-6
            [operation]
            input_speed_rpm = 1500
            input_torque = 80
            [sensor]
            ring_radius = 0.2
            carrier_radius = 0.1
            angle = 45
            window = "hann"
            hann_alpha = 0.9
            hann_beta = 0.5
            """
        )
    )
    gs = load_config(path)
    assert gs.geometry.planets == 3 and gs.geometry.module == 0.003
    assert gs.geometry.pressure_angle == pytest.approx(math.radians(22.5))
    assert gs.equivalent_mass("sun") == 0.8
    assert gs.contact_ratio("sun_planet") == 1.6
    assert gs.ring_planet.stiffness_max == 7e8 and gs.ring_planet.stiffness_min == 2.8e8
    assert gs.operation.input_speed == pytest.approx(1500 * 2 * math.pi / 60)
    assert gs.sensor.angle == pytest.approx(math.pi / 4)
    assert gs.sensor.window == "hann"


def test_round_trip_through_schema_dict(paper_gearset):
    again = gearset_from_dict(gearset_to_dict(paper_gearset))
    for section, values in gearset_to_dict(again).items():
        for key, value in values.items():
            expected = gearset_to_dict(paper_gearset)[section][key]
            assert value == (pytest.approx(expected) if isinstance(value, float) else expected), (section, key)


@pytest.mark.parametrize(
    "data, fragment",
    [
        ({"gearset": {"ring_teeth": 95}}, "ring_teeth must equal sun_teeth + 2*planet_teeth"),
        ({"gearset": {"planets": 5}}, "gearset.planets must divide sun_teeth + ring_teeth for equally spaced planets"),
        ({"gearset": {"planets": 0}}, "gearset.planets must be >= 1"),
        ({"sun": {"mass": 0}}, "sun.mass must be > 0"),
        ({"planet": {"mass": -1.0}}, "planet.mass must be > 0"),
        ({"mesh": {"ring_planet": {"stiffness_max": 0}}}, "mesh.ring_planet.stiffness_max must be > 0"),
        ({"mesh": {"sun_planet": {"stiffness_min": 9e8}}}, "stiffness_min must be <= stiffness_max"),
        ({"mesh": {"sun_planet": {"contact_ratio": 0.9}}}, "contact_ratio must be >= 1"),
        ({"mesh": {"sun_planet": {"contact_ratio": 2.2}}}, "contact_ratio must be < 2"),
        ({"sensor": {"carrier_radius": 0.186}}, "ring_radius must be > carrier_radius"),
        ({"carrier": {"mass": float("nan")}}, "carrier.mass must be a finite number"),
        ({"ring": {"torsional_stiffness": float("inf")}}, "ring.torsional_stiffness must be a finite number"),
        ({"operation": {"input_speed_rpm": -10}}, "input_speed_rpm must be >= 0"),
        ({"sensor": {"window": "hamming"}}, "sensor.window must be one of"),
        # beta > 1 would make the hann window alpha*(1 - beta*(1 - cos)/2) negative where the planet is farthest.
        ({"sensor": {"window": "hann", "hann_beta": 1.5}}, "sensor.hann_beta must be <= 1, got 1.5"),
        ({"gearset": {"sun_teeth": 39.5}}, "gearset.sun_teeth must be an integer"),
        ({"damping": {"mass_coefficient": "x"}}, "damping.mass_coefficient must be a number"),
        ({"gearset": {"teeth": 3}}, "unknown key 'teeth' in [gearset]"),
        ({"gear": {}}, "unknown section [gear]"),
        ({"mesh": {"planet_planet": {}}}, "unknown section [mesh.planet_planet]"),
    ],
)
def test_each_rule_names_the_parameter(data, fragment):
    with pytest.raises(ConfigError) as info:
        gearset_from_dict(data)
    assert fragment in str(info.value)


def test_one_error_lists_every_problem():
    with pytest.raises(ConfigError) as info:
        gearset_from_dict(
            {
                "gearset": {"ring_teeth": 90, "typo": 1},
                "sun": {"mass": -1},
                "sensor": {"carrier_radius": 0.3},
                "mesh": {"sun_planet": {"stiffness_min": 1e9}},
            }
        )
    problems = info.value.problems
    assert len(problems) == 6
    assert isinstance(info.value, ValueError)
    assert str(info.value).startswith("6 problems:")


def test_direct_construction_validates_too():
    from planetfmu.config import Geometry

    with pytest.raises(ConfigError, match="ring_teeth"):
        GearSet(geometry=Geometry(ring_teeth=94))


def test_unreadable_and_invalid_toml(tmp_path):
    with pytest.raises(ConfigError, match="cannot read config file"):
        load_config(tmp_path / "missing.toml")
    bad = tmp_path / "bad.toml"
    bad.write_text("[gearset\nplanets = 4\n")
    with pytest.raises(ConfigError, match="not valid TOML"):
        load_config(bad)
