"""The FMI 3.0 interface of the two FMUs: the FMI 2 variable lists as FMI 3 variables, and pythonfmu3 glue.

The FMI 3 FMUs declare exactly what :mod:`.variables` lists for FMI 2 (names,
units, bounds, descriptions, start values), with three differences:

* a frame of K > 1 samples is one Float64 array of dimension K (``v_1`` with
  element k the sample k), not the K structured scalars ``v_1[k]`` of FMI 2;
* Real is Float64 and Integer is Int32;
* the independent variable ``time`` (s) comes first, as FMI 3 requires.

:func:`fmi3_variables` derives the FMI 3 list from the FMI 2 one, so there is
one list to maintain.  The physics (and importing this module) never imports
pythonfmu, pythonfmu3 or fmpy; this FMI plumbing imports pythonfmu3 lazily,
only when a slave in ``fmu_src/`` calls it: the slaves pass their pythonfmu3
to :func:`register`, and :func:`survive_hook_errors` imports its status enum.
The two carry the workarounds of pythonfmu3 0.3.4 that a slave needs
(docs/fmu.md, 'FMI 3.0'):

* its array setter calls ``np.reshape(..., newshape=...)``, which numpy 2.4
  rejects: every array variable gets its own getter and setter here;
* it never registers the independent variable ``time``: :func:`register` does;
* its C++ wrapper releases a slave whose hook raised twice, as pythonfmu 0.7
  does: :func:`survive_hook_errors` balances it (:mod:`.pythonfmu_guard`).
"""

from __future__ import annotations

from dataclasses import dataclass, replace

from ..config import GearSet
from .pythonfmu_guard import guard_hooks
from .variables import (
    FmuDeclarations, VariableSpec, _check_frame_size, declarations, gearbox_variables, sensor_variables,
)

__all__ = [
    "Fmi3Variable",
    "TIME",
    "FMI3_TYPES",
    "fmi3_variables",
    "fmi3_declarations",
    "fmi3_capabilities",
    "slave_variables",
    "register",
    "survive_hook_errors",
    "PYTHONFMU3_HOOKS",
]

# FMI 2 type -> FMI 3 type
FMI3_TYPES = {"Real": "Float64", "Integer": "Int32", "Boolean": "Boolean"}
# The independent variable FMI 3 requires (FMI 3.0, 2.4.7.4): no start value, no initial.
TIME = VariableSpec("time", "Real", "independent", "continuous", 0.0, "simulation time", unit="s")


@dataclass(frozen=True)
class Fmi3Variable:
    """One FMI 3 variable: a scalar, or an array of ``size`` elements.

    Attributes
    ----------
    spec : VariableSpec
        Name, causality, unit, bounds, description; for an array its start
        (every element's) and its bounds hold for each element.
    size : int or None
        K for a frame array (one ``<Dimension start="K"/>``), None for a scalar.
    """

    spec: VariableSpec
    size: int | None = None

    @property
    def name(self) -> str:
        return self.spec.name

    @property
    def type(self) -> str:
        """The FMI 3 type: Float64, Int32 or Boolean."""
        return FMI3_TYPES[self.spec.type]

    @property
    def start_values(self) -> list | None:
        """The start as the list of every element (an array) or None (a scalar)."""
        return None if self.size is None else [self.spec.start] * self.size


def fmi3_variables(specs: list[VariableSpec], frame_size: int = 1) -> list[Fmi3Variable]:
    """The FMI 3 variables of an FMU whose FMI 2 variables are ``specs`` (of frame size K).

    ``time`` first, then ``specs`` in their order, each frame ``name[1]`` ..
    ``name[K]`` of FMI 2 (consecutive, as :mod:`.variables` lists them) as
    one array ``name`` of dimension K.  The array's description is that of
    sample 1 with "sample 1 of K" replaced by "K samples per step".

    Raises
    ------
    ValueError
        If a frame's samples are not consecutive, not 1..K, or differ in
        anything but their description.
    """
    K = _check_frame_size(frame_size)
    variables = [Fmi3Variable(TIME)]
    i = 0
    while i < len(specs):
        spec = specs[i]
        base, bracket, index = spec.name.partition("[")
        if not bracket:
            variables.append(Fmi3Variable(spec))
            i += 1
            continue
        samples = specs[i:i + K]
        if [s.name for s in samples] != [f"{base}[{k}]" for k in range(1, K + 1)]:
            raise ValueError(f"frame {base!r}: expected samples {base}[1]..{base}[{K}] in a row")
        if len({replace(s, name=base, description="") for s in samples}) != 1:
            raise ValueError(f"frame {base!r}: its samples differ in more than their description")
        suffix = f", sample 1 of {K}"
        text = spec.description.removesuffix(suffix)
        description = f"{text}, {K} samples per step (element k: sample k)"
        variables.append(Fmi3Variable(replace(spec, name=base, description=description), K))
        i += K
    return variables


