"""Gear set description: frozen SI dataclasses and their validation.

The defaults are the paper's Table 1 (Graja et al. 2019) wherever the paper
gives a value.  Quantities the paper does not state (mesh stiffness, inertias,
damping, contact ratio) have defaults chosen from gear engineering practice;
each is documented where it is defined and summarised in docs/model.md, 'Assumptions'.

All fields are SI: lengths in m, angles in rad, masses in kg, stiffness in N/m,
speeds in rad/s, torques in N*m.  The TOML file uses the units named in its
schema (pressure angle and sensor angle in degrees, input speed in rpm) and
:func:`planetfmu.config.load_config` converts them (:mod:`.schema`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

from ..errors import ConfigError
from .checks import RPM, Problem, number_problem
from .faults import ToothFault, fault_problems

__all__ = [
    "Geometry",
    "Body",
    "Mesh",
    "Damping",
    "Operation",
    "Sensor",
    "Errors",
    "GearSet",
    "WINDOWS",
    "FRAMES",
    "standard_contact_ratio",
]

WINDOWS = ("distance", "hann")
FRAMES = ("carrier", "fixed")  # what the transducer reads of each planet's vibration (Sensor.frame)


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

    def sun_torque_of_load(self, load_torque):
        """The sun torque (N*m) that balances the carrier's ``load_torque`` (N*m, a number or an array)
        with the ring fixed and no losses: load*Zs/(Zs + Zr)."""
        return load_torque * self.sun_teeth / (self.sun_teeth + self.ring_teeth)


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
        Parameters of the classic window (-), see :mod:`planetfmu.signals.sensor`.
    frame : {"carrier", "fixed"}
        "carrier" (the paper): the transducer reads each planet's vibration V_n
        as it is; "fixed": a transducer on the housing with a radial axis at
        ``angle`` reads V_n projected from planet n's ring-mesh line of action,
        which turns with the carrier (docs/model.md, 'Sensor').
    """

    ring_radius: float = 0.186
    carrier_radius: float = 0.132
    angle: float = math.pi / 2
    window: str = "distance"
    hann_alpha: float = 1.0
    hann_beta: float = 1.0
    frame: str = "carrier"


@dataclass(frozen=True)
class Errors:
    """Manufacturing errors that break the gear set's cyclic symmetry.

    docs/faults.md ('Manufacturing errors') gives the model of each; all zero
    (the default) is the healthy gear set bit for bit.

    Parameters
    ----------
    planet_position : tuple of float
        Angular position error of each planet (rad), N values or none:
        planet n sits at psi_n = 2*pi*(n-1)/N + planet_position[n-1] on the
        carrier.  The TOML file gives them in degrees (``planet_position_deg``).
        It moves the planet's mesh geometry and its mesh phasing
        (docs/faults.md, 'Manufacturing errors') and the transducer's view of it.
    sun_eccentricity : float
        Run-out of the sun (m), >= 0: the distance of its pitch circle's centre
        from its axis of rotation.  The offset turns with the sun, once per
        sun revolution relative to the carrier.
    sun_eccentricity_angle : float
        Direction of that offset at mesh phase 0 (rad; t = 0 unless the engine
        starts at another phase), in the carrier frame from
        planet 1's nominal direction towards planet 2's.  TOML: degrees
        (``sun_eccentricity_angle_deg``).
    carrier_eccentricity : float
        Run-out of the carrier (m), >= 0: the distance of the centre of its
        planet-pin circle from its axis of rotation.  The offset is fixed on
        the carrier, so a fixed transducer sees it once per carrier revolution.
    carrier_eccentricity_angle : float
        Direction of that offset on the carrier (rad), from planet 1's nominal
        direction towards planet 2's.  TOML: degrees.
    sun_planet_transmission_error, ring_planet_transmission_error : tuple of float
        Amplitude (m), >= 0, of the first mesh harmonic of the static
        transmission error of each planet's sun (ring) mesh, N values or none;
        the TOML file also takes one number for every planet.  The error is
        e = amplitude*sin(2*pi*local mesh phase), in phase with the mesh's own
        tooth engagement (docs/faults.md).
    """

    planet_position: tuple[float, ...] = ()
    sun_eccentricity: float = 0.0
    sun_eccentricity_angle: float = 0.0
    carrier_eccentricity: float = 0.0
    carrier_eccentricity_angle: float = 0.0
    sun_planet_transmission_error: tuple[float, ...] = ()
    ring_planet_transmission_error: tuple[float, ...] = ()

    @property
    def symmetric(self) -> bool:
        """True when the planets sit at their nominal angles (no position error, or all zero)."""
        return not any(self.planet_position)

    @property
    def displacement(self) -> bool:
        """True when an eccentricity or a transmission error excites the meshes (docs/faults.md)."""
        return bool(
            self.sun_eccentricity
            or self.carrier_eccentricity
            or any(self.sun_planet_transmission_error)
            or any(self.ring_planet_transmission_error)
        )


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
    ``faults`` lists local tooth faults (:class:`.faults.ToothFault`; none
    for a healthy gear set).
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
    faults: tuple[ToothFault, ...] = ()
    errors: Errors = field(default_factory=Errors)

    def __post_init__(self):
        problems = _problems(self)
        if problems:
            raise ConfigError(problems)

    # ----- derived quantities -------------------------------------------------
    def planet_angles(self) -> tuple[float, ...]:
        """Angle psi_n of each planet on the carrier (rad): equally spaced, plus its position error."""
        n = self.geometry.planets
        nominal = [2 * math.pi * k / n for k in range(n)]
        if self.errors.symmetric:
            return tuple(nominal)
        return tuple(angle + error for angle, error in zip(nominal, self.errors.planet_position))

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
    For Table 1: 1.669 and 1.905 (docs/model.md, 'Gear set').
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


