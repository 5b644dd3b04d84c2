"""The package layout: layers import only earlier layers, and the physics needs no FMI tool.

The layers follow the data flow (planetfmu/__init__.py): configuration ->
dynamics -> signals -> runs -> drivetrain -> fmi -> masters -> reports -> sweep -> cli.  A module may
import its own layer and the layers before it; a later import would hide a
cycle in the architecture.
"""

from __future__ import annotations

import ast
import subprocess
import sys
import zipfile
from pathlib import Path

import pytest

PACKAGE = Path(__file__).resolve().parent.parent / "planetfmu"
LAYERS = ["errors", "_lazy", "config", "dynamics", "signals", "runs", "drivetrain", "fmi", "masters", "reports", "sweep", "cli"]


def _layer(module: str) -> str:
    """The layer of ``module``, a dotted name relative to planetfmu ('' is the package itself)."""
    head = module.split(".")[0]
    return head if head in LAYERS else "__init__"


def _imports(path: Path):
    """(line, module relative to planetfmu) of every relative import in ``path``."""
    parts = path.relative_to(PACKAGE).with_suffix("").parts
    package = list(parts[:-1]) if parts[-1] != "__init__" else list(parts[:-1])
    tree = ast.parse(path.read_text(encoding="utf-8"))
    for node in ast.walk(tree):
        if isinstance(node, ast.ImportFrom) and node.level:
            base = package[: len(package) - (node.level - 1)]
            target = ".".join(base + ([node.module] if node.module else []))
            yield node.lineno, target
        elif isinstance(node, ast.Call) and getattr(node.func, "attr", "") == "import_module" and len(node.args) == 2:
            relative = node.args[0]
            if isinstance(relative, ast.Constant) and isinstance(relative.value, str) and relative.value.startswith("."):
                yield node.lineno, ".".join(package + [relative.value.lstrip(".")])


def test_layers_import_only_earlier_layers():
    wrong = []
    for path in sorted(PACKAGE.rglob("*.py")):
        own = _layer(".".join(path.relative_to(PACKAGE).with_suffix("").parts))
        if own == "__init__":
            continue  # the package's own __init__ re-exports every layer (lazily)
        for line, target in _imports(path):
            layer = _layer(target)
            if layer != "__init__" and LAYERS.index(layer) > LAYERS.index(own):
                wrong.append(f"{path.relative_to(PACKAGE)}:{line} ({own}) imports {target} ({layer})")
    assert not wrong, "\n".join(wrong)


def test_the_library_needs_no_fmi_tool_or_plotting():
    # What an FMU bundles and a user imports for physics must not pull in
    # pythonfmu, fmpy, libcosimpy or matplotlib.
    code = (
        "import sys, planetfmu as pf, planetfmu.runs.batch, planetfmu.runs.stream, planetfmu.fmi.variables\n"
        "pf.simulate(pf.GearSet(), duration=0.001)\n"
        "print(sorted(m for m in sys.modules if m.split('.')[0] in ('pythonfmu', 'fmpy', 'libcosimpy', 'matplotlib')))"
    )
    result = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert result.stdout.strip() == "[]"


def test_importing_the_package_defers_scipy():
    # `planetfmu info` and `import planetfmu` need no linear algebra or filters.
    code = "import sys, planetfmu, planetfmu.config; print('scipy' in sys.modules)"
    result = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert result.stdout.strip() == "False"


@pytest.fixture(scope="module")
def built_gearbox(tmp_path_factory):
    from planetfmu.config import GearSet
    from planetfmu.fmi.build import build_fmus

    return build_fmus(GearSet(), tmp_path_factory.mktemp("layout_fmus")).gearbox


def test_fmus_bundle_whole_layers_up_to_fmi(built_gearbox):
    with zipfile.ZipFile(built_gearbox) as archive:
        names = archive.namelist()
    bundled = {Path(n).parts[2] for n in names if n.startswith("resources/planetfmu_") and len(Path(n).parts) > 3}
    assert bundled == {"config", "dynamics", "signals", "runs", "drivetrain", "fmi"}  # build._BUNDLED_PACKAGES
    # Every source file of those layers is in, so nothing depends on a hand-kept list.
    for layer in ("config", "dynamics", "signals", "runs", "drivetrain", "fmi"):
        for source in (PACKAGE / layer).glob("*.py"):
            assert any(n.endswith(f"/{layer}/{source.name}") for n in names), f"{layer}/{source.name}"


def test_every_public_name_exists():
    # A stale __all__ entry breaks `from module import *` and the docs it feeds.
    import importlib

    missing = []
    for path in sorted(PACKAGE.rglob("*.py")):
        parts = path.relative_to(PACKAGE.parent).with_suffix("").parts
        name = ".".join(parts[:-1] if parts[-1] == "__init__" else parts)
        module = importlib.import_module(name)
        missing += [f"{name}.{entry}" for entry in getattr(module, "__all__", ()) if not hasattr(module, entry)]
    assert not missing, missing


def test_the_command_line_starts_without_numpy_or_scipy():
    # `planetfmu info` is a start-up-time command: it needs only the config
    # and kinematics (benchmarks/startup.py measures it).
    code = "import sys, planetfmu.cli; print(sorted(m for m in ('numpy', 'scipy') if m in sys.modules))"
    result = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert result.stdout.strip() == "[]"
