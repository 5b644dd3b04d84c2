"""Co-simulation masters: the FMU chain (gearbox, then sensor) under three engines.

Each master module offers ``iter_run(gearset, **options)``, the
:class:`~planetfmu.runs.record.Record` in chunks, with the options of
:func:`planetfmu.runs.batch.iter_simulation`; :func:`cosimulate` joins the
chunks of any of them:

* :mod:`.fmpy_master`: fmpy's ``FMU2Slave``, Gauss-Seidel (the reference);
* :mod:`.libcosim_master`: the Open Simulation Platform's libcosim, Jacobi;
* :mod:`.ssp_master`: fmpy's SSP runner, Jacobi.

:func:`cosimulate` and :func:`iter_cosimulation` pick one by name from
:data:`MASTERS`.  Each master reads the acquisition delay from the gearbox FMU,
aligns its record to the batch record's time convention (docs/time.md) and
builds it with :func:`.records.record_from_outputs`, so all of them compare column by
column with ``planetfmu simulate`` (the SSP master without anti-aliasing from
the second sample on: fmpy's runner never shows the first).
fmpy and libcosimpy are imported only when a master runs.
"""

from __future__ import annotations

import importlib
from collections.abc import Iterator
from typing import TYPE_CHECKING

from ..config import GearSet
from ..errors import InputError

if TYPE_CHECKING:  # the record module loads numpy; the CLI reads MASTERS without it
    from ..runs.record import Record

__all__ = ["MASTERS", "cosimulate", "iter_cosimulation"]

MASTERS = ("fmpy", "libcosim", "ssp")  # the names cosimulate() and the CLI accept
_MODULES = {"fmpy": "fmpy_master", "libcosim": "libcosim_master", "ssp": "ssp_master"}


def _module(master: str):
    if master not in MASTERS:
        raise InputError(f"master must be one of {', '.join(MASTERS)}, got {master!r}")
    return importlib.import_module(f".{_MODULES[master]}", __name__)


def iter_cosimulation(gearset: GearSet, *, master: str = "fmpy", **options) -> Iterator[Record]:
    """The record of the FMU chain under ``master``, in chunks.

    Parameters
    ----------
    gearset : GearSet
    master : {"fmpy", "libcosim", "ssp"}
        One of :data:`MASTERS`.
    **options
        Options of the master's ``iter_run``.

    Returns
    -------
    iterator of Record

    Raises
    ------
    InputError
        If ``master`` is not one of :data:`MASTERS`; the master's own errors
        (see its ``iter_run``) arise while iterating.
    """
    return _module(master).iter_run(gearset, **options)


def cosimulate(gearset: GearSet, *, master: str = "fmpy", **options) -> Record:
    """The whole record of the FMU chain under ``master``; arguments as :func:`iter_cosimulation`.

    Returns
    -------
    Record

    Raises
    ------
    InputError, FmuError
        See :func:`iter_cosimulation` and the master's ``iter_run``.
    """
    from ..runs.record import Record

    return Record.concatenate(list(iter_cosimulation(gearset, master=master, **options)))
