"""System descriptions of the FMU chain for other masters: OSP (libcosim) and SSP.

For each coupling, the connections are
:func:`planetfmu.signals.sensor.sensor_connections` (``paper``: ``ring_acc_y``
to every ``v_i``; ``per-planet``: ``v_i`` to ``v_i``; both: ``carrier_angle``
to ``carrier_angle``):

* ``OspSystemStructure_<coupling>.xml``: the Open Simulation Platform's system
  structure (libcosim), next to the FMUs it names, fixed-step algorithm;
* ``PlanetaryChain_<coupling>.ssp``: an SSP package holding both FMUs, its
  ``SystemStructure.ssd`` and one parameter set per component
  (``gearbox.ssv``, ``sensor.ssv``: every parameter at the config's values,
  bound to its component).  SSP 1.0 has no place for the step size: give it to
  the runner (the OSP structure states it).

Connectors are declared on the components only (libcosim's SSP loader rejects
system-level connectors) and the gearbox inputs are left out of the SSD
(fmpy's SSP runner fails on an unconnected input; they keep their start
values).  The sensor's outputs and every gearbox output of the record
(carrier angle and the engine channels) are declared as connectors, connected
or not, so that fmpy's SSP runner records them
(:mod:`planetfmu.masters.ssp_master` builds its record from them).

For FMUs of frame size K > 1 (``write_system_files(..., frame_size=K)``) the
files name ``PlanetaryGearbox_K<K>.fmu`` and ``RingSensor_K<K>.fmu`` and
connect every sample k: ``carrier_angle_frame[k]`` to ``carrier_angle[k]``
and the coupling's sources ``name[k]`` to ``v_i[k]``
(:func:`planetfmu.fmi.variables.frame_connections`); files of K > 1 carry a
``_K<K>`` suffix so that they sit beside those of K = 1.
"""

from __future__ import annotations

import zipfile
from pathlib import Path
from xml.etree import ElementTree as ET
from xml.dom import minidom

from ..config import GearSet
from ..errors import InputError
from .variables import (
    FIXED_FRAME, FRAME_CHANNELS, VariableSpec, fmu_file_name, frame_connections, frame_names, gearbox_variables, sensor_variables,
)
from ..dynamics.channels import ChannelLayout
from ..signals.sensor import COUPLINGS

__all__ = [
    "write_system_files", "osp_structure", "osp_root", "check_nanosecond_step", "SSD_NAMESPACES", "parameter_set",
    "ssd_document", "typed_value",
]

SSD_NAMESPACES = {
    "ssd": "http://ssp-standard.org/SSP1/SystemStructureDescription",
    "ssc": "http://ssp-standard.org/SSP1/SystemStructureCommon",
    "ssv": "http://ssp-standard.org/SSP1/SystemStructureParameterValues",
}
_OSP_NAMESPACE = "http://opensimulationplatform.com/MSMI/OSPSystemStructure"
GEARBOX, SENSOR = "gearbox", "sensor"


def _pretty(element: ET.Element) -> bytes:
    return minidom.parseString(ET.tostring(element, encoding="utf-8")).toprettyxml(indent="  ", encoding="utf-8")


def check_nanosecond_step(sample_rate: float) -> int:
    """The step 1/``sample_rate`` in whole nanoseconds, as libcosim counts time.

    Raises
    ------
    InputError
        If 1/``sample_rate`` (Hz) is not a whole number of nanoseconds >= 1:
        libcosim would silently cut the step and every sample would drift.
    """
    nanoseconds = 1e9 / sample_rate
    whole = round(nanoseconds)
    if whole < 1 or abs(nanoseconds - whole) > 1e-6 * max(whole, 1):
        raise InputError(
            f"sample_rate must make 1/sample_rate a whole number of nanoseconds for libcosim "
            f"(e.g. 50000 Hz = 20000 ns), got {sample_rate:g} Hz = {nanoseconds:.6g} ns"
        )
    return whole


def osp_structure(
    coupling: str,
    planets: int,
    step_size: float,
    antialias: bool,
    gearbox_source: str | None = None,
    sensor_source: str | None = None,
    frame_size: int = 1,
) -> bytes:
    """An OspSystemStructure document for one coupling (FMU sources relative to it, or absolute).

    ``step_size`` is the communication step (s); ``frame_size`` K > 1
    connects every sample k of the frame FMUs (default sources their file names).
    """
    return _osp_structure(coupling, planets, step_size, antialias, gearbox_source, sensor_source, frame_size)


