"""Build the drivetrain FMUs (Motor, Shaft, Load) with the project's FMI 2 build and their OSP descriptions.

Each FMU bundles the library like the gearbox and sensor FMUs
(:func:`.build._bundled_build`: a private copy under a unique package name,
rebuilt only when a source or pythonfmu changed), gets its description
completed from :mod:`.drivetrain_variables` (units, bounds, default
experiment, initial unknowns) and the status shim; beside it the build
writes ``<name>_OspModelDescription.xml`` (:mod:`.osp`).
"""

from __future__ import annotations

from pathlib import Path

from . import DEFAULT_FMU_DIR
from .build import _build_one, _fmu_source_dir
from .drivetrain_variables import DRIVETRAIN_FMUS, drivetrain_declarations
from .osp import write_model_descriptions

__all__ = ["DRIVETRAIN_SCRIPTS", "build_drivetrain_fmus"]

DRIVETRAIN_SCRIPTS = {"Motor": "motor.py", "Shaft": "shaft.py", "Load": "load.py"}
_NO_GEAR_SET = "{}"  # the drivetrain FMUs need no gear set; their resources carry an empty one


def build_drivetrain_fmus(out_dir: str | Path = DEFAULT_FMU_DIR, force: bool = False) -> dict[str, tuple[Path, bool]]:
    """Build ``out_dir``/Motor.fmu, Shaft.fmu and Load.fmu and write their OSP model descriptions beside them.

    Parameters
    ----------
    out_dir : str or Path
    force : bool
        Rebuild even if nothing changed.

    Returns
    -------
    dict
        FMU name -> (path, rebuilt now).
    """
    out_dir = Path(out_dir)
    sources = _fmu_source_dir()
    built = {
        name: _build_one(name, sources / DRIVETRAIN_SCRIPTS[name], _NO_GEAR_SET, out_dir, force,
                         declared=drivetrain_declarations(name))
        for name in DRIVETRAIN_FMUS
    }
    write_model_descriptions(out_dir, DRIVETRAIN_FMUS)
    return built
