"""OSP Interface Specification model descriptions: ``<model name>_OspModelDescription.xml`` beside each FMU.

An OspModelDescription declares variable groups over an FMU's variables; a
system structure can then connect two groups with one
``<VariableGroupConnection>`` instead of one ``<VariableConnection>`` per
variable.  The project's FMUs declare angular mechanical ports, each an
``<AngularMechanicalPort>`` of a ``<Torque>`` and an ``<AngularVelocity>``
group of one variable (docs/drivetrain.md, 'OSP ports'):

========================  =================  ==========================  ======================
FMU                       port               Torque                      AngularVelocity
========================  =================  ==========================  ======================
Motor                     shaft_flange       load_torque (in)            speed (out)
PlanetaryGearbox          sun_flange         sun_torque (out)            input_speed (in)
PlanetaryGearbox          carrier_flange     load_torque (in)            carrier_speed (out)
PlanetaryGearbox          housing            ring_torque (out), a ``<Torque>`` group alone
Shaft                     flange_a           torque (out)                speed_a (in)
Shaft                     flange_b           torque (out)                speed_b (in)
Load                      flange             shaft_torque (in)           speed (out)
========================  =================  ==========================  ======================

and ``<Generic>`` groups for the carrier-frame vibration the gearbox gives
and the RingSensor takes (``carrier_angle``, ``v_1..v_N``; the per-planet
coupling) and the sensor's outputs.

How libcosim (0.0.6 and its sources to date, ``src/cosim/osp_config_parser.cpp``)
uses them: it reads the file named after the FMU's ``modelName`` beside
the FMU (or beside the system structure); a ``<VariableGroupConnection>``
pairs the two groups' nested groups by position and, within a pair, the
variables by position, and connects each variable pair from the output to
the input.  It refuses groups of different sizes and (as for any
connection) a pair without exactly one output and one input of the same
type, but it does not compare the kinds (Torque, AngularVelocity) of the
paired groups: every port here lists Torque first, so that the pairing by
position is the physical one, and :func:`group_connections` checks the
kinds as well.  A Shaft's one ``torque`` is in both of its ports: an output
may feed any number of inputs, so no per-port copies are needed.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from xml.etree import ElementTree as ET

from ..errors import InputError
from .system_files import _pretty, osp_root
from .variables import UNITS, VariableSpec

__all__ = [
    "OSP_MD_NAMESPACE", "Port", "PORTS", "osp_file_name", "osp_model_description", "model_ports", "model_specs",
    "write_model_descriptions", "group_connections", "osp_group_structure",
]

OSP_MD_NAMESPACE = "https://open-simulation-platform.com/OspModelDescription/1.0.0"
_BASE_UNITS = ("kg", "m", "s", "A", "K", "mol", "cd", "rad")
# Top-level group elements in the order of the OSP-IS schema's VariableGroups sequence (those used here).
_GROUP_ORDER = ("Generic", "Torque", "AngularVelocity", "AngularMechanicalPort")
_QUANTITY_UNITS = {"Torque": "N.m", "AngularVelocity": "rad/s"}


@dataclass(frozen=True)
class Port:
    """One variable group of an OspModelDescription.

    Attributes
    ----------
    name : str
        The group's name (what a VariableGroupConnection names).
    kind : {"AngularMechanicalPort", "Torque", "AngularVelocity", "Generic"}
    torque : str or None
        The Torque variable of an AngularMechanicalPort or a Torque group.
    speed : str or None
        The AngularVelocity variable of an AngularMechanicalPort or an AngularVelocity group.
    variables : tuple of str
        The variables of a Generic group.
    """

    name: str
    kind: str
    torque: str | None = None
    speed: str | None = None
    variables: tuple[str, ...] = ()

    def quantities(self) -> list[tuple[str, str, str]]:
        """(nested group kind, nested group name, variable) in document order; a Generic group gives ('Generic', name, v)."""
        if self.kind == "AngularMechanicalPort":
            return [("Torque", f"{self.name}_torque", self.torque), ("AngularVelocity", f"{self.name}_speed", self.speed)]
        if self.kind == "Torque":
            return [("Torque", self.name, self.torque)]
        if self.kind == "AngularVelocity":
            return [("AngularVelocity", self.name, self.speed)]
        return [("Generic", self.name, v) for v in self.variables]


def _mechanical(name, torque, speed) -> Port:
    return Port(name, "AngularMechanicalPort", torque=torque, speed=speed)


#: The ports of each FMU with fixed variable names (the RingSensor's and the gearbox's vibration groups depend on N: :func:`model_ports`).
PORTS: dict[str, tuple[Port, ...]] = {
    "Motor": (_mechanical("shaft_flange", "load_torque", "speed"),),
    "PlanetaryGearbox": (
        _mechanical("sun_flange", "sun_torque", "input_speed"),
        _mechanical("carrier_flange", "load_torque", "carrier_speed"),
        Port("housing", "Torque", torque="ring_torque"),
    ),
    "Shaft": (_mechanical("flange_a", "torque", "speed_a"), _mechanical("flange_b", "torque", "speed_b")),
    "Load": (_mechanical("flange", "shaft_torque", "speed"),),
    "RingSensor": (),
}


def osp_file_name(model_name: str) -> str:
    """The file libcosim looks for beside an FMU whose modelName is ``model_name``."""
    return f"{model_name}_OspModelDescription.xml"


def model_specs(name: str, gearset=None, frame_size: int = 1) -> list[VariableSpec]:
    """The FMI 2 variable list of the project's FMU ``name`` (``gearset`` default Table 1; the gearbox's and
    sensor's of ``frame_size`` K)."""
    from .drivetrain_variables import DRIVETRAIN_FMUS, drivetrain_variables

    if name in DRIVETRAIN_FMUS:
        return drivetrain_variables(name)
    from ..config import GearSet
    from .variables import gearbox_variables, sensor_variables

    gearset = gearset or GearSet()
    return {"PlanetaryGearbox": gearbox_variables, "RingSensor": sensor_variables}[name](gearset, frame_size)


