"""Build the PlanetaryGearbox and RingSensor FMUs with pythonfmu.

Each FMU bundles its slave script from ``fmu_src/`` and a private copy of the
physics modules of planetfmu under a unique package name
(``planetfmu_<fmu>_<digest>``), so that it runs in any Python host with numpy
and scipy, and two FMUs (or two builds) loaded in one process never share or
shadow each other's modules.  The digest covers the sources, the build-time
gear set and the pythonfmu version: an FMU is rebuilt only when one changed.

pythonfmu 0.7 writes no units, bounds, default experiment or initial
unknowns, so the build completes modelDescription.xml afterwards from
:func:`planetfmu.fmi.variables.declarations`: it adds ``<UnitDefinitions>``,
``unit``/``min``/``max`` (and ``displayUnit``) attributes, exact start values
(pythonfmu rounds them to 16 digits), ``<DefaultExperiment>`` and
``<InitialUnknowns>``, and rewrites the archive with only that file replaced.
The native binary never reads the file, so this is safe.
"""

from __future__ import annotations

import hashlib
import json
import importlib.util
import re
import shutil
import tempfile
import zipfile
from dataclasses import dataclass
from pathlib import Path
from xml.etree import ElementTree as ET

from ..config import GearSet, gearset_from_dict
from ..errors import InputError
from . import DEFAULT_FMU_DIR
from .status_shim import SHIM_SOURCE, apply_status_shim
from .variables import (
    CONFIG_FILE, DISPLAY_UNITS, FRAME_FILE, UNITS, FmuDeclarations, config_json, declarations, fmu_file_name,
)

__all__ = ["FMU_SCRIPTS", "build_fmus", "build_fmu", "BuiltFmus", "DEFAULT_FMU_DIR"]

FMU_SCRIPTS = {"PlanetaryGearbox": "planetary_gearbox.py", "RingSensor": "ring_sensor.py"}
# What an FMU bundles: the library's layers up to its FMI interface, whole
# subpackages; never the masters, reports or CLI (they need fmpy, matplotlib).
_BUNDLED_PACKAGES = ("config", "dynamics", "signals", "runs", "drivetrain", "fmi")
_BUNDLED_FILES = ("__init__.py", "_lazy.py", "errors.py")
_LIBRARY_LINE = re.compile(r'^LIBRARY = "planetfmu".*$', re.MULTILINE)


@dataclass(frozen=True)
class BuiltFmus:
    """Paths of the two FMUs and whether each was (re)built now."""

    gearbox: Path
    sensor: Path
    rebuilt: tuple[str, ...]


def _fmu_source_dir() -> Path:
    spec = importlib.util.find_spec("fmu_src")
    if spec is None or not spec.submodule_search_locations:
        raise InputError("the fmu_src package (slave scripts) is not installed; reinstall planetfmu")
    return Path(list(spec.submodule_search_locations)[0])


def _digest(name: str, script: str, config: str, frame_size: int = 1, tool: tuple[str, ...] | None = None) -> str:
    """The build tag: a digest of the FMU's name, script, gear set, frame size, bundled sources and ``tool``.

    ``tool``: what identifies the builder (default :func:`_fmi2_tool`:
    pythonfmu's version and the status shim's source; the FMI 3 build passes
    "fmi3" and pythonfmu3's).
    """
    if tool is None:
        tool = _fmi2_tool()
    library = Path(__file__).resolve().parent.parent
    h = hashlib.sha256()
    for part in (name, script, config, *tool, f"frame_size={frame_size}"):
        h.update(part.encode())
    for relative in _bundled_sources():
        h.update(str(relative).encode())
        h.update((library / relative).read_bytes())
    return h.hexdigest()[:12]


def _bundled_sources() -> list[Path]:
    """The library's source files an FMU carries, relative to the package, sorted."""
    library = Path(__file__).resolve().parent.parent
    files = [Path(name) for name in _BUNDLED_FILES]
    for package in _BUNDLED_PACKAGES:
        files += sorted(path.relative_to(library) for path in (library / package).rglob("*.py"))
    return files


