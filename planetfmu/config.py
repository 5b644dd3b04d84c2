"""Gear set description: frozen SI dataclasses, TOML loading and validation.

The defaults are the paper's Table 1 (Graja et al. 2019) wherever the paper
gives a value.  Quantities the paper does not state (mesh stiffness, inertias,
damping, contact ratio) have defaults chosen from gear engineering practice;
each is documented where it is defined and summarised in the README.

All fields are SI: lengths in m, angles in rad, masses in kg, stiffness in N/m,
speeds in rad/s, torques in N*m.  The TOML file uses the units named in its
schema (pressure angle and sensor angle in degrees, input speed in rpm) and
:func:`load_config` converts them.
"""

from __future__ import annotations

import dataclasses
import math
import tomllib
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from .errors import ConfigError

__all__ = [
    "Geometry",
    "Body",
    "Mesh",
    "Damping",
    "Operation",
    "Sensor",
    "GearSet",
    "load_config",
    "gearset_from_dict",
    "gearset_to_dict",
    "WINDOWS",
]

WINDOWS = ("distance", "hann")
_DEG = math.pi / 180  # rad per degree
_RPM = 2 * math.pi / 60  # rad/s per rpm


@dataclass(frozen=True)
class Geometry:
    """Tooth counts and tooth form of a single-stage planetary gear set.

    Parameters
    ----------
    planets : int
        Number of equally spaced planets N (-).
    sun_teeth, planet_teeth, ring_teeth : int
        Tooth counts Zs, Zp, Zr (-).
    module : float
        Normal module m (m).  Table 1: 2 mm.
    pressure_angle : float
        Pressure angle alpha (rad), the same for both meshes.  Table 1: 20 deg.
    """

    planets: int = 4
    sun_teeth: int = 39
    planet_teeth: int = 27
    ring_teeth: int = 93
    module: float = 2e-3
    pressure_angle: float = math.radians(20.0)

    @property
    def sun_pitch_radius(self) -> float:
        """Pitch radius of the sun, Zs*m/2 (m)."""
        return self.sun_teeth * self.module / 2

    @property
    def planet_pitch_radius(self) -> float:
        """Pitch radius of a planet, Zp*m/2 (m)."""
        return self.planet_teeth * self.module / 2

    @property
    def ring_pitch_radius(self) -> float:
        """Pitch radius of the ring, Zr*m/2 (m)."""
        return self.ring_teeth * self.module / 2

    @property
    def carrier_radius(self) -> float:
        """Centre distance sun-planet, the radius of the planet centres (m)."""
        return self.sun_pitch_radius + self.planet_pitch_radius

    def base_radius(self, pitch_radius: float) -> float:
        """Base circle radius r*cos(alpha) of a gear of the given pitch radius (m)."""
        return pitch_radius * math.cos(self.pressure_angle)


@dataclass(frozen=True)
class Body:
    """Inertia and supports of one body (sun, one planet, ring or carrier).

    Parameters
    ----------
    mass : float
        Mass (kg).
    equivalent_mass : float or None
        I/r^2 (kg) in Lin & Parker's coordinates u = r*theta, r being the base
        radius for gears and the planet-centre radius for the carrier.  None
        derives it from the body shape stated in :meth:`GearSet.equivalent_mass`.
    bearing_stiffness : float
        Radial bearing stiffness, equal in x and y (N/m).  For the planet this
        is the carrier-planet bearing.
    torsional_stiffness : float
        Torsional support stiffness on u (N/m in u coordinates).
    """

    mass: float
    equivalent_mass: float | None = None
    bearing_stiffness: float = 1e8
    torsional_stiffness: float = 0.0


@dataclass(frozen=True)
class Mesh:
    """Square-wave mesh stiffness of one mesh type (sun-planet or ring-planet).

    The stiffness is ``stiffness_max`` while two tooth pairs are in contact,
    a fraction ``contact_ratio - 1`` of each mesh period, and
    ``stiffness_min`` while one pair is.

    Parameters
    ----------
    stiffness_max : float
        Stiffness with two pairs in contact (N/m).
    stiffness_min : float
        Stiffness with one pair in contact (N/m).
    contact_ratio : float or None
        Transverse contact ratio (-), at least 1 and below 2.  None computes
        it from standard full-depth teeth (addendum = module, no profile shift).

    Notes
    -----
    Default stiffness (assumption, not in the paper): ISO 6336-1's single
    tooth-pair stiffness c' = 14 N/(mm*um) over an assumed face width of
    20 mm gives 2.8e8 N/m for one pair; two pairs give twice that, 5.6e8 N/m.
    The resulting mean, 4.7e8 N/m for the sun-planet mesh, is within 15 % of
    ISO's mesh stiffness c_gamma*b = 4.2e8 N/m and of Lin & Parker's 5e8 N/m.
    """

    stiffness_max: float = 5.6e8
    stiffness_min: float = 2.8e8
    contact_ratio: float | None = None