# FMI 3 spells the state capabilities with a capital S.
_CAPABILITY_NAMES = {
    "canGetAndSetFMUstate": "canGetAndSetFMUState",
    "canSerializeFMUstate": "canSerializeFMUState",
    "canHandleVariableCommunicationStepSize": "canHandleVariableCommunicationStepSize",
}


def fmi3_capabilities(capabilities: dict) -> dict:
    """FMI 2 CoSimulation flags under their FMI 3 names."""
    return {_CAPABILITY_NAMES[name]: value for name, value in capabilities.items()}


_VARIABLES = {"PlanetaryGearbox": gearbox_variables, "RingSensor": sensor_variables}


def fmi3_declarations(name: str, gearset: GearSet, frame_size: int = 1) -> FmuDeclarations | None:
    """:func:`.variables.declarations` of the FMI 3 FMU ``name``: its variables as :class:`Fmi3Variable`, FMI 3 flags."""
    declared = declarations(name, gearset, frame_size)
    if declared is None:
        return None
    return FmuDeclarations(
        fmi3_variables(declared.variables, frame_size), fmi3_capabilities(declared.capabilities),
        declared.default_experiment,
    )


def slave_variables(name: str, gearset: GearSet, frame_size: int) -> tuple[list[VariableSpec], list[Fmi3Variable]]:
    """The FMI 2 specs (for the parameters) and the FMI 3 variables of the FMU ``name``."""
    specs = _VARIABLES[name](gearset, frame_size)
    return specs, fmi3_variables(specs, frame_size)


def _array_accessors(slave, name: str, size: int):
    """Getter and setter of the array attribute ``name`` (a numpy array of ``size``) of ``slave``.

    pythonfmu3 0.3.4's own setter calls ``np.reshape(v, newshape=...)``,
    which numpy 2.4 no longer accepts (``fmi3SetFloat64`` and
    ``fmi3SetFMUState`` would fail fatally); its getter needs a numpy array.
    These take any sequence of ``size`` numbers and return a list.
    """
    import numpy as np

    attributes = slave.__dict__

    def getter():
        return attributes[name].tolist()

    def setter(values):
        array = np.array(values, dtype=float).reshape(-1)
        if array.size != size:
            raise ValueError(f"{name} holds {size} values, got {array.size}")
        attributes[name] = array

    return getter, setter


def register(slave, variables: list[Fmi3Variable], pythonfmu3) -> None:
    """Set each variable's start value on ``slave`` and register it with pythonfmu3 (``time`` included).

    ``pythonfmu3`` is the imported pythonfmu3 package of the calling slave.
    A scalar is a plain attribute; an array a numpy array of its K elements,
    with the accessors of :func:`_array_accessors`.  Units, bounds and the
    exact start values are the build's business (:mod:`.build_fmi3`).
    """
    import numpy as np

    enums = pythonfmu3.enums
    kinds = {"Float64": pythonfmu3.Float64, "Int32": pythonfmu3.Int32, "Boolean": pythonfmu3.Boolean}
    for variable in variables:
        spec = variable.spec
        options = dict(
            causality=getattr(enums.Fmi3Causality, spec.causality),
            variability=getattr(enums.Fmi3Variability, spec.variability),
            description=spec.description,
        )
        if spec.initial is not None:
            options["initial"] = getattr(enums.Fmi3Initial, spec.initial)
        if variable.size is None:
            setattr(slave, spec.name, spec.start)
        else:
            slave.__dict__[spec.name] = np.full(variable.size, spec.start, dtype=float)
            getter, setter = _array_accessors(slave, spec.name, variable.size)
            options.update(dimensions=[pythonfmu3.Dimension(start=str(variable.size))], getter=getter, setter=setter)
        slave.register_variable(kinds[variable.type](spec.name, **options))


# The Python methods pythonfmu3's C++ wrapper calls on a slave instance.  Like
# pythonfmu 0.7, its handle_py_exception releases the slave, its class and its
# log queue, and the instance's destructor releases them again.
PYTHONFMU3_HOOKS = (
    "enter_initialization_mode", "exit_initialization_mode", "do_step", "terminate", "set_time",
    "get_float64", "get_int32", "get_int64", "get_uint64", "get_boolean", "get_string",
    "set_float64", "set_int32", "set_int64", "set_uint64", "set_boolean", "set_string",
    "_get_fmu_state", "_set_fmu_state",
)


def survive_hook_errors(cls):
    """Class decorator for a pythonfmu3 slave: :func:`.pythonfmu_guard.survive_hook_errors` for pythonfmu3.

    The same balance of the wrapper's extra release when a hook raises, the
    same tolerant state deserialiser (the wrapper calls it on the class), and
    an unreadable state refused with a message by ``_set_fmu_state``
    (:func:`.pythonfmu_guard.guard_hooks`, with pythonfmu3's hooks and status).
    """
    from pythonfmu3.enums import Fmi3Status  # the slave imported pythonfmu3 already

    return guard_hooks(cls, PYTHONFMU3_HOOKS, Fmi3Status.error)
