"""FMI variable lists of the two FMUs, and parameters back to a gear set.

This module describes the FMUs' interfaces in plain data, so the pythonfmu
slaves in ``fmu_src/`` stay short and planetfmu itself never imports
pythonfmu: :func:`register` receives the pythonfmu module from the slave.

Gearbox parameters are named after the TOML schema: ``[gearset]`` keys as they
are, other sections prefixed with the section name (``sun_mass``,
``mesh_sun_planet_stiffness_max``, ``damping_stiffness_coefficient``, ...).
All are SI (angles in rad); ``[operation]`` gives the start values of the
inputs ``input_speed`` (rad/s) and ``input_torque`` (N*m); ``[sensor]``
belongs to the RingSensor FMU.  The number of planets is fixed when an FMU is
built (it sets the variable list).
"""

from __future__ import annotations

import json
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from ..config import Body, Damping, GearSet, Geometry, Mesh, Problem, Sensor, gearset_from_dict, gearset_to_dict
from ..dynamics.engine import output_names
from ..errors import ConfigError

__all__ = [
    "VariableSpec",
    "CONFIG_FILE",
    "gearbox_variables",
    "sensor_variables",
    "gearset_from_parameters",
    "sensor_from_parameters",
    "gearset_from_resources",
    "register",
    "GEARBOX_OUTPUTS",
    "WINDOW_CODES",
]

CONFIG_FILE = "planetfmu_config.json"  # in the FMU's resources: the build-time config
WINDOW_CODES = {"distance": 0, "hann": 1}


@dataclass(frozen=True)
class VariableSpec:
    """One FMI scalar variable.

    Attributes
    ----------
    name : str
    type : {"Real", "Integer", "Boolean"}
    causality : {"parameter", "input", "output", "local"}
    variability : {"constant", "fixed", "tunable", "discrete", "continuous"}
    start : float, int or bool
    description : str
        With the unit in brackets.
    initial : str or None
        FMI ``initial`` attribute ("exact") where one is needed.
    """

    name: str
    type: str
    causality: str
    variability: str
    start: Any
    description: str
    initial: str | None = None


_BODY_FIELDS = {
    "mass": ("kg", "mass"),
    "equivalent_mass": ("kg", "I/r^2 in u = r*theta coordinates"),
    "bearing_stiffness": ("N/m", "radial bearing stiffness"),
    "torsional_stiffness": ("N/m", "torsional support stiffness on u = r*theta"),
}
_MESH_FIELDS = {
    "stiffness_max": ("N/m", "mesh stiffness with two tooth pairs in contact"),
    "stiffness_min": ("N/m", "mesh stiffness with one tooth pair in contact"),
    "contact_ratio": ("-", "transverse contact ratio"),
}
_DAMPING_FIELDS = {
    "mass_coefficient": ("1/s", "Rayleigh coefficient a of C = a*M + b*K_mean"),
    "stiffness_coefficient": ("s", "Rayleigh coefficient b of C = a*M + b*K_mean"),
}


def _real(name, start, unit, text, causality="parameter", variability="fixed", initial=None) -> VariableSpec:
    return VariableSpec(name, "Real", causality, variability, float(start), f"{text} [{unit}]", initial)


def _gearbox_parameters(gearset: GearSet) -> list[VariableSpec]:
    g = gearset.geometry
    specs = [
        VariableSpec("planets", "Integer", "local", "constant", g.planets, "number of planets, fixed at build [-]"),
        VariableSpec("sun_teeth", "Integer", "parameter", "fixed", g.sun_teeth, "sun tooth count Zs [-]"),
        VariableSpec("planet_teeth", "Integer", "parameter", "fixed", g.planet_teeth, "planet tooth count Zp [-]"),
        VariableSpec("ring_teeth", "Integer", "parameter", "fixed", g.ring_teeth, "ring tooth count Zr [-]"),
        _real("module", g.module, "m", "module"),
        _real("pressure_angle", g.pressure_angle, "rad", "pressure angle"),
    ]
    for body in ("sun", "planet", "ring", "carrier"):
        spec: Body = getattr(gearset, body)
        for field, (unit, text) in _BODY_FIELDS.items():
            value = gearset.equivalent_mass(body) if field == "equivalent_mass" else getattr(spec, field)
            where = "carrier-planet bearing stiffness" if (body, field) == ("planet", "bearing_stiffness") else text
            specs.append(_real(f"{body}_{field}", value, unit, f"{body}: {where}"))
    for mesh in ("sun_planet", "ring_planet"):
        spec: Mesh = getattr(gearset, mesh)
        for field, (unit, text) in _MESH_FIELDS.items():
            value = gearset.contact_ratio(mesh) if field == "contact_ratio" else getattr(spec, field)
            specs.append(_real(f"mesh_{mesh}_{field}", value, unit, f"{mesh.replace('_', '-')} {text}"))
    for field, (unit, text) in _DAMPING_FIELDS.items():
        specs.append(_real(f"damping_{field}", getattr(gearset.damping, field), unit, text))
    return specs