@dataclass(frozen=True)
class Damping:
    """Rayleigh damping C = a*M + b*K_mean.

    Parameters
    ----------
    mass_coefficient : float
        a (1/s).
    stiffness_coefficient : float
        b (s).

    Notes
    -----
    Default (assumption, not in the paper): a = 0 and b = 5e-6 s, which gives
    a modal damping ratio b*omega/2 of 3 % at 2 kHz (the paper's second mesh
    harmonic), 0.8 % at the lowest elastic mode (500 Hz) and about 10 % near
    6-7 kHz, the range commonly assumed for gear meshes (1-10 %).
    """

    mass_coefficient: float = 0.0
    stiffness_coefficient: float = 5e-6


@dataclass(frozen=True)
class Operation:
    """Operating point: sun (input) speed and torque; the ring is fixed.

    Parameters
    ----------
    input_speed : float
        Sun speed (rad/s).  Table 1: 2183.6 rpm.
    input_torque : float
        Torque on the sun (N*m), balanced by the carrier.  Table 1: 150 N*m.
    """

    input_speed: float = 2183.6 * 2 * math.pi / 60
    input_torque: float = 150.0


@dataclass(frozen=True)
class Sensor:
    """Ring-mounted transducer and the modulation window.

    Parameters
    ----------
    ring_radius : float
        R_r of eq. (1)-(3) (m).  Default 0.186, the paper's value.
    carrier_radius : float
        R_c of eq. (1)-(3) (m).  Default 0.132, the paper's value.
    angle : float
        Transducer position in the fixed frame (rad).  The paper's sin() puts
        it at pi/2.
    window : {"distance", "hann"}
        "distance" is the paper's eq. (2); "hann" the classic window of the
        paper's Fig. 6.
    hann_alpha, hann_beta : float
        Parameters of the classic window (-), see :mod:`planetfmu.sensor`.
    """

    ring_radius: float = 0.186
    carrier_radius: float = 0.132
    angle: float = math.pi / 2
    window: str = "distance"
    hann_alpha: float = 1.0
    hann_beta: float = 1.0


def _table1_sun() -> Body:
    return Body(mass=2.3)


def _table1_planet() -> Body:
    return Body(mass=0.885)


def _table1_ring() -> Body:
    return Body(mass=2.94, torsional_stiffness=1e15)


def _table1_carrier() -> Body:
    return Body(mass=15.0)


@dataclass(frozen=True)
class GearSet:
    """A complete, validated description of a planetary gear set and its run.

    Construction validates every field and raises one :class:`ConfigError`
    listing every problem.  Use :func:`dataclasses.replace` to derive variants.
    """

    geometry: Geometry = field(default_factory=Geometry)
    sun: Body = field(default_factory=_table1_sun)
    planet: Body = field(default_factory=_table1_planet)
    ring: Body = field(default_factory=_table1_ring)
    carrier: Body = field(default_factory=_table1_carrier)
    sun_planet: Mesh = field(default_factory=Mesh)
    ring_planet: Mesh = field(default_factory=Mesh)
    damping: Damping = field(default_factory=Damping)
    operation: Operation = field(default_factory=Operation)
    sensor: Sensor = field(default_factory=Sensor)

    def __post_init__(self):
        problems = _problems(self)
        if problems:
            raise ConfigError(problems)

    # ----- derived quantities -------------------------------------------------
    def contact_ratio(self, mesh: str) -> float:
        """Contact ratio of ``mesh`` ("sun_planet" or "ring_planet") (-)."""
        given = getattr(self, mesh).contact_ratio
        if given is not None:
            return float(given)
        return standard_contact_ratio(self.geometry, internal=(mesh == "ring_planet"))

    def equivalent_mass(self, body: str) -> float:
        """I/r^2 of ``body`` (kg) in u = r*theta coordinates.

        Default shapes (assumption, the paper gives masses only): sun and
        planets are solid discs of their pitch radius, I = m*r_p^2/2; the ring
        is a thin rim at its pitch radius, I = m*r_p^2; these are referred to
        the base radius r_b = r_p*cos(alpha).  The carrier is a solid disc
        whose radius is the planet-centre radius, I = m*r_c^2/2, referred to r_c.
        """
        spec: Body = getattr(self, body)
        if spec.equivalent_mass is not None:
            return float(spec.equivalent_mass)
        cos2 = math.cos(self.geometry.pressure_angle) ** 2
        if body in ("sun", "planet"):
            return spec.mass / (2 * cos2)
        if body == "ring":
            return spec.mass / cos2
        if body == "carrier":
            return spec.mass / 2
        raise ValueError(f"unknown body {body!r}")