def _bundled_module(fmu_path: Path) -> str | None:
    try:
        with zipfile.ZipFile(fmu_path) as archive:
            return archive.read("resources/slavemodule.txt").decode().strip()
    except (OSError, KeyError, zipfile.BadZipFile):
        return None


def build_fmu(
    script_path: str | Path, name: str, gearset: GearSet, out_dir: str | Path, *, force: bool = False,
    frame_size: int = 1,
) -> tuple[Path, bool]:
    """Build ``out_dir``/``name``.fmu (``name_K<K>.fmu`` for ``frame_size`` K > 1) from one slave script.

    The script must import planetfmu through its ``LIBRARY = "planetfmu"``
    line, which the build points at the bundled copy.  Returns (path, rebuilt).
    """
    return _build_one(name, Path(script_path), config_json(gearset), Path(out_dir), force, frame_size)


def _build_one(
    name: str, script_path: Path, gearset_json: str, out_dir: Path, force: bool, frame_size: int = 1,
    declared: FmuDeclarations | None = None,
) -> tuple[Path, bool]:
    """Build one FMI 2 FMU; ``declared`` (default: :func:`.variables.declarations` of ``name``) completes its description."""
    from pythonfmu import FmuBuilder

    if declared is None:
        gearset = gearset_from_dict(json.loads(gearset_json))
        declared = declarations(name, gearset, frame_size)  # also checks frame_size

    def build(script: Path, project_files: list[Path], staging: Path) -> Path:
        capabilities = declared.capabilities if declared else dict(canGetAndSetFMUstate=True, canSerializeFMUstate=True)
        built = staging / f"{name}.fmu"
        FmuBuilder.build_FMU(script, dest=built, project_files=project_files, **capabilities)
        if declared is not None:
            _complete_description(built, declared, structured=frame_size > 1)
        apply_status_shim(built)  # fmi2Error instead of fmi2Fatal, and a clean exit (docs/fmu.md)
        return built

    return _bundled_build(name, script_path, gearset_json, out_dir, force, frame_size, build)


def _fmi2_tool() -> tuple[str, ...]:
    """What identifies the FMI 2 builder: pythonfmu's version and the status shim's source."""
    import pythonfmu

    return (pythonfmu.__version__, "status_shim", hashlib.sha256(SHIM_SOURCE.read_bytes()).hexdigest())


def _bundled_build(
    name: str, script_path: Path, gearset_json: str, out_dir: Path, force: bool, frame_size: int, build,
    fmi_version: int = 2, tool: tuple[str, ...] | None = None,
) -> tuple[Path, bool]:
    """Build ``name``'s FMU from ``script_path`` with a private copy of the library, unless it is up to date.

    The one bundling of both FMI versions: the tag (:func:`_digest`, with
    ``tool``) names the bundled package ``planetfmu_<name>[_fmi3]_<tag>`` and
    the slave module ``<script>_<tag>``; an FMU at the target
    (:func:`.variables.fmu_file_name`) whose module has that name is kept
    unless ``force``.  Otherwise the script (its LIBRARY line pointed at the
    package), the library copy, the gear set and the frame size are staged in
    a temporary folder, ``build(script, project_files, staging)`` runs the
    tool's builder there and completes the description, and only the finished
    FMU it returns is moved to the target.  Returns (path, rebuilt).
    """
    script = script_path.read_text(encoding="utf-8")
    tag = _digest(name, script, gearset_json, frame_size, tool)
    version = "" if fmi_version == 2 else f"_fmi{fmi_version}"
    package = f"planetfmu_{name.lower()}{version}_{tag}"
    module = f"{script_path.stem}_{tag}"
    target = out_dir / fmu_file_name(name, frame_size, fmi_version=fmi_version)
    if not force and target.exists() and _bundled_module(target) == module:
        return target, False
    if not _LIBRARY_LINE.search(script):
        raise InputError(f"{script_path} lacks its LIBRARY line")
    prefix = "planetfmu_build_" if fmi_version == 2 else f"planetfmu_build{fmi_version}_"
    with tempfile.TemporaryDirectory(prefix=prefix) as staging:
        staging = Path(staging)
        staged_script = staging / f"{module}.py"
        staged_script.write_text(_LIBRARY_LINE.sub(f'LIBRARY = "{package}"', script), encoding="utf-8")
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
        built = build(staged_script, [library, config, frames], staging)
        shutil.move(str(built), str(target))  # only a complete FMU reaches out_dir
    return target, True


