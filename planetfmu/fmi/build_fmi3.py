"""Build the PlanetaryGearbox and RingSensor FMUs as FMI 3.0 co-simulation FMUs with pythonfmu3.

The FMI 3 twin of :mod:`.build`, with its bundling and rebuild rule
(``_bundled_build``: the slave script from ``fmu_src/`` and a private copy of
the library's layers up to ``fmi`` under a package name unique to the FMU and
its build, rebuilt when a digest of the sources, the gear set, the frame size
and the pythonfmu3 version changes), the same declarations (:func:`planetfmu.fmi.fmi3.fmi3_declarations`, derived from
:mod:`.variables`).  The files are ``<name>_fmi3.fmu`` and
``<name>_K<K>_fmi3.fmu`` (:func:`.variables.fmu_file_name`), beside the FMI 2
builds.

pythonfmu3 0.3.4 writes the variables, their causality and the model
structure, but no bounds, display units or default experiment, start values
to 16 digits, and any array start longer than 1000 characters cut to its
first character.  The build therefore completes modelDescription.xml from the
declarations: ``<UnitDefinitions>`` with display units, ``unit``,
``displayUnit``, ``min``, ``max``, every start value written in full with 17
significant digits, and ``<DefaultExperiment>``; then rewrites the archive with
only that file replaced (the native binary never reads it).
"""

from __future__ import annotations

import json
import zipfile
from pathlib import Path
from xml.etree import ElementTree as ET

from ..config import GearSet, gearset_from_dict
from ..errors import InputError
from . import DEFAULT_FMU_DIR
from .build import (
    BuiltFmus, _build_pair, _bundled_build, _number, _read_description, _set_units_and_experiment, _write_description,
)
from .fmi3 import Fmi3Variable, fmi3_declarations
from .variables import FmuDeclarations

__all__ = ["FMI3_SCRIPTS", "build_fmus_fmi3", "complete_description", "start_text"]

FMI3_SCRIPTS = {"PlanetaryGearbox": "planetary_gearbox_fmi3.py", "RingSensor": "ring_sensor_fmi3.py"}
# Children of <fmiModelDescription> in the order of the FMI 3.0 schema.
_ORDER = ("ModelExchange", "CoSimulation", "ScheduledExecution", "UnitDefinitions", "TypeDefinitions",
          "LogCategories", "DefaultExperiment", "ModelVariables", "ModelStructure")


def _build_one(name: str, script_path: Path, gearset_json: str, out_dir: Path, force: bool, frame_size: int) -> tuple[Path, bool]:
    try:
        import pythonfmu3
        from pythonfmu3 import FmuBuilder
    except ImportError:
        raise InputError("FMI 3.0 FMUs need pythonfmu3: install it (pip install pythonfmu3)") from None

    gearset = gearset_from_dict(json.loads(gearset_json))
    declared = fmi3_declarations(name, gearset, frame_size)  # also checks frame_size

    def build(script: Path, project_files: list[Path], staging: Path) -> Path:
        built_dir = staging / "built"
        built = FmuBuilder.build_FMU(script, dest=built_dir, project_files=project_files, **declared.capabilities)
        complete_description(built, declared)
        return built

    return _bundled_build(name, script_path, gearset_json, out_dir, force, frame_size, build,
                          fmi_version=3, tool=("fmi3", pythonfmu3.__version__))


def start_text(variable: Fmi3Variable) -> str:
    """The ``start`` attribute of ``variable``: every element, each to 17 significant digits."""
    values = [variable.spec.start] if variable.size is None else variable.start_values
    if variable.type == "Boolean":
        return " ".join("true" if value else "false" for value in values)
    return " ".join(_number(int(value) if variable.type == "Int32" else float(value)) for value in values)


def complete_description(fmu: Path, declared: FmuDeclarations) -> None:
    """Complete ``fmu``'s modelDescription.xml from ``declared`` (FMI 3 variables, flags, default experiment).

    Adds units (with their definitions and display units), bounds and the
    default experiment, and rewrites every start value pythonfmu3 wrote
    from the declarations, in full: pythonfmu3 0.3.4 cuts an array's start
    text longer than 1000 characters to one character.

    Raises
    ------
    InputError
        If the built variables are not the declared ones (the slave
        registered other variables than the declarations list).
    """
    entries, root = _read_description(fmu)
    _complete_root(root, declared, fmu.name)
    _write_description(fmu, entries, root, zipfile.ZIP_DEFLATED)


def _complete_root(root: ET.Element, declared: FmuDeclarations, label: str) -> None:
    variables = root.find("ModelVariables")
    declared_by_name = {variable.name: variable for variable in declared.variables}
    built = [(element.tag, element.get("name")) for element in variables]
    expected = [(variable.type, variable.name) for variable in declared.variables]
    if built != expected:
        raise InputError(f"{label}: the slave registers {built}, the declarations list {expected}")
    used_units = []
    for element in variables:
        variable = declared_by_name[element.get("name")]
        spec = variable.spec
        dimensions = [int(d.get("start")) for d in element.findall("Dimension")]
        if dimensions != ([] if variable.size is None else [variable.size]):
            raise InputError(f"{label}: {spec.name} has dimensions {dimensions}, declared {variable.size}")
        if spec.unit is not None:
            element.set("unit", spec.unit)
            used_units.append(spec.unit)
        if spec.display_unit is not None:
            element.set("displayUnit", spec.display_unit)
        for key in ("min", "max"):
            if getattr(spec, key) is not None:
                element.set(key, _number(int(getattr(spec, key)) if variable.type == "Int32" else getattr(spec, key)))
        if element.get("start") is not None:
            element.set("start", start_text(variable))
    _set_units_and_experiment(root, used_units, declared.default_experiment, _ORDER)


def build_fmus_fmi3(
    gearset: GearSet | None = None, out_dir: str | Path = DEFAULT_FMU_DIR, *, force: bool = False,
    frame_size: int = 1,
) -> BuiltFmus:
    """Build ``out_dir``/PlanetaryGearbox_fmi3.fmu and RingSensor_fmi3.fmu (FMI 3.0) for ``gearset``.

    Parameters
    ----------
    gearset : GearSet, optional
        Parameter start values (default: Table 1).
    out_dir : str or Path
    force : bool
        Rebuild even if nothing changed.
    frame_size : int
        Samples per communication step K (-), fixed at build: K = 1 scalar
        outputs; K > 1 ``PlanetaryGearbox_K<K>_fmi3.fmu`` and
        ``RingSensor_K<K>_fmi3.fmu`` whose frames are Float64 arrays of K.

    Raises
    ------
    ConfigError
        If ``frame_size`` is not an integer >= 1.
    """
    return _build_pair(gearset, out_dir, force, frame_size, FMI3_SCRIPTS, _build_one)