def standard_contact_ratio(geometry: Geometry, *, internal: bool) -> float:
    """Transverse contact ratio of standard full-depth spur teeth (-).

    Addendum = module, no profile shift.  External sun-planet mesh:
    eps = (sqrt(ra_s^2-rb_s^2) + sqrt(ra_p^2-rb_p^2) - a sin(alpha)) / p_b;
    internal ring-planet mesh: eps = (sqrt(ra_p^2-rb_p^2) - sqrt(ra_r^2-rb_r^2)
    + a sin(alpha)) / p_b, with the ring's tip circle inside its pitch circle.
    For Table 1: 1.669 and 1.905 (REFERENCE.md section 1).
    """
    g = geometry
    alpha = g.pressure_angle
    pitch_base = math.pi * g.module * math.cos(alpha)
    a = g.carrier_radius

    def path(pitch_radius: float, addendum: float) -> float:
        tip = pitch_radius + addendum
        base = pitch_radius * math.cos(alpha)
        return math.sqrt(max(tip**2 - base**2, 0.0))

    planet = path(g.planet_pitch_radius, g.module)
    if internal:
        ring = path(g.ring_pitch_radius, -g.module)
        length = planet - ring + a * math.sin(alpha)
    else:
        sun = path(g.sun_pitch_radius, g.module)
        length = sun + planet - a * math.sin(alpha)
    return length / pitch_base


# ----- validation ---------------------------------------------------------------


def _is_finite_number(value: Any) -> bool:
    return isinstance(value, (int, float)) and not isinstance(value, bool) and math.isfinite(value)


