"""Reproduce the paper's figures 2, 5, 7 and 9-15 and its Table 3 (Graja et al.).

:func:`run_paper` chains the three steps, each in its own module:

* :mod:`.analysis` runs the engine (or an FMU master) once and derives both
  transducer couplings, their spectra, lines and the Table 3 comparison;
* :mod:`.figures` draws each figure from that analysis;
* :mod:`.report` writes ``table3.csv`` and ``report.md``.
"""

from __future__ import annotations

import sys
from pathlib import Path

from tqdm import tqdm

from ..config import GearSet
from ..runs.batch import simulate
from ..signals.sensor import COUPLINGS
from .analysis import PAPER_TABLE3, analyse, table3_rows
from .figures import FIGURES
from .report import write_report, write_table3_csv

__all__ = ["run_paper", "PAPER_TABLE3"]


def run_paper(
    out_dir,
    gearset=None,
    *,
    progress=True,
    sample_rate=50e3,
    revolutions=16.0,
    runner=None,
    source="the planetfmu library (planetfmu.simulate)",
) -> dict:
    """Simulate the paper's gear set and write its figures, Table 3 and a report.

    Parameters
    ----------
    out_dir : str or Path
        Output directory (created if missing).
    gearset : GearSet, optional
        Gear set; default the paper's Table 1 (``GearSet()``).
    progress : bool
        Show a tqdm progress bar over the steps on stderr.
    sample_rate : float
        Output sample rate (Hz), default the paper's 50 kHz.
    revolutions : float
        Record length in carrier revolutions (-); the spectrum uses the whole ones.
    runner : callable, optional
        ``runner(gearset, revolutions=, sample_rate=, coupling=, progress=)``
        returning a :class:`~planetfmu.runs.record.Record`; default
        :func:`~planetfmu.runs.batch.simulate`.  The CLI passes the FMU master.
    source : str
        What ``runner`` is, for the report.

    Returns
    -------
    dict
        ``figures`` (list of Path), ``table`` and ``report`` (Path), ``lines``
        (coupling -> list of :class:`~planetfmu.signals.spectrum.Line`, harmonics 1-3,
        m = -12..12), ``records`` (coupling -> :class:`~planetfmu.runs.record.Record`),
        ``analysis`` (the :class:`~.analysis.PaperAnalysis`), ``plots``
        (file name -> :class:`~.figures.PaperFigure`, with the plotted data)
        and ``table_rows`` (the :class:`~.analysis.Table3Row` written).
    """
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    gearset = GearSet() if gearset is None else gearset
    figures: list[Path] = []
    plots = {}
    with tqdm(total=len(FIGURES) + 3, desc="paper", unit="step", file=sys.stderr, disable=not progress) as bar:
        bar.set_postfix_str("simulate")
        analysis = analyse(gearset, sample_rate=sample_rate, revolutions=revolutions, progress=progress,
                           runner=runner or simulate, source=source)
        bar.update()
        for draw in FIGURES:
            bar.set_postfix_str(draw.__name__)
            plot = draw(analysis)
            plot.save(out / plot.name)
            figures.append(out / plot.name)
            plots[plot.name] = plot
            bar.update()
        bar.set_postfix_str("table3.csv")
        rows = table3_rows(analysis)
        table = write_table3_csv(rows, out / "table3.csv")
        bar.update()
        bar.set_postfix_str("report.md")
        report = write_report(analysis, figures, out / "report.md")
        bar.update()
    return {
        "figures": figures,
        "table": table,
        "report": report,
        "lines": {c: list(analysis.lines[c].values()) for c in COUPLINGS},
        "records": dict(analysis.records),
        "analysis": analysis,
        "plots": plots,
        "table_rows": rows,
    }