def _problems(gs: GearSet) -> list[Problem]:
    problems: list[Problem] = []

    def check_number(name: str, value, **rule) -> bool:
        problem = number_problem(name, value, **rule)
        if problem:
            problems.append(problem)
        return problem is None

    def check_int(name: str, value, minimum: int) -> bool:
        if not isinstance(value, int) or isinstance(value, bool):
            problems.append(Problem(name, f"must be an integer, got {value!r}"))
            return False
        if value < minimum:
            problems.append(Problem(name, f"must be >= {minimum}, got {value}"))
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
    ok_counts = ok_teeth and g.ring_teeth == g.sun_teeth + 2 * g.planet_teeth
    if ok_teeth and not ok_counts:
        problems.append(Problem(
            "gearset.ring_teeth",
            f"must equal sun_teeth + 2*planet_teeth "
            f"({g.sun_teeth} + 2*{g.planet_teeth} = {g.sun_teeth + 2 * g.planet_teeth}), got {g.ring_teeth}",
        ))
    if ok_teeth and ok_planets and (g.sun_teeth + g.ring_teeth) % g.planets != 0:
        problems.append(Problem(
            "gearset.planets",
            f"must divide sun_teeth + ring_teeth for equally spaced planets to be assembled, "
            f"got ({g.sun_teeth} + {g.ring_teeth})/{g.planets}",
        ))
    ok_module = check_number("gearset.module", g.module, positive=True)
    ok_alpha = check_number("gearset.pressure_angle", g.pressure_angle)
    if ok_alpha and not 0 < g.pressure_angle < math.pi / 2:
        problems.append(Problem(
            "gearset.pressure_angle", f"must be between 0 and 90 deg, got {math.degrees(g.pressure_angle):g} deg"
        ))
        ok_alpha = False

    for name in ("sun", "planet", "ring", "carrier"):
        body: Body = getattr(gs, name)
        check_number(f"{name}.mass", body.mass, positive=True)
        if body.equivalent_mass is not None:
            check_number(f"{name}.equivalent_mass", body.equivalent_mass, positive=True)
        check_number(f"{name}.bearing_stiffness", body.bearing_stiffness, nonnegative=True)
        check_number(f"{name}.torsional_stiffness", body.torsional_stiffness, nonnegative=True)

    geometry_ok = ok_counts and ok_module and ok_alpha
    for name in ("sun_planet", "ring_planet"):
        mesh: Mesh = getattr(gs, name)
        ok_max = check_number(f"mesh.{name}.stiffness_max", mesh.stiffness_max, positive=True)
        ok_min = check_number(f"mesh.{name}.stiffness_min", mesh.stiffness_min, positive=True)
        if ok_max and ok_min and mesh.stiffness_min > mesh.stiffness_max:
            problems.append(Problem(
                f"mesh.{name}.stiffness_min",
                f"must be <= stiffness_max, got {mesh.stiffness_min:g} > {mesh.stiffness_max:g}",
            ))
        if mesh.contact_ratio is not None:
            if check_number(f"mesh.{name}.contact_ratio", mesh.contact_ratio):
                _check_contact_ratio(problems, f"mesh.{name}.contact_ratio", mesh.contact_ratio, "")
        elif geometry_ok:
            eps = standard_contact_ratio(g, internal=(name == "ring_planet"))
            _check_contact_ratio(problems, f"mesh.{name}.contact_ratio", eps, " (from standard teeth)")

    d = gs.damping
    check_number("damping.mass_coefficient", d.mass_coefficient, nonnegative=True)
    check_number("damping.stiffness_coefficient", d.stiffness_coefficient, nonnegative=True)

    op = gs.operation
    if check_number("operation.input_speed_rpm", op.input_speed) and op.input_speed < 0:
        problems.append(Problem(
            "operation.input_speed_rpm",
            f"must be >= 0 (the mesh phasing assumes forward rotation), got {op.input_speed / RPM:g} rpm",
        ))
    check_number("operation.input_torque", op.input_torque)

    s = gs.sensor
    ok_rr = check_number("sensor.ring_radius", s.ring_radius, positive=True)
    ok_rc = check_number("sensor.carrier_radius", s.carrier_radius, positive=True)
    if ok_rr and ok_rc and s.ring_radius <= s.carrier_radius:
        problems.append(Problem(
            "sensor.ring_radius",
            f"must be > carrier_radius (the transducer sits outside the planet centres), "
            f"got {s.ring_radius:g} <= {s.carrier_radius:g}",
        ))
    check_number("sensor.angle", s.angle)
    if s.window not in WINDOWS:
        problems.append(Problem("sensor.window", f"must be one of {', '.join(WINDOWS)}, got {s.window!r}"))
    check_number("sensor.hann_alpha", s.hann_alpha, nonnegative=True)
    # beta > 1 would make the window negative where the planet is farthest.
    check_number("sensor.hann_beta", s.hann_beta, nonnegative=True, maximum=1.0)
    if s.frame not in FRAMES:
        problems.append(Problem("sensor.frame", f"must be one of {', '.join(FRAMES)}, got {s.frame!r}"))
    problems.extend(fault_problems(gs.faults, g))
    errors = gs.errors.planet_position
    if not isinstance(errors, tuple):
        problems.append(Problem("errors.planet_position_deg", f"must be a list of N angles, got {errors!r}"))
    elif errors:
        if ok_planets and len(errors) != g.planets:
            problems.append(Problem(
                "errors.planet_position_deg", f"must give one angle per planet ({g.planets}), got {len(errors)}"))
        for k, value in enumerate(errors, start=1):
            problem = number_problem(f"errors.planet_position_deg[{k}]", value)
            if problem:
                problems.append(problem)
            elif ok_planets and not abs(value) < math.pi / g.planets:
                problems.append(Problem(
                    f"errors.planet_position_deg[{k}]",
                    f"must be smaller than half the planet spacing ({180 / g.planets:g} deg), got {math.degrees(value):g} deg"))
    problems.extend(_displacement_error_problems(gs.errors, g.planets if ok_planets else None))
    return problems


