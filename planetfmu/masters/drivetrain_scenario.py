"""The drivetrain system: its five FMUs, their wiring, and the run from rest through a load step.

A motor drives the gearbox's sun; the gearbox's carrier drives a load
through a compliant shaft; the sensor listens to the gearbox's frames
(docs/drivetrain.md, "The system").  This module states the system in plain
data, shared by both masters (:mod:`.drivetrain_fmpy`, :mod:`.drivetrain_libcosim`)
and the SSP and OSP files (:mod:`planetfmu.fmi.drivetrain_files`):

- :data:`INSTANCES` and :data:`MODELS`: instance names and FMU model names;
- :func:`flange_connections`: the mechanical wiring, (source instance,
  output, target instance, input), and :data:`PORT_CONNECTIONS`, the same
  as OSP port pairs;
- :func:`vibration_connections`: the gearbox frames into the sensor;
- :class:`DrivetrainScenario`: the master's two inputs over time (the motor's
  speed command, a ramp from rest, and a step of the load's external torque),
  the step, the frame size and the duration.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, fields

from ..config import GearSet
from ..dynamics.flanges import load_torque_of
from ..dynamics.kinematics import carrier_speed
from ..errors import InputError
from ..fmi.variables import frame_connections

__all__ = [
    "INSTANCES",
    "MODELS",
    "PORT_CONNECTIONS",
    "MASTER_INPUTS",
    "flange_connections",
    "vibration_connections",
    "DrivetrainScenario",
]

INSTANCES = ("motor", "gearbox", "shaft", "load", "sensor")
MODELS = {"motor": "Motor", "gearbox": "PlanetaryGearbox", "shaft": "Shaft", "load": "Load", "sensor": "RingSensor"}
# (instance, port, instance, port): the OSP angular mechanical ports connected (docs/drivetrain.md)
PORT_CONNECTIONS = (
    ("motor", "shaft_flange", "gearbox", "sun_flange"),
    ("gearbox", "carrier_flange", "shaft", "flange_a"),
    ("shaft", "flange_b", "load", "flange"),
)
# What the master sets at every communication point: (instance, input)
MASTER_INPUTS = (("motor", "speed_command"), ("load", "external_torque"))


def flange_connections() -> list[tuple[str, str, str, str]]:
    """The mechanical wiring: (source instance, output, target instance, input).

    The Shaft's one ``torque`` feeds both its flanges' partners (the
    gearbox's carrier and the load): an output may feed any number of inputs.
    """
    return [
        ("motor", "speed", "gearbox", "input_speed"),
        ("gearbox", "sun_torque", "motor", "load_torque"),
        ("gearbox", "carrier_speed", "shaft", "speed_a"),
        ("load", "speed", "shaft", "speed_b"),
        ("shaft", "torque", "gearbox", "load_torque"),
        ("shaft", "torque", "load", "shaft_torque"),
    ]


def vibration_connections(coupling: str, planets: int, frame_size: int) -> list[tuple[str, str, str, str]]:
    """The gearbox's frames into the sensor, as in the two-FMU chain (:func:`planetfmu.fmi.variables.frame_connections`)."""
    return [("gearbox", source, "sensor", target) for source, target in frame_connections(coupling, planets, frame_size)]


@dataclass(frozen=True)
class DrivetrainScenario:
    """A drivetrain run: from rest to speed, then a step of the load.

    The motor's speed command ramps linearly from 0 to ``target_speed`` over
    ``ramp_time`` and stays there; at ``load_step_time`` the load's resisting
    torque steps up by ``load_step`` times the gear set's nominal load
    (the carrier torque of ``[operation] input_torque``, 507.7 N*m for
    Table 1).  Both are sampled at the communication points m*``step`` and
    held over the step.

    Parameters
    ----------
    duration : float
        Simulated time (s), > 0; a whole number of steps.
    step : float
        Communication step H (s), > 0, a whole number of nanoseconds (libcosim).
    frame_size : int
        Vibration samples per step K (-), >= 1: the record's rate is K/H.
    target_speed : float or None
        Sun speed commanded after the ramp (rad/s), >= 0; None: the gear set's.
    ramp_time : float
        Duration of the command's ramp from rest (s), > 0.
    load_step_time : float
        When the load's external torque steps (s), >= 0; past ``duration``: never.
    load_step : float
        Its size, a fraction of the nominal load torque (-), finite.
    steady_window : float or None
        The last stretch of the run the summary averages (s), > 0 and <=
        duration; None: the last second, or the whole run if it is shorter.
    antialias : bool
        Anti-aliased acquisition of the vibration (the gearbox FMU's parameter).
    coupling : str
        How the sensor is wired ("paper" or "per-planet").
    """

    duration: float = 6.0
    step: float = 1e-3
    frame_size: int = 50
    target_speed: float | None = None
    ramp_time: float = 2.0
    load_step_time: float = 4.0
    load_step: float = 0.2
    steady_window: float | None = None
    antialias: bool = True
    coupling: str = "paper"

    def __post_init__(self):
        problems = []

        def number(name, value, rule, ok):
            if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value) or not ok(value):
                problems.append(f"{name} must be {rule}, got {value!r}")
                return False
            return True

        duration_ok = number("duration", self.duration, "a finite number > 0 (s)", lambda v: v > 0)
        if number("step", self.step, "a finite number > 0 (s)", lambda v: v > 0):
            if abs(self.step * 1e9 - round(self.step * 1e9)) > 1e-6 * self.step * 1e9:
                problems.append(f"step must be a whole number of nanoseconds (libcosim's clock), got {self.step!r} s")
            if duration_ok and abs(self.duration / self.step - round(self.duration / self.step)) > 1e-9 * self.duration / self.step:
                problems.append(f"duration must be a whole number of steps of {self.step!r} s, got {self.duration!r} s")
        frame_ok = not isinstance(self.frame_size, bool) and isinstance(self.frame_size, int) and self.frame_size >= 1
        if not frame_ok:
            problems.append(f"frame_size must be an integer >= 1 (samples per step), got {self.frame_size!r}")
        if not isinstance(self.antialias, bool):
            problems.append(f"antialias must be True or False, got {self.antialias!r}")
        if self.target_speed is not None:
            number("target_speed", self.target_speed, "a finite number >= 0 (rad/s)", lambda v: v >= 0)
        number("ramp_time", self.ramp_time, "a finite number > 0 (s)", lambda v: v > 0)
        number("load_step_time", self.load_step_time, "a finite number >= 0 (s)", lambda v: v >= 0)
        number("load_step", self.load_step, "a finite number (a fraction of the nominal load)", lambda v: True)
        if self.steady_window is not None and number(
            "steady_window", self.steady_window, "a finite number > 0 (s)", lambda v: v > 0
        ):
            if duration_ok and self.steady_window > self.duration:
                problems.append(f"steady_window must be <= duration ({self.duration!r} s), got {self.steady_window!r} s")
        if frame_ok and self.frame_size == 1 and self.antialias:
            problems.append(
                "frame_size 1 with antialias: the K = 1 gearbox delays carrier_speed with its acquisition, which "
                "a drive train must not read; use frames (frame_size >= 2) or antialias off"
            )
        if self.coupling not in ("paper", "per-planet"):
            problems.append(f"coupling must be 'paper' or 'per-planet', got {self.coupling!r}")
        if problems:
            raise InputError("drivetrain scenario: " + "; ".join(problems))

    @classmethod
    def with_options(cls, **options) -> "DrivetrainScenario":
        """A scenario from keyword options, None meaning the default; unknown names are refused."""
        known = {f.name for f in fields(cls)}
        unknown = sorted(set(options) - known)
        if unknown:
            raise InputError(f"unknown drivetrain scenario option(s) {', '.join(unknown)} (known: {', '.join(sorted(known))})")
        return cls(**{name: value for name, value in options.items() if value is not None})

    @property
    def window(self) -> float:
        """The steady window the summary averages (s): ``steady_window``, by default min(1 s, duration)."""
        return min(1.0, self.duration) if self.steady_window is None else float(self.steady_window)

    @property
    def steps(self) -> int:
        """Communication steps in the run (-)."""
        return int(round(self.duration / self.step))

    def sun_speed(self, gearset: GearSet) -> float:
        """The commanded sun speed after the ramp (rad/s)."""
        return gearset.operation.input_speed if self.target_speed is None else float(self.target_speed)

    def nominal_load(self, gearset: GearSet) -> float:
        """The gear set's nominal load torque on the carrier (N*m)."""
        return load_torque_of(gearset, gearset.operation.input_torque)

    def fan_coefficient(self, gearset: GearSet) -> float:
        """c of the load's fan law c*w^2 that takes the nominal load at the target speed (N*m*s^2/rad^2)."""
        w_c = carrier_speed(gearset, self.sun_speed(gearset))
        return self.nominal_load(gearset) / w_c**2 if w_c > 0 else 0.0

    def time(self, m: int) -> float:
        """The communication point m*H (s)."""
        return m * self.step

    def speed_command(self, gearset: GearSet, m: int) -> float:
        """The motor's speed command over step m (rad/s)."""
        return self.sun_speed(gearset) * min(self.time(m) / self.ramp_time, 1.0)

    def load_step_torque(self, gearset: GearSet, m: int) -> float:
        """The resisting torque the load step adds over step m (N*m): ``load_step`` times the nominal load, or 0."""
        return self.load_step * self.nominal_load(gearset) if self.time(m) >= self.load_step_time else 0.0

    def external_torque(self, gearset: GearSet, m: int) -> float:
        """The Load FMU's ``external_torque`` over step m (N*m): a driving torque, so the step's negative."""
        return -self.load_step_torque(gearset, m)

    def master_inputs(self, gearset: GearSet, m: int) -> list[float]:
        """The values of :data:`MASTER_INPUTS` over step m."""
        return [self.speed_command(gearset, m), self.external_torque(gearset, m)]