GEARBOX_OUTPUTS = ("carrier_angle", "carrier_speed", "mesh_frequency")


def gearbox_variables(gearset: GearSet) -> list[VariableSpec]:
    """Variables of the PlanetaryGearbox FMU, start values from ``gearset``."""
    op = gearset.operation
    specs = _gearbox_parameters(gearset)
    specs.append(
        VariableSpec(
            "antialias",
            "Boolean",
            "parameter",
            "fixed",
            False,
            "acquire outputs like a DAQ (anti-aliased, delayed by acquisition_delay_steps) instead of point values [-]",
        )
    )
    specs.append(
        VariableSpec(
            "acquisition_delay_steps",
            "Integer",
            "output",
            "discrete",
            0,
            "communication steps by which the outputs lag with antialias on, else 0 [-]",
            "exact",
        )
    )
    specs += [
        _real("input_speed", op.input_speed, "rad/s", "sun (input) speed", "input", "continuous"),
        _real("input_torque", op.input_torque, "N*m", "torque on the sun, balanced by the carrier", "input", "continuous"),
    ]
    n = gearset.geometry.planets
    texts = {
        "carrier_angle": ("rad", "carrier angle in the fixed frame, unwrapped"),
        "carrier_speed": ("rad/s", "carrier speed"),
        "mesh_frequency": ("Hz", "gear mesh frequency"),
        "ring_acc_x": ("m/s2", "ring acceleration along x, carrier frame"),
        "ring_acc_y": ("m/s2", "ring acceleration along y, carrier frame"),
    }
    for i in range(1, n + 1):
        texts[f"v_{i}"] = ("m/s2", f"planet {i} contribution: dynamic ring-mesh force / ring mass")
        texts[f"sun_mesh_force_{i}"] = ("N", f"sun-planet {i} mesh force")
        texts[f"ring_mesh_force_{i}"] = ("N", f"ring-planet {i} mesh force")
    for name in GEARBOX_OUTPUTS + tuple(output_names(n)):
        unit, text = texts[name]
        specs.append(_real(name, 0.0, unit, text, "output", "continuous", "exact"))
    return specs


def sensor_variables(gearset: GearSet) -> list[VariableSpec]:
    """Variables of the RingSensor FMU, start values from ``gearset``."""
    s = gearset.sensor
    n = gearset.geometry.planets
    specs = [
        VariableSpec("planets", "Integer", "local", "constant", n, "number of planets, fixed at build [-]"),
        _real("ring_radius", s.ring_radius, "m", "R_r of the paper's eq. (1)-(3)"),
        _real("carrier_radius", s.carrier_radius, "m", "R_c of the paper's eq. (1)-(3)"),
        _real("sensor_angle", s.angle, "rad", "transducer position in the fixed frame (the paper: pi/2)"),
        VariableSpec(
            "window", "Integer", "parameter", "fixed", WINDOW_CODES[s.window],
            "modulation window: 0 distance (the paper's eq. 2), 1 hann (its Fig. 6) [-]",
        ),
        _real("hann_alpha", s.hann_alpha, "-", "hann window value at closest approach"),
        _real("hann_beta", s.hann_beta, "-", "hann window depth: alpha*(1 - beta) at the farthest position"),
        _real("carrier_angle", 0.0, "rad", "carrier angle in the fixed frame", "input", "continuous"),
    ]
    specs += [
        _real(f"v_{i}", 0.0, "m/s2", f"carrier-frame vibration V_{i} modulated by planet {i}'s window", "input", "continuous")
        for i in range(1, n + 1)
    ]
    specs.append(_real("signal", 0.0, "m/s2", "transducer acceleration, eq. (3) scaled by (R_r - R_c)", "output", "continuous", "exact"))
    specs += [
        _real(f"mf_{i}", 0.0, "1/m", f"modulation function of planet {i}", "output", "continuous", "exact")
        for i in range(1, n + 1)
    ]
    return specs