_BASE_UNITS = ("kg", "m", "s", "A", "K", "mol", "cd", "rad")
# Children of <fmiModelDescription> in the order of the FMI 2.0 schema.
_ORDER = ("CoSimulation", "UnitDefinitions", "TypeDefinitions", "LogCategories", "DefaultExperiment",
          "VendorAnnotations", "ModelVariables", "ModelStructure")


def _number(value) -> str:
    """A number as XML text that reads back to the same double (ints stay ints)."""
    return str(value) if isinstance(value, int) else repr(float(value))


def _complete_description(fmu: Path, declared: FmuDeclarations, structured: bool = False) -> None:
    """Add units, bounds, exact starts, the default experiment and initial unknowns to ``fmu``'s modelDescription.xml.

    ``structured``: make sure of ``variableNamingConvention="structured"``
    (pythonfmu 0.7 writes it already), under which the frame variables
    ``name[k]`` (frame size K > 1) are FMI 2.0 array elements.

    Raises
    ------
    InputError
        If the built variables are not the declared ones (the slave
        registered other variables than :mod:`.variables` lists).
    """
    entries, root = _read_description(fmu)
    specs = {spec.name: spec for spec in declared.variables}
    variables = root.find("ModelVariables")
    built = [element.get("name") for element in variables]
    if built != [spec.name for spec in declared.variables]:
        raise InputError(f"{fmu.name}: the slave registers {built}, the declarations list {list(specs)}")
    if structured:
        root.set("variableNamingConvention", "structured")
    used_units = []
    for element in variables:
        spec = specs[element.get("name")]
        typed = element.find(spec.type)
        if spec.unit is not None:
            typed.set("unit", spec.unit)
            used_units.append(spec.unit)
        if spec.display_unit is not None:
            typed.set("displayUnit", spec.display_unit)
        for key in ("min", "max"):
            if getattr(spec, key) is not None:
                typed.set(key, _number(getattr(spec, key)))
        if typed.get("start") is not None and spec.type == "Real":
            typed.set("start", _number(spec.start))
    _set_units_and_experiment(root, used_units, declared.default_experiment, _ORDER)
    # Calculated outputs are initial unknowns (FMI 2.0, 2.2.8): list them, in index order.
    structure = root.find("ModelStructure")
    for old in structure.findall("InitialUnknowns"):
        structure.remove(old)
    unknowns = ET.SubElement(structure, "InitialUnknowns")
    for index, element in enumerate(variables, start=1):
        spec = specs[element.get("name")]
        if spec.causality == "output" and spec.initial in ("approx", "calculated"):
            ET.SubElement(unknowns, "Unknown", index=str(index))
    if not len(unknowns):
        structure.remove(unknowns)
    _write_description(fmu, entries, root)


def _read_description(fmu: Path) -> tuple[list, ET.Element]:
    """Every archive entry of ``fmu`` (info, bytes) and its parsed modelDescription.xml."""
    with zipfile.ZipFile(fmu) as archive:
        entries = [(info, archive.read(info.filename)) for info in archive.infolist()]
    return entries, ET.fromstring(next(data for info, data in entries if info.filename == "modelDescription.xml"))


def _write_description(fmu: Path, entries: list, root: ET.Element, compression: int = zipfile.ZIP_STORED) -> None:
    """Rewrite ``fmu`` with ``entries`` and ``root`` (indented) as its modelDescription.xml, atomically."""
    ET.indent(root)
    text = ET.tostring(root, encoding="UTF-8", xml_declaration=True)
    rewritten = fmu.with_suffix(".tmp")
    with zipfile.ZipFile(rewritten, "w", compression) as archive:
        for info, data in entries:
            archive.writestr(info, text if info.filename == "modelDescription.xml" else data)
    rewritten.replace(fmu)


