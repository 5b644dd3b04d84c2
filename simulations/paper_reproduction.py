"""The paper's figures, Table 3 and report, produced through the FMUs (the main job).

    python simulations/paper_reproduction.py [OUT_DIR]
"""

from __future__ import annotations

import sys

from planetfmu.config import GearSet
from planetfmu.masters import cosimulate
from planetfmu.fmi.build import DEFAULT_FMU_DIR
from planetfmu.reports.paper import run_paper


def run(out_dir="results", *, revolutions=16.0, fmu_dir=DEFAULT_FMU_DIR, gearset=None, progress=True) -> dict:
    """Write the reproduction into ``out_dir``, with the record produced by the FMUs under the fmpy master.

    Parameters
    ----------
    out_dir : str or Path
        Output directory (created if missing).
    revolutions : float
        Record length in carrier revolutions (-).
    fmu_dir : str or Path
        Where the FMUs are (built if missing or stale).
    gearset : GearSet, optional
        Default the paper's Table 1.
    progress : bool
        Show progress bars on stderr.

    Returns
    -------
    dict
        :func:`planetfmu.reports.paper.run_paper`'s result.
    """

    def through_fmus(gs, **options):
        return cosimulate(gs, fmu_dir=fmu_dir, **options)

    return run_paper(
        out_dir,
        gearset or GearSet(),
        progress=progress,
        revolutions=revolutions,
        runner=through_fmus,
        source="the FMUs PlanetaryGearbox and RingSensor under the fmpy master (simulations/paper_reproduction.py)",
    )


if __name__ == "__main__":
    result = run(sys.argv[1] if len(sys.argv) > 1 else "results")
    print(result["report"])