def model_ports(name: str, specs: list[VariableSpec]) -> tuple[Port, ...]:
    """The ports of FMU ``name``: :data:`PORTS` and, for the gearbox and sensor, the carrier-frame vibration groups."""
    ports = PORTS[name]
    names = [s.name for s in specs]
    planets = [n for n in names if n.startswith("v_") and n[2:].isdigit()]
    if name in ("PlanetaryGearbox", "RingSensor") and planets:
        ports = (Port("planet_vibration", "Generic", variables=("carrier_angle", *planets)),) + ports
    transducer = tuple(n for n in names if n == "signal" or (n.startswith("mf_") and n[3:].isdigit()))
    if name == "RingSensor" and transducer:  # scalar (K = 1) outputs only, as planet_vibration
        ports += (Port("transducer", "Generic", variables=transducer),)
    return ports


def osp_model_description(model_name: str, specs: list[VariableSpec], ports) -> bytes:
    """The OspModelDescription document of the FMU ``model_name`` with variables ``specs`` and ``ports``.

    Every port variable must be one of ``specs``: a description naming a
    variable the FMU lacks would fail only when a connection used it.

    Raises
    ------
    InputError
        If a port variable is not in ``specs``, or has another unit than its quantity's.
    """
    units = {s.name: s.unit for s in specs}
    missing = [f"{port.name}.{v}" for port in ports for _, _, v in port.quantities() if v not in units]
    if missing:
        raise InputError(f"{model_name} has no variable(s) for its port(s): {', '.join(missing)}")
    ET.register_namespace("", OSP_MD_NAMESPACE)
    q = lambda tag: f"{{{OSP_MD_NAMESPACE}}}{tag}"  # noqa: E731
    root = ET.Element(q("OspModelDescription"), version="1.0")
    definitions = ET.SubElement(root, q("UnitDefinitions"))
    groups = ET.SubElement(root, q("VariableGroups"))
    used = []
    for port in sorted(ports, key=lambda p: _GROUP_ORDER.index(p.kind)):
        group = ET.SubElement(groups, q(port.kind), name=port.name)
        for kind, nested_name, variable in port.quantities():
            unit = units[variable]
            if kind in _QUANTITY_UNITS and unit != _QUANTITY_UNITS[kind]:
                raise InputError(f"{model_name}: {variable} of port {port.name} is in {unit}, a {kind} in {_QUANTITY_UNITS[kind]}")
            parent = group if port.kind in ("Generic", kind) else ET.SubElement(group, q(kind), name=nested_name)
            attributes = {"ref": variable} if unit is None else {"ref": variable, "unit": unit}
            ET.SubElement(parent, q("Variable"), attributes)
            if unit is not None and unit not in used:
                used.append(unit)
    for unit in sorted(used, key=list(UNITS).index):
        element = ET.SubElement(definitions, q("Unit"), name=unit)
        exponents = UNITS[unit]
        ET.SubElement(element, q("BaseUnit"), {**{k: str(exponents.get(k, 0)) for k in _BASE_UNITS},
                                                 "factor": "1.0", "offset": "0.0"})
    return _pretty(root)