def _set_units_and_experiment(root: ET.Element, used_units: list[str], default_experiment: dict, order) -> None:
    """Replace ``root``'s UnitDefinitions (of ``used_units``, with display units) and DefaultExperiment.

    ``order``: the children of ``<fmiModelDescription>`` in the order of the
    FMI version's schema, where the two are inserted.
    """
    units = ET.Element("UnitDefinitions")
    for unit in sorted(set(used_units), key=list(UNITS).index):
        unit_element = ET.SubElement(units, "Unit", name=unit)
        ET.SubElement(unit_element, "BaseUnit", {key: str(UNITS[unit][key]) for key in _BASE_UNITS if key in UNITS[unit]})
        for display, (base, factor) in DISPLAY_UNITS.items():
            if base == unit:
                ET.SubElement(unit_element, "DisplayUnit", name=display, factor=_number(factor))
    experiment = ET.Element("DefaultExperiment", {key: _number(value) for key, value in default_experiment.items()})
    for old in root.findall("UnitDefinitions") + root.findall("DefaultExperiment"):
        root.remove(old)
    _insert(root, units, order)
    _insert(root, experiment, order)


def _insert(root: ET.Element, element: ET.Element, order=_ORDER) -> None:
    """Insert ``element`` among ``root``'s children at its place in the FMI schema's ``order``."""
    rank = order.index(element.tag)
    position = len(root)
    for i, child in enumerate(root):
        if child.tag in order and order.index(child.tag) > rank:
            position = i
            break
    root.insert(position, element)


def build_fmus(
    gearset: GearSet | None = None, out_dir: str | Path = DEFAULT_FMU_DIR, *, force: bool = False,
    frame_size: int = 1,
) -> BuiltFmus:
    """Build ``out_dir``/PlanetaryGearbox.fmu and RingSensor.fmu for ``gearset``.

    Each FMU's linux64 binary is the status shim over pythonfmu's
    (:func:`.status_shim.apply_status_shim`): invalid parameters end an
    instance with fmi2Error, not fmi2Fatal, and processes exit cleanly.

    Parameters
    ----------
    gearset : GearSet, optional
        Parameter start values (default: Table 1).
    out_dir : str or Path
    force : bool
        Rebuild even if nothing changed.  Otherwise an FMU whose sources, gear
        set, frame size, pythonfmu version and status shim are unchanged is kept.
    frame_size : int
        Samples per communication step K (-), fixed at build: K = 1 (default)
        gives today's scalar FMUs; K > 1 ``PlanetaryGearbox_K<K>.fmu`` and
        ``RingSensor_K<K>.fmu`` with frame variables ``name[k]`` (docs/fmu.md, 'Frames').

    Raises
    ------
    ConfigError
        If ``frame_size`` is not an integer >= 1.
    """
    built = _build_pair(gearset, out_dir, force, frame_size, FMU_SCRIPTS, _build_one)
    if frame_size == 1:  # OSP-IS files are named after the model, which FMUs of every K share: K = 1 only
        from .osp import write_model_descriptions

        write_model_descriptions(out_dir, ("PlanetaryGearbox", "RingSensor"), gearset)
    return built


def _build_pair(gearset, out_dir, force: bool, frame_size: int, scripts: dict, build_one) -> BuiltFmus:
    """Build the gearbox, then the sensor, from ``scripts`` (name -> slave script) with ``build_one``."""
    gearset = gearset or GearSet()
    out_dir = Path(out_dir)
    gearset_json = config_json(gearset)
    sources = _fmu_source_dir()
    paths = {name: build_one(name, sources / scripts[name], gearset_json, out_dir, force, frame_size)
             for name in ("PlanetaryGearbox", "RingSensor")}
    rebuilt = tuple(path.stem for path, new in paths.values() if new)
    return BuiltFmus(paths["PlanetaryGearbox"][0], paths["RingSensor"][0], rebuilt)