def fmu_name(field: str | None) -> str | None:
    """The FMU variable that carries the TOML-schema field ``field`` (e.g. "sun.mass" -> "sun_mass").

    The naming rule of this module: ``[gearset]`` keys as they are, the
    ``[sensor]`` keys as they are (but ``angle`` is ``sensor_angle``), the
    operating point as the gearbox inputs, every other section as a prefix.
    """
    if field is None:
        return None
    section, _, key = field.rpartition(".")
    if section == "gearset":
        return key
    if section == "sensor":
        return "sensor_angle" if key == "angle" else key
    if section == "operation":
        return {"input_speed_rpm": "input_speed"}.get(key, key)
    return f"{section.replace('.', '_')}_{key}"


def _validated(build):
    try:
        return build()
    except ConfigError as error:
        raise ConfigError([p.renamed(fmu_name) if isinstance(p, Problem) else p for p in error.problems]) from None


def gearset_from_parameters(values: Mapping[str, Any], base: GearSet) -> GearSet:
    """The gear set described by gearbox parameter ``values`` (SI), sensor and operation from ``base``.

    Raises
    ------
    ConfigError
        Listing every rule the values break.
    """
    geometry = Geometry(
        planets=base.geometry.planets,
        sun_teeth=int(values["sun_teeth"]),
        planet_teeth=int(values["planet_teeth"]),
        ring_teeth=int(values["ring_teeth"]),
        module=float(values["module"]),
        pressure_angle=float(values["pressure_angle"]),
    )
    bodies = {
        body: Body(**{field: float(values[f"{body}_{field}"]) for field in _BODY_FIELDS})
        for body in ("sun", "planet", "ring", "carrier")
    }
    meshes = {
        mesh: Mesh(**{field: float(values[f"mesh_{mesh}_{field}"]) for field in _MESH_FIELDS})
        for mesh in ("sun_planet", "ring_planet")
    }
    damping = Damping(**{field: float(values[f"damping_{field}"]) for field in _DAMPING_FIELDS})
    return _validated(
        lambda: GearSet(geometry=geometry, damping=damping, operation=base.operation, sensor=base.sensor, **bodies, **meshes)
    )


def sensor_from_parameters(values: Mapping[str, Any]) -> Sensor:
    """The transducer described by RingSensor parameter ``values`` (SI).

    Raises
    ------
    ConfigError
        If the radii or window break a rule (checked as part of a gear set).
    """
    codes = {code: name for name, code in WINDOW_CODES.items()}
    window = codes.get(int(values["window"]), f"code {values['window']}")
    sensor = Sensor(
        ring_radius=float(values["ring_radius"]),
        carrier_radius=float(values["carrier_radius"]),
        angle=float(values["sensor_angle"]),
        window=window,
        hann_alpha=float(values["hann_alpha"]),
        hann_beta=float(values["hann_beta"]),
    )
    _validated(lambda: GearSet(sensor=sensor))  # validates the sensor's rules
    return sensor


def gearset_from_resources(resources: str | Path | None) -> GearSet:
    """The build-time gear set stored in an FMU's resources (Table 1 if absent)."""
    if resources is None:
        return GearSet()
    path = Path(resources) / CONFIG_FILE
    if not path.exists():
        return GearSet()
    return gearset_from_dict(json.loads(path.read_text(encoding="utf-8")))


def config_json(gearset: GearSet) -> str:
    """The gear set as the JSON an FMU's resources carry."""
    return json.dumps(gearset_to_dict(gearset), indent=1, sort_keys=True)


def register(slave, specs: list[VariableSpec], pythonfmu) -> None:
    """Set each variable's start value on ``slave`` and register it with pythonfmu.

    ``pythonfmu`` is the imported pythonfmu package of the calling slave.
    """
    kinds = {"Real": pythonfmu.Real, "Integer": pythonfmu.Integer, "Boolean": pythonfmu.Boolean}
    for spec in specs:
        setattr(slave, spec.name, spec.start)
        options = dict(
            causality=getattr(pythonfmu.Fmi2Causality, spec.causality),
            variability=getattr(pythonfmu.Fmi2Variability, spec.variability),
            description=spec.description,
        )
        if spec.initial is not None:
            options["initial"] = getattr(pythonfmu.Fmi2Initial, spec.initial)
        slave.register_variable(kinds[spec.type](spec.name, **options))


def parameter_values(slave, specs: list[VariableSpec]) -> dict[str, Any]:
    """Current values of the parameters of ``specs`` on ``slave``."""
    return {spec.name: getattr(slave, spec.name) for spec in specs if spec.causality == "parameter"}