def osp_root(step_size: float):
    """(root element, tag maker) of an OspSystemStructure at the fixed step ``step_size`` (s), starting at 0."""
    ET.register_namespace("", _OSP_NAMESPACE)
    q = lambda tag: f"{{{_OSP_NAMESPACE}}}{tag}"  # noqa: E731
    root = ET.Element(q("OspSystemStructure"), version="0.1")
    ET.SubElement(root, q("StartTime")).text = "0.0"
    ET.SubElement(root, q("BaseStepSize")).text = repr(step_size)
    ET.SubElement(root, q("Algorithm")).text = "fixedStep"
    return root, q


def _osp_structure(coupling, planets, step_size, antialias, gearbox_source=None, sensor_source=None, frame_size=1) -> bytes:
    gearbox_source = gearbox_source or fmu_file_name("PlanetaryGearbox", frame_size)
    sensor_source = sensor_source or fmu_file_name("RingSensor", frame_size)
    root, q = osp_root(step_size)
    simulators = ET.SubElement(root, q("Simulators"))
    gearbox = ET.SubElement(simulators, q("Simulator"), name=GEARBOX, source=gearbox_source, stepSize=repr(step_size))
    values = ET.SubElement(gearbox, q("InitialValues"))
    value = ET.SubElement(values, q("InitialValue"), variable="antialias")
    ET.SubElement(value, q("Boolean"), value="true" if antialias else "false")
    ET.SubElement(simulators, q("Simulator"), name=SENSOR, source=sensor_source, stepSize=repr(step_size))
    links = ET.SubElement(root, q("Connections"))
    for source, target in frame_connections(coupling, planets, frame_size):
        link = ET.SubElement(links, q("VariableConnection"))
        ET.SubElement(link, q("Variable"), simulator=GEARBOX, name=source)
        ET.SubElement(link, q("Variable"), simulator=SENSOR, name=target)
    return _pretty(root)


def typed_value(value) -> tuple[str, str]:
    """(FMI type, text) of a start value: bool -> Boolean, int -> Integer, else Real."""
    if isinstance(value, bool):
        return "Boolean", "true" if value else "false"
    if isinstance(value, int):
        return "Integer", str(value)
    return "Real", repr(float(value))


def parameter_set(values: dict) -> bytes:
    """One component's start values {variable: value} (Python bool, int or float) as an .ssv document."""
    ET.register_namespace("ssv", SSD_NAMESPACES["ssv"])
    q = lambda tag: f"{{{SSD_NAMESPACES['ssv']}}}{tag}"  # noqa: E731
    root = ET.Element(q("ParameterSet"), version="1.0", name="planetfmu")
    parameters = ET.SubElement(root, q("Parameters"))
    for name, value in values.items():
        kind, text = typed_value(value)
        parameter = ET.SubElement(parameters, q("Parameter"), name=name)
        ET.SubElement(parameter, q(kind), value=text)
    return _pretty(root)


def _parameter_set(specs: list[VariableSpec], overrides: dict) -> bytes:
    """One component's parameters (names as the FMU's variables) as an .ssv document."""
    return parameter_set({s.name: overrides.get(s.name, s.start) for s in specs if s.causality == "parameter"})


def ssd_document(name: str, system_name: str, files: dict[str, str], connections, connectors: dict) -> bytes:
    """A SystemStructure.ssd: one component per FMU, each bound to its resources/<component>.ssv.

    Parameters
    ----------
    name, system_name : str
        The document's and its system's names.
    files : dict
        Component -> FMU file name inside the package's resources/.
    connections : iterable of (component, output, component, input)
    connectors : dict
        Component -> [(variable, "input" | "output")] to declare (Real).
    """
    for prefix, uri in SSD_NAMESPACES.items():
        ET.register_namespace(prefix, uri)
    d = lambda tag: f"{{{SSD_NAMESPACES['ssd']}}}{tag}"  # noqa: E731
    c = lambda tag: f"{{{SSD_NAMESPACES['ssc']}}}{tag}"  # noqa: E731
    root = ET.Element(d("SystemStructureDescription"), version="1.0", name=name)
    system = ET.SubElement(root, d("System"), name=system_name)
    elements = ET.SubElement(system, d("Elements"))
    for component_name, file_name in files.items():
        component = ET.SubElement(
            elements, d("Component"), name=component_name, source=f"resources/{file_name}",
            type="application/x-fmu-sharedlibrary",
        )
        declared = ET.SubElement(component, d("Connectors"))
        for variable, kind in connectors.get(component_name, []):
            connector = ET.SubElement(declared, d("Connector"), name=variable, kind=kind)
            ET.SubElement(connector, c("Real"))
        # Bound per component (libcosim ignores system-level bindings).
        bindings = ET.SubElement(component, d("ParameterBindings"))
        ET.SubElement(bindings, d("ParameterBinding"), source=f"resources/{component_name}.ssv")
    links = ET.SubElement(system, d("Connections"))
    for a, output, b, target in connections:
        ET.SubElement(links, d("Connection"), startElement=a, startConnector=output, endElement=b, endConnector=target)
    ET.SubElement(root, d("DefaultExperiment"), startTime="0.0")
    return _pretty(root)