def write_model_descriptions(out_dir, names, gearset=None, frame_size: int = 1) -> list[Path]:
    """Write ``<name>_OspModelDescription.xml`` for each FMU of ``names`` into ``out_dir``; returns the paths.

    The file is named after the model, which the gearbox's and sensor's FMUs
    of every frame size share: it describes those of ``frame_size`` K (their
    flange ports are the same scalars for every K; the vibration groups exist
    for K = 1 only).
    """
    out_dir = Path(out_dir)
    written = []
    for name in names:
        specs = model_specs(name, gearset, frame_size)
        path = out_dir / osp_file_name(name)
        path.write_bytes(osp_model_description(name, specs, model_ports(name, specs)))
        written.append(path)
    return written


def group_connections(a: tuple[str, str], b: tuple[str, str], specs: dict, ports: dict | None = None):
    """The variable connections (output, input) that a VariableGroupConnection of ``a`` and ``b`` makes, checked.

    Parameters
    ----------
    a, b : (model name, port name)
    specs : dict
        Model name -> its variable specs.
    ports : dict, optional
        Model name -> its ports (default :func:`model_ports`).

    Returns
    -------
    list of ((model, variable), (model, variable))
        Source (output) and target (input) of each connection, as libcosim pairs them.

    Raises
    ------
    InputError
        If the ports differ in kind or size, or a pair is not one output and one input.
    """
    ports = ports or {}

    def port_of(model, port):
        found = [p for p in ports.get(model) or model_ports(model, specs[model]) if p.name == port]
        if not found:
            raise InputError(f"{model} has no port {port}")
        return found[0]

    pa, pb = port_of(*a), port_of(*b)
    qa, qb = pa.quantities(), pb.quantities()
    if pa.kind != pb.kind or len(qa) != len(qb):
        raise InputError(f"{a[0]}.{a[1]} ({pa.kind}, {len(qa)}) cannot be connected to {b[0]}.{b[1]} ({pb.kind}, {len(qb)})")
    causality = {model: {s.name: s.causality for s in specs[model]} for model in (a[0], b[0])}
    pairs = []
    for (kind_a, _, var_a), (kind_b, _, var_b) in zip(qa, qb):
        ends = sorted([(causality[a[0]].get(var_a), (a[0], var_a)), (causality[b[0]].get(var_b), (b[0], var_b))])
        if kind_a != kind_b or [c for c, _ in ends] != ["input", "output"]:
            raise InputError(f"{a[0]}.{var_a} ({kind_a}, {ends[0][0] if ends[0][1][1] == var_a else ends[1][0]}) "
                             f"cannot be connected to {b[0]}.{var_b} ({kind_b}): a pair needs one output and one input "
                             "of the same quantity")
        pairs.append((ends[1][1], ends[0][1]))
    return pairs


def osp_group_structure(simulators: dict, connections, step_size: float, initial_values: dict | None = None) -> bytes:
    """An OspSystemStructure connecting ``simulators`` by variable groups, fixed-step at ``step_size`` (s).

    Parameters
    ----------
    simulators : dict
        Simulator name -> FMU source (relative to the document, or absolute).
    connections : iterable of ((simulator, port), (simulator, port))
        Each a ``<VariableGroupConnection>``.
    step_size : float
    initial_values : dict, optional
        Simulator name -> {Real variable: value}.
    """
    root, q = osp_root(step_size)
    elements = ET.SubElement(root, q("Simulators"))
    for name, source in simulators.items():
        simulator = ET.SubElement(elements, q("Simulator"), name=name, source=str(source), stepSize=repr(step_size))
        values = (initial_values or {}).get(name)
        if values:
            block = ET.SubElement(simulator, q("InitialValues"))
            for variable, value in values.items():
                ET.SubElement(ET.SubElement(block, q("InitialValue"), variable=variable), q("Real"), value=repr(float(value)))
    links = ET.SubElement(root, q("Connections"))
    for (sim_a, port_a), (sim_b, port_b) in connections:
        link = ET.SubElement(links, q("VariableGroupConnection"))
        ET.SubElement(link, q("VariableGroup"), simulator=sim_a, name=port_a)
        ET.SubElement(link, q("VariableGroup"), simulator=sim_b, name=port_b)
    return _pretty(root)
