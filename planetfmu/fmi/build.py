"""Build the PlanetaryGearbox and RingSensor FMUs with pythonfmu.

Each FMU bundles its slave script from ``fmu_src/`` and a private copy of the
physics modules of planetfmu under a unique package name
(``planetfmu_<fmu>_<digest>``), so that it runs in any Python host with numpy
and scipy, and two FMUs (or two builds) loaded in one process never share or
shadow each other's modules.  The digest covers the sources, the build-time
gear set and the pythonfmu version: an FMU is rebuilt only when one changed.
"""

from __future__ import annotations

import hashlib
import importlib.util
import re
import shutil
import tempfile
import zipfile
from dataclasses import dataclass
from pathlib import Path

from ..config import GearSet
from ..errors import InputError
from .variables import CONFIG_FILE, config_json

__all__ = ["FMU_SCRIPTS", "build_fmus", "build_fmu", "BuiltFmus", "DEFAULT_FMU_DIR"]

DEFAULT_FMU_DIR = Path("build") / "fmus"
FMU_SCRIPTS = {"PlanetaryGearbox": "planetary_gearbox.py", "RingSensor": "ring_sensor.py"}
# What an FMU bundles: the library's layers up to its FMI interface, whole
# subpackages; never the masters, reports or CLI (they need fmpy, matplotlib).
_BUNDLED_PACKAGES = ("config", "dynamics", "signals", "runs", "fmi")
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


def _digest(name: str, script: str, config: str) -> str:
    import pythonfmu

    library = Path(__file__).resolve().parent.parent
    h = hashlib.sha256()
    for part in (name, script, config, pythonfmu.__version__):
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


def build_fmu(script_path: str | Path, name: str, gearset: GearSet, out_dir: str | Path, *, force: bool = False) -> tuple[Path, bool]:
    """Build ``out_dir``/``name``.fmu from one slave script; returns (path, rebuilt).

    The script must import planetfmu through its ``LIBRARY = "planetfmu"``
    line, which the build points at the bundled copy.
    """
    return _build_one(name, Path(script_path), config_json(gearset), Path(out_dir), force)


def _build_one(name: str, script_path: Path, gearset_json: str, out_dir: Path, force: bool) -> tuple[Path, bool]:
    from pythonfmu import FmuBuilder

    script = script_path.read_text(encoding="utf-8")
    tag = _digest(name, script, gearset_json)
    package = f"planetfmu_{name.lower()}_{tag}"
    module = f"{script_path.stem}_{tag}"
    target = out_dir / f"{name}.fmu"
    if not force and target.exists() and _bundled_module(target) == module:
        return target, False
    if not _LIBRARY_LINE.search(script):
        raise InputError(f"{script_path} lacks its LIBRARY line")
    with tempfile.TemporaryDirectory(prefix="planetfmu_build_") as staging:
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
        out_dir.mkdir(parents=True, exist_ok=True)
        FmuBuilder.build_FMU(
            script_path,
            dest=target,
            project_files=[library, config],
            canGetAndSetFMUstate=True,
            canSerializeFMUstate=True,
        )
    return target, True


def build_fmus(gearset: GearSet | None = None, out_dir: str | Path = DEFAULT_FMU_DIR, *, force: bool = False) -> BuiltFmus:
    """Build ``out_dir``/PlanetaryGearbox.fmu and RingSensor.fmu for ``gearset``.

    Parameter start values come from ``gearset`` (default: Table 1).  An FMU
    whose sources, gear set and pythonfmu version are unchanged is kept.
    """
    gearset = gearset or GearSet()
    out_dir = Path(out_dir)
    gearset_json = config_json(gearset)
    sources = _fmu_source_dir()
    gearbox, new_gearbox = _build_one("PlanetaryGearbox", sources / FMU_SCRIPTS["PlanetaryGearbox"], gearset_json, out_dir, force)
    sensor, new_sensor = _build_one("RingSensor", sources / FMU_SCRIPTS["RingSensor"], gearset_json, out_dir, force)
    rebuilt = tuple(n for n, new in (("PlanetaryGearbox", new_gearbox), ("RingSensor", new_sensor)) if new)
    return BuiltFmus(gearbox, sensor, rebuilt)
