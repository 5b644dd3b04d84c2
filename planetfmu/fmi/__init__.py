"""FMI: the FMUs' interfaces, their build, and system descriptions for other masters.

* :mod:`.variables`: the variable lists of both FMUs, as data, and parameters back to a gear set;
* :mod:`.build`: building the FMUs with pythonfmu (imported only when building);
* :mod:`.system_files`: OSP system structures and SSP packages of the FMU chain.

The slaves themselves live in ``fmu_src/`` and only translate FMI variables
into calls of this library (docs/fmu.md).
"""

from pathlib import Path

__all__ = ["DEFAULT_FMU_DIR"]

DEFAULT_FMU_DIR = Path("build") / "fmus"  # where build-fmus writes and the masters look, relative to the working folder