def _displacement_error_problems(errors: Errors, planets: int | None) -> list[Problem]:
    """The rules the eccentricities and transmission errors of ``errors`` break (``planets``: N, if valid)."""
    problems = []
    for name in ("sun_eccentricity", "carrier_eccentricity"):
        problem = number_problem(f"errors.{name}", getattr(errors, name), nonnegative=True)
        if problem:
            problems.append(problem)
        problem = number_problem(f"errors.{name}_angle_deg", getattr(errors, f"{name}_angle"))
        if problem:
            problems.append(problem)
    for name in ("sun_planet_transmission_error", "ring_planet_transmission_error"):
        values = getattr(errors, name)
        if not isinstance(values, tuple):
            problems.append(Problem(f"errors.{name}", f"must be a tuple of N amplitudes (m; the TOML file also takes one number), got {values!r}"))
            continue
        if values and planets is not None and len(values) != planets:
            problems.append(Problem(f"errors.{name}", f"must give one amplitude per planet ({planets}), got {len(values)}"))
        for k, value in enumerate(values, start=1):
            problem = number_problem(f"errors.{name}[{k}]", value, nonnegative=True)
            if problem:
                problems.append(problem)
    return problems


def _check_contact_ratio(problems: list[Problem], name: str, value: float, origin: str) -> None:
    if value < 1:
        problems.append(Problem(name, f"must be >= 1 (continuous contact), got {value:.4g}{origin}"))
    elif value >= 2:
        problems.append(Problem(
            name, f"must be < 2 (the square-wave model alternates one and two pairs), got {value:.4g}{origin}"
        ))