def _ssd(gearset: GearSet, coupling: str, frame_size: int = 1) -> bytes:
    n = gearset.geometry.planets
    pairs = frame_connections(coupling, n, frame_size)
    sensor_outputs = ["signal"] + [f"mf_{i}" for i in range(1, n + 1)]
    if frame_size == 1:
        gearbox_outputs = ["carrier_angle"] + ChannelLayout(n).names + list(FIXED_FRAME)
    else:
        gearbox_outputs = frame_names(ChannelLayout(n).names + list(FRAME_CHANNELS) + list(FIXED_FRAME), frame_size)
        sensor_outputs = frame_names(sensor_outputs, frame_size)
    connectors = {
        GEARBOX: [(name, "output") for name in gearbox_outputs],
        SENSOR: [(target, "input") for _, target in pairs] + [(name, "output") for name in sensor_outputs],
    }
    files = {GEARBOX: fmu_file_name("PlanetaryGearbox", frame_size), SENSOR: fmu_file_name("RingSensor", frame_size)}
    connections = [(GEARBOX, source, SENSOR, target) for source, target in pairs]
    return ssd_document(f"PlanetaryChain_{coupling}", "chain", files, connections, connectors)


def write_system_files(
    gearset: GearSet, fmu_dir: str | Path, *, step_size: float = 2e-5, antialias: bool = False, frame_size: int = 1
) -> list[Path]:
    """Write the OSP structures and SSP packages of both couplings into ``fmu_dir``.

    ``fmu_dir`` must hold the FMUs of ``frame_size`` K (PlanetaryGearbox.fmu
    and RingSensor.fmu for K = 1, ``*_K<K>.fmu`` otherwise; see
    :func:`planetfmu.fmi.build.build_fmus`).  ``step_size`` (s) is the
    communication step the descriptions state; ``antialias`` the gearbox's
    acquisition setting.  Files of K > 1 are named with a ``_K<K>`` suffix.
    Returns the written paths.
    """
    fmu_dir = Path(fmu_dir)
    suffix = "" if frame_size == 1 else f"_K{frame_size}"
    gearbox_fmu, sensor_fmu = fmu_file_name("PlanetaryGearbox", frame_size), fmu_file_name("RingSensor", frame_size)
    written = []
    for coupling in COUPLINGS:
        osp = fmu_dir / f"OspSystemStructure_{coupling}{suffix}.xml"
        osp.write_bytes(
            _osp_structure(coupling, gearset.geometry.planets, step_size, antialias, frame_size=frame_size)
        )
        ssp = fmu_dir / f"PlanetaryChain_{coupling}{suffix}.ssp"
        with zipfile.ZipFile(ssp, "w", compression=zipfile.ZIP_DEFLATED) as archive:
            archive.writestr("SystemStructure.ssd", _ssd(gearset, coupling, frame_size))
            archive.writestr(
                f"resources/{GEARBOX}.ssv",
                _parameter_set(gearbox_variables(gearset, frame_size), {"antialias": antialias}),
            )
            archive.writestr(f"resources/{SENSOR}.ssv", _parameter_set(sensor_variables(gearset, frame_size), {}))
            archive.write(fmu_dir / gearbox_fmu, f"resources/{gearbox_fmu}")
            archive.write(fmu_dir / sensor_fmu, f"resources/{sensor_fmu}")
        written += [osp, ssp]
    return written
