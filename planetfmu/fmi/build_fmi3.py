"""Build the PlanetaryGearbox and RingSensor FMUs as FMI 3.0 co-simulation FMUs with pythonfmu3.

The FMI 3 twin of :mod:`.build`: the same bundling (the slave script from
``fmu_src/`` and a private copy of the library's layers up to ``fmi`` under a
package name unique to the FMU and its build), the same rebuild rule (a digest
of the sources, the gear set, the frame size and the pythonfmu3 version), the
same declarations (:func:`planetfmu.fmi.fmi3.fmi3_declarations`, derived from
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

import hashlib
import json
import shutil
import tempfile
import zipfile
from pathlib import Path
from xml.etree import ElementTree as ET

from ..config import GearSet, gearset_from_dict
from ..errors import InputError
from . import DEFAULT_FMU_DIR
from .build import _LIBRARY_LINE, BuiltFmus, _bundled_module, _bundled_sources, _fmu_source_dir, _number
from .fmi3 import Fmi3Variable, fmi3_declarations
from .variables import CONFIG_FILE, DISPLAY_UNITS, FRAME_FILE, UNITS, FmuDeclarations, config_json, fmu_file_name

__all__ = ["FMI3_SCRIPTS", "build_fmus_fmi3", "complete_description", "start_text"]

FMI3_SCRIPTS = {"PlanetaryGearbox": "planetary_gearbox_fmi3.py", "RingSensor": "ring_sensor_fmi3.py"}
_BASE_UNITS = ("kg", "m", "s", "A", "K", "mol", "cd", "rad")
# Children of <fmiModelDescription> in the order of the FMI 3.0 schema.
_ORDER = ("ModelExchange", "CoSimulation", "ScheduledExecution", "UnitDefinitions", "TypeDefinitions",
          "LogCategories", "DefaultExperiment", "ModelVariables", "ModelStructure")


def _digest(name: str, script: str, config: str, frame_size: int) -> str:
    import pythonfmu3

    library = Path(__file__).resolve().parent.parent
    h = hashlib.sha256()
    for part in (name, script, config, "fmi3", pythonfmu3.__version__, f"frame_size={frame_size}"):
        h.update(part.encode())
    for relative in _bundled_sources():
        h.update(str(relative).encode())
        h.update((library / relative).read_bytes())
    return h.hexdigest()[:12]


def _build_one(name: str, script_path: Path, gearset_json: str, out_dir: Path, force: bool, frame_size: int) -> tuple[Path, bool]:
    try:
        from pythonfmu3 import FmuBuilder
    except ImportError:
        raise InputError("FMI 3.0 FMUs need pythonfmu3: install it (pip install pythonfmu3)") from None

    gearset = gearset_from_dict(json.loads(gearset_json))
    declared = fmi3_declarations(name, gearset, frame_size)  # also checks frame_size
    script = script_path.read_text(encoding="utf-8")
    tag = _digest(name, script, gearset_json, frame_size)
    package = f"planetfmu_{name.lower()}_fmi3_{tag}"
    module = f"{script_path.stem}_{tag}"
    target = out_dir / fmu_file_name(name, frame_size, fmi_version=3)
    if not force and target.exists() and _bundled_module(target) == module:
        return target, False
    if not _LIBRARY_LINE.search(script):
        raise InputError(f"{script_path} lacks its LIBRARY line")
    with tempfile.TemporaryDirectory(prefix="planetfmu_build3_") as staging:
        staging = Path(staging)
        script_path = staging / f"{module}.py"
        script_path.write_text(_LIBRARY_LINE.sub(f'LIBRARY = "{package}"', script), encoding="utf-8")
        library = staging / package
        library.mkdir()
        source = Path(__file__).resolve().parent.parent
        for relative in _bundled_sources():
            (library / relative).parent.mkdir(parents=True, exist_ok=True)
            shutil.copy2(source / relative, library / relative)
        config = staging / CONFIG_FILE
        config.write_text(gearset_json, encoding="utf-8")
        frames = staging / FRAME_FILE
        frames.write_text(f"{frame_size}\n", encoding="utf-8")
        out_dir.mkdir(parents=True, exist_ok=True)
        built_dir = staging / "built"
        built = FmuBuilder.build_FMU(
            script_path, dest=built_dir, project_files=[library, config, frames], **declared.capabilities
        )
        complete_description(built, declared)
        shutil.move(str(built), str(target))  # only a complete FMU reaches out_dir
    return target, True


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
    with zipfile.ZipFile(fmu) as archive:
        entries = [(info, archive.read(info.filename)) for info in archive.infolist()]
    root = ET.fromstring(next(data for info, data in entries if info.filename == "modelDescription.xml"))
    _complete_root(root, declared, fmu.name)
    ET.indent(root)
    text = ET.tostring(root, encoding="UTF-8", xml_declaration=True)
    rewritten = fmu.with_suffix(".tmp")
    with zipfile.ZipFile(rewritten, "w", zipfile.ZIP_DEFLATED) as archive:
        for info, data in entries:
            archive.writestr(info, text if info.filename == "modelDescription.xml" else data)
    rewritten.replace(fmu)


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
    units = ET.Element("UnitDefinitions")
    for unit in sorted(set(used_units), key=list(UNITS).index):
        unit_element = ET.SubElement(units, "Unit", name=unit)
        ET.SubElement(unit_element, "BaseUnit", {key: str(UNITS[unit][key]) for key in _BASE_UNITS if key in UNITS[unit]})
        for display, (base, factor) in DISPLAY_UNITS.items():
            if base == unit:
                ET.SubElement(unit_element, "DisplayUnit", name=display, factor=_number(factor))
    experiment = ET.Element("DefaultExperiment", {key: _number(value) for key, value in declared.default_experiment.items()})
    for old in root.findall("UnitDefinitions") + root.findall("DefaultExperiment"):
        root.remove(old)
    _insert(root, units)
    _insert(root, experiment)


def _insert(root: ET.Element, element: ET.Element) -> None:
    rank = _ORDER.index(element.tag)
    position = len(root)
    for i, child in enumerate(root):
        if child.tag in _ORDER and _ORDER.index(child.tag) > rank:
            position = i
            break
    root.insert(position, element)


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
    gearset = gearset or GearSet()
    out_dir = Path(out_dir)
    gearset_json = config_json(gearset)
    sources = _fmu_source_dir()
    paths = {}
    for name, script in FMI3_SCRIPTS.items():
        paths[name] = _build_one(name, sources / script, gearset_json, out_dir, force, frame_size)
    rebuilt = tuple(path.stem for path, new in paths.values() if new)
    return BuiltFmus(paths["PlanetaryGearbox"][0], paths["RingSensor"][0], rebuilt)