def _problems(gs: GearSet) -> list[str]:
    problems: list[str] = []

    def check_number(name: str, value: Any, *, positive: bool = False, nonnegative: bool = False):
        if not _is_finite_number(value):
            problems.append(f"{name} must be a finite number, got {value!r}")
            return False
        if positive and not value > 0:
            problems.append(f"{name} must be > 0, got {value!r}")
            return False
        if nonnegative and not value >= 0:
            problems.append(f"{name} must be >= 0, got {value!r}")
            return False
        return True

    def check_int(name: str, value: Any, minimum: int) -> bool:
        if not isinstance(value, int) or isinstance(value, bool):
            problems.append(f"{name} must be an integer, got {value!r}")
            return False
        if value < minimum:
            problems.append(f"{name} must be >= {minimum}, got {value}")
            return False
        return True

    g = gs.geometry
    ok_planets = check_int("gearset.planets", g.planets, 1)
    ok_teeth = all(
        [
            check_int("gearset.sun_teeth", g.sun_teeth, 1),
            check_int("gearset.planet_teeth", g.planet_teeth, 1),
            check_int("gearset.ring_teeth", g.ring_teeth, 1),
        ]
    )
    if ok_teeth and g.ring_teeth != g.sun_teeth + 2 * g.planet_teeth:
        problems.append(
            f"gearset.ring_teeth must equal sun_teeth + 2*planet_teeth "
            f"({g.sun_teeth} + 2*{g.planet_teeth} = {g.sun_teeth + 2 * g.planet_teeth}), got {g.ring_teeth}"
        )
    if ok_teeth and ok_planets and (g.sun_teeth + g.ring_teeth) % g.planets != 0:
        problems.append(
            f"(sun_teeth + ring_teeth)/planets must be an integer for equally spaced planets "
            f"to be assembled, got ({g.sun_teeth} + {g.ring_teeth})/{g.planets}"
        )
    ok_module = check_number("gearset.module", g.module, positive=True)
    ok_alpha = check_number("gearset.pressure_angle", g.pressure_angle)
    if ok_alpha and not 0 < g.pressure_angle < math.pi / 2:
        problems.append(
            f"gearset.pressure_angle must be between 0 and 90 deg, got {math.degrees(g.pressure_angle):g} deg"
        )
        ok_alpha = False

    for name in ("sun", "planet", "ring", "carrier"):
        body: Body = getattr(gs, name)
        check_number(f"{name}.mass", body.mass, positive=True)
        if body.equivalent_mass is not None:
            check_number(f"{name}.equivalent_mass", body.equivalent_mass, positive=True)
        check_number(f"{name}.bearing_stiffness", body.bearing_stiffness, nonnegative=True)
        check_number(f"{name}.torsional_stiffness", body.torsional_stiffness, nonnegative=True)

    geometry_ok = ok_teeth and ok_module and ok_alpha and not any("ring_teeth must equal" in p for p in problems)
    for name in ("sun_planet", "ring_planet"):
        mesh: Mesh = getattr(gs, name)
        ok_max = check_number(f"mesh.{name}.stiffness_max", mesh.stiffness_max, positive=True)
        ok_min = check_number(f"mesh.{name}.stiffness_min", mesh.stiffness_min, positive=True)
        if ok_max and ok_min and mesh.stiffness_min > mesh.stiffness_max:
            problems.append(
                f"mesh.{name}.stiffness_min must be <= stiffness_max, "
                f"got {mesh.stiffness_min:g} > {mesh.stiffness_max:g}"
            )
        if mesh.contact_ratio is not None:
            if check_number(f"mesh.{name}.contact_ratio", mesh.contact_ratio):
                _check_contact_ratio(problems, f"mesh.{name}.contact_ratio", mesh.contact_ratio)
        elif geometry_ok:
            eps = standard_contact_ratio(g, internal=(name == "ring_planet"))
            _check_contact_ratio(problems, f"mesh.{name}.contact_ratio (from standard teeth)", eps)

    d = gs.damping
    check_number("damping.mass_coefficient", d.mass_coefficient, nonnegative=True)
    check_number("damping.stiffness_coefficient", d.stiffness_coefficient, nonnegative=True)

    op = gs.operation
    if check_number("operation.input_speed_rpm", op.input_speed) and op.input_speed < 0:
        problems.append(
            "operation.input_speed_rpm must be >= 0 (the mesh phasing assumes forward rotation), "
            f"got {op.input_speed / _RPM:g} rpm"
        )
    check_number("operation.input_torque", op.input_torque)

    s = gs.sensor
    ok_rr = check_number("sensor.ring_radius", s.ring_radius, positive=True)
    ok_rc = check_number("sensor.carrier_radius", s.carrier_radius, positive=True)
    if ok_rr and ok_rc and s.ring_radius <= s.carrier_radius:
        problems.append(
            f"sensor.ring_radius must be > carrier_radius (the transducer sits outside the planet "
            f"centres), got {s.ring_radius:g} <= {s.carrier_radius:g}"
        )
    check_number("sensor.angle", s.angle)
    if s.window not in WINDOWS:
        problems.append(f"sensor.window must be one of {', '.join(WINDOWS)}, got {s.window!r}")
    check_number("sensor.hann_alpha", s.hann_alpha, nonnegative=True)
    check_number("sensor.hann_beta", s.hann_beta, nonnegative=True)
    return problems


def _check_contact_ratio(problems: list[str], name: str, value: float) -> None:
    if value < 1:
        problems.append(f"{name} must be >= 1 (continuous contact), got {value:.4g}")
    elif value >= 2:
        problems.append(
            f"{name} must be < 2 (the square-wave model alternates one and two pairs), got {value:.4g}"
        )


# ----- TOML mapping ---------------------------------------------------------------

# section -> {toml key: (dataclass field, factor from TOML unit to SI)}
_BODY_KEYS = {
    "mass": ("mass", 1.0),
    "equivalent_mass": ("equivalent_mass", 1.0),
    "bearing_stiffness": ("bearing_stiffness", 1.0),
    "torsional_stiffness": ("torsional_stiffness", 1.0),
}
_MESH_KEYS = {
    "stiffness_max": ("stiffness_max", 1.0),
    "stiffness_min": ("stiffness_min", 1.0),
    "contact_ratio": ("contact_ratio", 1.0),
}
SCHEMA: dict[str, tuple[str, dict[str, tuple[str, float]]]] = {
    "gearset": (
        "geometry",
        {
            "planets": ("planets", 1),
            "sun_teeth": ("sun_teeth", 1),
            "planet_teeth": ("planet_teeth", 1),
            "ring_teeth": ("ring_teeth", 1),
            "module": ("module", 1.0),
            "pressure_angle": ("pressure_angle", _DEG),
        },
    ),
    "sun": ("sun", _BODY_KEYS),
    "planet": ("planet", _BODY_KEYS),
    "ring": ("ring", _BODY_KEYS),
    "carrier": ("carrier", _BODY_KEYS),
    "mesh.sun_planet": ("sun_planet", _MESH_KEYS),
    "mesh.ring_planet": ("ring_planet", _MESH_KEYS),
    "damping": (
        "damping",
        {
            "mass_coefficient": ("mass_coefficient", 1.0),
            "stiffness_coefficient": ("stiffness_coefficient", 1.0),
        },
    ),
    "operation": (
        "operation",
        {"input_speed_rpm": ("input_speed", _RPM), "input_torque": ("input_torque", 1.0)},
    ),
    "sensor": (
        "sensor",
        {
            "ring_radius": ("ring_radius", 1.0),
            "carrier_radius": ("carrier_radius", 1.0),
            "angle": ("angle", _DEG),
            "window": ("window", 1),
            "hann_alpha": ("hann_alpha", 1.0),
            "hann_beta": ("hann_beta", 1.0),
        },
    ),
}
_INTEGER_KEYS = {"planets", "sun_teeth", "planet_teeth", "ring_teeth"}


