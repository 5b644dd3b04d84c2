"""System descriptions of the drivetrain for other masters: an OSP system structure and an SSP package.

The drivetrain (:mod:`planetfmu.masters.drivetrain_scenario`) is five FMUs:
Motor -> PlanetaryGearbox (sun) ; PlanetaryGearbox (carrier) -> Shaft -> Load;
PlanetaryGearbox -> RingSensor (frames).

* ``OspSystemStructure_drivetrain_K<K>.xml``: libcosim's system structure, the
  fixed-step algorithm at the communication step, every instance's start
  values (parameters and inputs) as ``InitialValues``; the mechanical
  flanges connected as ``VariableGroupConnection`` s between the angular
  mechanical ports that each FMU's ``<model>_OspModelDescription.xml``
  declares (libcosim checks that the ports fit), the frames as plain
  ``VariableConnection`` s.
* ``Drivetrain_K<K>.ssp``: the SSP package, the five FMUs, ``SystemStructure.ssd``
  with the same connections variable by variable, and one parameter set
  per component holding its parameters and its inputs' start values.

The master's inputs (the motor's ``speed_command``, the load's
``external_torque``) are left unconnected: a master drives them (SSP 1.0
has no signal sources).  Without a master the package's start values hold
the command at the target speed.
"""

from __future__ import annotations

import zipfile
from pathlib import Path
from xml.etree import ElementTree as ET

from .system_files import _pretty, osp_root, parameter_set, ssd_document, typed_value

__all__ = ["drivetrain_osp_structure", "drivetrain_ssd", "write_drivetrain_package", "typed_value"]


def drivetrain_osp_structure(
    sources: dict[str, str], start_values: dict[str, dict], step_size: float,
    port_connections, variable_connections,
) -> bytes:
    """The OspSystemStructure document of the drivetrain.

    Parameters
    ----------
    sources : dict
        Instance -> FMU path (relative to the document, or absolute).
    start_values : dict
        Instance -> {variable: value} (Python bool, int or float).
    step_size : float
        The communication step (s).
    port_connections : iterable of (instance, port, instance, port)
        Variable groups to connect.
    variable_connections : iterable of (instance, output, instance, input)
        Single variables to connect.
    """
    root, q = osp_root(step_size)
    simulators = ET.SubElement(root, q("Simulators"))
    for name, source in sources.items():
        simulator = ET.SubElement(simulators, q("Simulator"), name=name, source=source, stepSize=repr(step_size))
        values = start_values.get(name, {})
        if values:
            initial = ET.SubElement(simulator, q("InitialValues"))
            for variable, value in values.items():
                kind, text = typed_value(value)
                element = ET.SubElement(initial, q("InitialValue"), variable=variable)
                ET.SubElement(element, q(kind), value=text)
    links = ET.SubElement(root, q("Connections"))
    for a, port_a, b, port_b in port_connections:
        link = ET.SubElement(links, q("VariableGroupConnection"))
        ET.SubElement(link, q("VariableGroup"), simulator=a, name=port_a)
        ET.SubElement(link, q("VariableGroup"), simulator=b, name=port_b)
    for a, output, b, target in variable_connections:
        link = ET.SubElement(links, q("VariableConnection"))
        ET.SubElement(link, q("Variable"), simulator=a, name=output)
        ET.SubElement(link, q("Variable"), simulator=b, name=target)
    return _pretty(root)


def drivetrain_ssd(files: dict[str, str], connections, connectors: dict[str, list[tuple[str, str]]]) -> bytes:
    """The SystemStructure.ssd of the drivetrain package (:func:`.system_files.ssd_document`).

    Parameters
    ----------
    files : dict
        Instance -> FMU file name inside the package's resources/.
    connections : iterable of (instance, output, instance, input)
    connectors : dict
        Instance -> [(variable, "input" | "output")] to declare (Real).
    """
    return ssd_document("Drivetrain", "drivetrain", files, connections, connectors)


def write_drivetrain_package(path: Path, fmus: dict[str, Path], ssd: bytes, start_values: dict[str, dict]) -> Path:
    """Write the SSP package ``path``: the ssd, the FMUs and a parameter set per instance.

    ``start_values``: instance -> {variable: value}, parameters and the
    inputs' start values alike (an SSP parameter binding sets any start value).
    """
    with zipfile.ZipFile(path, "w", compression=zipfile.ZIP_DEFLATED) as archive:
        archive.writestr("SystemStructure.ssd", ssd)
        for name, fmu in fmus.items():
            archive.write(fmu, f"resources/{Path(fmu).name}")
            archive.writestr(f"resources/{name}.ssv", parameter_set(start_values.get(name, {})))
    return path
