"""Co-simulation masters: the FMU chain (gearbox, then sensor) under three engines.

Each master module offers ``iter_run(gearset, **options)`` (the record in
chunks) and ``run(gearset, **options)`` (the whole
:class:`~planetfmu.runs.record.Record`), with the options of
:func:`planetfmu.runs.batch.iter_simulation`:

* :mod:`.fmpy_master`: fmpy's ``FMU2Slave``, Gauss-Seidel (the reference);
* :mod:`.libcosim_master`: the Open Simulation Platform's libcosim, Jacobi;
* :mod:`.ssp_master`: fmpy's SSP runner, Jacobi.

:func:`cosimulate` and :func:`iter_cosimulation` pick one by name.  Each
master aligns its record to the batch record's time convention (docs/time.md),
so all of them compare column by column with ``planetfmu simulate``.
fmpy and libcosimpy are imported only when a master runs.
"""

from __future__ import annotations

import importlib
from collections.abc import Iterator

from ..config import GearSet
from ..errors import InputError
from ..runs.record import Record

__all__ = ["MASTERS", "cosimulate", "iter_cosimulation"]

MASTERS = ("fmpy", "libcosim")
_MODULES = {"fmpy": "fmpy_master", "libcosim": "libcosim_master", "ssp": "ssp_master"}


def _module(master: str):
    if master not in MASTERS:
        raise InputError(f"master must be one of {', '.join(MASTERS)}, got {master!r}")
    return importlib.import_module(f".{_MODULES[master]}", __name__)


def iter_cosimulation(gearset: GearSet, *, master: str = "fmpy", **options) -> Iterator[Record]:
    """The record of the FMU chain under ``master``, in chunks; options of the master's ``iter_run``."""
    return _module(master).iter_run(gearset, **options)


def cosimulate(gearset: GearSet, *, master: str = "fmpy", **options) -> Record:
    """The whole record of the FMU chain under ``master``; options of the master's ``iter_run``."""
    return Record.concatenate(list(iter_cosimulation(gearset, master=master, **options)))
