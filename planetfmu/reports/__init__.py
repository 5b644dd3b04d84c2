"""Reports: the paper's figures and Table 3, and the analyses the paper lacks.

The paper reproduction is split by job: :mod:`.analysis` (runs, spectra,
lines and the Table 3 comparison, as plain data), :mod:`.figures` (the
figures, each with the data it plots), :mod:`.report` (``table3.csv`` and
``report.md``) and :mod:`.paper` (:func:`~.paper.run_paper`, which chains
them).

Imported only by the CLI and the study scripts (it needs matplotlib); FMUs
never bundle it.
"""
