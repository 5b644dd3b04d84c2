"""CSV files of records: writing in chunks and reading back."""

from __future__ import annotations

import csv
from collections.abc import Iterable
from pathlib import Path

import numpy as np

from ..errors import InputError
from .record import Record

__all__ = ["write_record_csv", "read_columns_csv", "write_rows_csv"]

_FORMAT = "%.15g"  # 15 significant digits: far below any tolerance the tests use


def write_record_csv(path: str | Path, chunks: Iterable[Record]) -> int:
    """Write record chunks to ``path`` as they arrive; returns the number of rows.

    Columns: time, signal, ring_acc_x, ring_acc_y, carrier_angle, v_1..v_N,
    mf_1..mf_N.  Memory stays bounded by one chunk.
    """
    path = Path(path)
    rows = 0
    try:
        handle = path.open("w", encoding="utf-8", newline="")
    except OSError as error:
        raise InputError(f"cannot write {str(path)!r}: {error.strerror or error}") from None
    try:
        with handle:
            for chunk in chunks:  # errors of the run itself propagate as they are
                columns = chunk.columns()
                try:
                    if rows == 0:
                        handle.write(",".join(columns) + "\n")
                    np.savetxt(handle, np.column_stack(list(columns.values())), fmt=_FORMAT, delimiter=",")
                except OSError as error:
                    raise InputError(f"cannot write {str(path)!r}: {error.strerror or error}") from None
                rows += chunk.time.size
    except BaseException:
        path.unlink(missing_ok=True)  # no half-written record left behind
        raise
    return rows


def read_columns_csv(path: str | Path, required: Iterable[str] = ()) -> dict[str, np.ndarray]:
    """Read a numeric CSV with a header into named columns.

    Raises
    ------
    InputError
        If the file cannot be read, is not numeric, or lacks a required column.
    """
    path = Path(path)
    try:
        with path.open(encoding="utf-8", newline="") as handle:
            header = next(csv.reader(handle), None)
            if not header:
                raise InputError(f"{str(path)!r} is empty")
            data = np.loadtxt(handle, delimiter=",", ndmin=2)
    except OSError as error:
        raise InputError(f"cannot read {str(path)!r}: {error.strerror or error}") from None
    except ValueError as error:
        raise InputError(f"{str(path)!r} is not a numeric CSV: {error}") from None
    header = [name.strip() for name in header]
    if data.shape[1] != len(header):
        raise InputError(f"{str(path)!r}: {len(header)} header names but {data.shape[1]} columns")
    missing = [name for name in required if name not in header]
    if missing:
        raise InputError(f"{str(path)!r} lacks the column(s) {', '.join(missing)}")
    return {name: data[:, i] for i, name in enumerate(header)}


def write_rows_csv(path: str | Path, rows: list[dict], columns: Iterable[str]) -> None:
    """Write a list of dicts as CSV with the given column order."""
    path = Path(path)
    try:
        with path.open("w", encoding="utf-8", newline="") as handle:
            writer = csv.DictWriter(handle, fieldnames=list(columns), extrasaction="ignore")
            writer.writeheader()
            writer.writerows(rows)
    except OSError as error:
        raise InputError(f"cannot write {str(path)!r}: {error.strerror or error}") from None
