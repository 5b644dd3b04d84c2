"""FMI variable lists of the drivetrain FMUs (Motor, Shaft, Load), and parameters back to components.

As :mod:`.variables` does for the gearbox and sensor: each FMU's interface
is plain data (:class:`~.variables.VariableSpec`), which the slaves in
``fmu_src/`` register and the build completes modelDescription.xml from
(units, bounds, default experiment, initial unknowns).  Parameters are named
as the library's arguments (SI; docs/drivetrain.md, 'FMU variables'), so a
library error names the FMU variable as it is.  Outputs are
``initial="calculated"``: fmi2ExitInitializationMode computes them from the
parameters and the inputs' values.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

from ..drivetrain import LOAD_DEFAULTS, MOTOR_DEFAULTS, SHAFT_DEFAULTS, TORQUE_LAWS, Load, Motor, Shaft
from ..drivetrain.load import PAPER_SUN_SPEED
from .variables import FmuDeclarations, VariableSpec, _integer, _real

__all__ = [
    "DRIVETRAIN_FMUS", "TABLE_POINTS", "motor_variables", "shaft_variables", "load_variables",
    "drivetrain_declarations", "component_from_parameters", "drivetrain_variables",
]

DRIVETRAIN_FMUS = ("Motor", "Shaft", "Load")
TABLE_POINTS = 4  # entries of the Load FMU's torque table (table_time_k, table_torque_k)
_POSITIVE = dict(min=0.0, min_exclusive=True)
_NONNEGATIVE = dict(min=0.0)
# The run the FMUs describe by default: a run-up from rest at the 1 ms coupling step (docs/drivetrain.md).
_EXPERIMENT = {"startTime": 0.0, "stopTime": 5.0, "stepSize": 1e-3}
_CAPABILITIES = dict(canHandleVariableCommunicationStepSize=True, canGetAndSetFMUstate=True, canSerializeFMUstate=True)


def _output(name, unit, text, **extra) -> VariableSpec:
    return _real(name, 0.0, unit, text, "output", "continuous", "calculated", **extra)


def motor_variables() -> list[VariableSpec]:
    """Variables of the Motor FMU (start values the library's defaults)."""
    d = MOTOR_DEFAULTS
    return [
        _real("rotor_inertia", d["rotor_inertia"], "kg.m2", "rotor inertia J_m", **_POSITIVE),
        _real("speed_gain", d["speed_gain"], "N.m.s/rad", "PI speed controller: proportional gain kp", **_NONNEGATIVE),
        _real("integral_gain", d["integral_gain"], "N.m/rad", "PI speed controller: integral gain ki", **_POSITIVE),
        _real("torque_limit", d["torque_limit"], "N.m", "symmetric limit of the electromagnetic torque", **_POSITIVE),
        _real("initial_speed", d["initial_speed"], "rad/s", "rotor speed at the start", display_unit="rpm"),
        _real("speed_command", PAPER_SUN_SPEED, "rad/s", "speed set point, held over each step", "input", "continuous",
              display_unit="rpm"),
        _real("load_torque", 0.0, "N.m", "torque the driven machine takes from the shaft (the gearbox's sun_torque), "
              "held over each step", "input", "continuous"),
        _output("speed", "rad/s", "rotor speed at the end of the step", display_unit="rpm"),
        _output("angle", "rad", "rotor angle from the start, at the end of the step"),
        _output("torque", "N.m", "electromagnetic torque at the end of the step"),
    ]


def shaft_variables() -> list[VariableSpec]:
    """Variables of the Shaft FMU (start values the library's defaults)."""
    d = SHAFT_DEFAULTS
    return [
        _real("stiffness", d["stiffness"], "N.m/rad", "torsional stiffness k", **_NONNEGATIVE),
        _real("damping", d["damping"], "N.m.s/rad", "torsional damping d", **_NONNEGATIVE),
        _real("initial_twist", d["initial_twist"], "rad", "twist angle_a - angle_b at the start"),
        _real("speed_a", 0.0, "rad/s", "speed of flange a (driving side: the gearbox carrier), held over each step",
              "input", "continuous"),
        _real("speed_b", 0.0, "rad/s", "speed of flange b (driven side: the load), held over each step",
              "input", "continuous"),
        _output("torque", "N.m", "k*twist + d*(speed_a - speed_b) at the end of the step, > 0 when power flows a -> b"),
    ]


def load_variables() -> list[VariableSpec]:
    """Variables of the Load FMU (start values the library's defaults; a table of :data:`TABLE_POINTS` entries)."""
    d = LOAD_DEFAULTS
    specs = [
        _real("inertia", d["inertia"], "kg.m2", "load inertia J_L", **_POSITIVE),
        _integer("torque_law", d["torque_law"], "resisting torque: 0 constant, 1 table, 2 fan c*w*|w|",
                 min=min(TORQUE_LAWS.values()), max=max(TORQUE_LAWS.values())),
        _real("constant_torque", d["constant_torque"], "N.m", "torque of the constant law"),
        _real("fan_coefficient", d["fan_coefficient"], "N.m.s2/rad2", "c of the fan law", **_NONNEGATIVE),
    ]
    times, torques = d["table_times"], d["table_torques"]
    for k in range(1, TABLE_POINTS + 1):
        specs.append(_real(f"table_time_{k}", times[k - 1], "s",
                           f"table law: instant {k} (s, >= table_time_{k - 1})" if k > 1 else "table law: instant 1"))
    for k in range(1, TABLE_POINTS + 1):
        specs.append(_real(f"table_torque_{k}", torques[k - 1], "N.m", f"table law: the torque from table_time_{k} on"))
    specs += [
        _real("initial_speed", d["initial_speed"], "rad/s", "load speed at the start", display_unit="rpm"),
        _real("shaft_torque", 0.0, "N.m", "driving torque from the shaft, held over each step", "input", "continuous"),
        _real("external_torque", 0.0, "N.m", "further driving torque, held over each step", "input", "continuous"),
        _output("speed", "rad/s", "load speed at the end of the step", display_unit="rpm"),
        _output("angle", "rad", "load angle from the start, at the end of the step"),
        _output("load_torque", "N.m", "resisting torque at the end of the step, > 0 when the load absorbs power"),
    ]
    return specs


_VARIABLES = {"Motor": motor_variables, "Shaft": shaft_variables, "Load": load_variables}


def drivetrain_variables(name: str) -> list[VariableSpec]:
    """Variables of the drivetrain FMU ``name`` ("Motor", "Shaft" or "Load")."""
    return _VARIABLES[name]()


def drivetrain_declarations(name: str) -> FmuDeclarations:
    """What modelDescription.xml of the drivetrain FMU ``name`` declares beyond pythonfmu's."""
    return FmuDeclarations(drivetrain_variables(name), dict(_CAPABILITIES), dict(_EXPERIMENT))


def component_from_parameters(name: str, values: Mapping[str, Any], start_time: float = 0.0):
    """The library component of FMU ``name`` built from its parameter ``values`` (SI), starting at ``start_time`` (s).

    Raises
    ------
    ConfigError
        Listing every parameter that breaks its rule, named as the FMU's variables.
    """
    v = dict(values)
    if name == "Load":
        times = [v.pop(f"table_time_{k}") for k in range(1, TABLE_POINTS + 1)]
        torques = [v.pop(f"table_torque_{k}") for k in range(1, TABLE_POINTS + 1)]
        return Load(**v, table_times=times, table_torques=torques, start_time=start_time)
    return {"Motor": Motor, "Shaft": Shaft}[name](**v, start_time=start_time)