def _flatten_sections(data: dict[str, Any], problems: list[str]) -> dict[str, dict[str, Any]]:
    sections: dict[str, dict[str, Any]] = {}
    for key, value in data.items():
        if key == "mesh" and isinstance(value, dict):
            for sub, subvalue in value.items():
                name = f"mesh.{sub}"
                if name not in SCHEMA:
                    problems.append(f"unknown section [{name}] (known: mesh.sun_planet, mesh.ring_planet)")
                elif not isinstance(subvalue, dict):
                    problems.append(f"[{name}] must be a table")
                else:
                    sections[name] = subvalue
        elif key not in SCHEMA:
            problems.append(f"unknown section [{key}] (known: {', '.join(SCHEMA)})")
        elif not isinstance(value, dict):
            problems.append(f"[{key}] must be a table")
        else:
            sections[key] = value
    return sections


def gearset_from_dict(data: dict[str, Any]) -> GearSet:
    """Build a :class:`GearSet` from a dict shaped like the TOML schema.

    Every key is optional; unknown sections or keys, wrong types and rule
    violations are all reported in one :class:`ConfigError`.
    """
    problems: list[str] = []
    sections = _flatten_sections(data, problems)
    defaults = GearSet()
    parts: dict[str, Any] = {}
    for section, (attr, keys) in SCHEMA.items():
        given = sections.get(section, {})
        changes: dict[str, Any] = {}
        for key, value in given.items():
            if key not in keys:
                problems.append(f"unknown key {key!r} in [{section}] (known: {', '.join(keys)})")
                continue
            field_name, factor = keys[key]
            if key in _INTEGER_KEYS:
                if not isinstance(value, int) or isinstance(value, bool):
                    problems.append(f"{section}.{key} must be an integer, got {value!r}")
                    continue
                changes[field_name] = value
            elif key == "window":
                changes[field_name] = value
            elif isinstance(value, (int, float)) and not isinstance(value, bool):
                changes[field_name] = float(value) * factor
            else:
                problems.append(f"{section}.{key} must be a number, got {value!r}")
        parts[attr] = dataclasses.replace(getattr(defaults, attr), **changes)
    try:
        gearset = GearSet(**parts)
    except ConfigError as error:
        problems.extend(error.problems)
    if problems:
        raise ConfigError(problems)
    return gearset


def load_config(path: str | Path | None = None) -> GearSet:
    """Load a gear set from a TOML file; None gives the paper's Table 1.

    Raises
    ------
    ConfigError
        If the file cannot be read or parsed, or breaks any rule (all
        problems are listed in one error).
    """
    if path is None:
        return GearSet()
    path = Path(path)
    try:
        text = path.read_text(encoding="utf-8")
    except OSError as error:
        raise ConfigError([f"cannot read config file {str(path)!r}: {error.strerror or error}"]) from None
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as error:
        raise ConfigError([f"config file {str(path)!r} is not valid TOML: {error}"]) from None
    return gearset_from_dict(data)


def gearset_to_dict(gs: GearSet) -> dict[str, dict[str, Any]]:
    """The TOML-schema dict of ``gs`` (inverse of :func:`gearset_from_dict`).

    Derived defaults (equivalent masses, contact ratios) are written out as
    the values actually used.
    """
    out: dict[str, dict[str, Any]] = {}
    for section, (attr, keys) in SCHEMA.items():
        part = getattr(gs, attr)
        values: dict[str, Any] = {}
        for key, (field_name, factor) in keys.items():
            value = getattr(part, field_name)
            if field_name == "equivalent_mass":
                value = gs.equivalent_mass(attr)
            elif field_name == "contact_ratio":
                value = gs.contact_ratio(attr)
            if key in _INTEGER_KEYS or key == "window":
                values[key] = value
            else:
                values[key] = float(value) / factor
        out[section] = values
    return out
