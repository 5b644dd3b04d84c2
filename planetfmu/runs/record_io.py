"""Record files: CSV (text, read by fmpy and spreadsheets) or NPZ (binary, fast), chosen by extension.

``.csv``
    A header line of column names, then one row per sample, each value with
    15 significant digits (:func:`planetfmu.runs.csv_io.write_record_csv`).
``.npz``
    A numpy archive (``np.load``), uncompressed: one float64 array (K,) per
    column, bit for bit the record's values, plus ``metadata``, a 0-d string
    array holding one JSON object: the planetfmu version, the gear set
    (:func:`planetfmu.config.gearset_to_dict`), the sample rate (Hz), the
    coupling, antialias, the record length, the runner (``"library"`` or the
    co-simulation master), the column names and their units.

Both writers take the record chunk by chunk from an iterator, keep memory
bounded by one chunk, and write under a temporary name that is renamed when
the file is complete: a failed or interrupted run leaves no file behind.
"""

from __future__ import annotations

import json
import math
import shutil
import tempfile
import zipfile
from collections.abc import Iterable, Mapping
from contextlib import ExitStack
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from ..errors import InputError
from .csv_io import read_columns_csv, write_record_csv, written_then_renamed
from .record import Record

__all__ = [
    "FORMATS",
    "RecordFile",
    "column_unit",
    "read_record",
    "record_format",
    "record_metadata",
    "write_record",
    "write_record_npz",
]

FORMATS = (".csv", ".npz")
"""Accepted record file extensions; the extension chooses the format."""

METADATA_KEY = "metadata"
_FORMAT_NAME = "planetfmu record"
_FORMAT_VERSION = 1
_COPY_BUFFER = 1 << 20  # bytes per copy from a column file into the archive


def record_format(path: str | Path, option: str = "--out") -> str:
    """The format of a record file from its extension: ``"csv"`` or ``"npz"``.

    Parameters
    ----------
    path : str or Path
        Record file name.
    option : str
        Name of the parameter that gave ``path``, for the error message.

    Raises
    ------
    InputError
        If the extension is neither ``.csv`` nor ``.npz`` (case-insensitive).
    """
    suffix = Path(path).suffix.lower()
    if suffix not in FORMATS:
        raise InputError(
            f"{option} must name a .csv or .npz file (the extension chooses the format), got {str(path)!r}"
        )
    return suffix[1:]


def column_unit(name: str) -> str:
    """SI unit of a record column: ``"s"``, ``"m/s^2"``, ``"rad"``, ``"1/m"`` (``""`` if unknown)."""
    if name == "time":
        return "s"
    if name == "carrier_angle":
        return "rad"
    if name in ("signal", "ring_acc_x", "ring_acc_y", "ring_acc_fixed_x", "ring_acc_fixed_y") or name.startswith("v_"):
        return "m/s^2"
    if name.startswith("mf_"):
        return "1/m"
    return ""


def record_metadata(
    gearset,
    *,
    sample_rate: float,
    coupling: str,
    antialias: bool,
    duration: float | None = None,
    revolutions: float | None = None,
    runner: str = "library",
    input_file: str | None = None,
    frame_size: int = 1,
    communication_step: float | None = None,
    exact_speed: bool = False,
    input_interpolation: str = "hold",
) -> dict[str, Any]:
    """The run's description stored in an ``.npz`` record (JSON-serialisable).

    Parameters
    ----------
    gearset : GearSet
        Gear set of the run, stored as :func:`planetfmu.config.gearset_to_dict`.
    sample_rate : float
        Output sample rate fs (Hz).
    coupling : str
        What eq. (3) modulates (``"paper"`` or ``"per-planet"``).
    antialias : bool
        Anti-aliased acquisition (True) or point samples.
    duration : float, optional
        Requested record length (s), if given instead of revolutions.
    revolutions : float, optional
        Requested carrier revolutions, if given instead of a duration.
    runner : str
        ``"library"`` or the co-simulation master's name.
    input_file : str, optional
        The speed/torque input file, if any.
    frame_size : int
        Samples per communication step of the FMUs that made it (1 for the
        library and ordinary FMUs).
    communication_step : float, optional
        The co-simulation step (s) for frames; None otherwise.
    exact_speed : bool
        The run decomposed the model at every distinct speed instead of
        interpolating while the speed changed.
    input_interpolation : {"hold", "linear"}
        How the input file's rows were interpolated.

    The writer adds ``samples`` (K), ``duration_s`` (K / fs, s), ``columns``
    and ``units``.
    """
    from .. import __version__
    from ..config import gearset_to_dict

    return {
        "format": _FORMAT_NAME,
        "format_version": _FORMAT_VERSION,
        "planetfmu_version": __version__,
        "gearset": gearset_to_dict(gearset),
        "sample_rate_hz": float(sample_rate),
        "coupling": coupling,
        "antialias": bool(antialias),
        "requested_duration_s": None if duration is None else float(duration),
        "requested_revolutions": None if revolutions is None else float(revolutions),
        "runner": runner,
        "input_file": input_file,
        "frame_size": int(frame_size),
        "communication_step_s": None if communication_step is None else float(communication_step),
        "exact_speed": bool(exact_speed),
        "input_interpolation": input_interpolation,
    }


def write_record(
    path: str | Path, chunks: Iterable[Record], metadata: Mapping[str, Any] | None = None, *, option: str = "--out"
) -> int:
    """Write record chunks to ``path`` in the format its extension names; returns the number of rows.

    Parameters
    ----------
    path : str or Path
        ``*.csv`` or ``*.npz``.
    chunks : iterable of Record
        The record in chunks, as :func:`planetfmu.runs.batch.iter_simulation` yields them.
    metadata : mapping, optional
        Stored in an ``.npz`` (see :func:`record_metadata`); a CSV holds only its header.
    option : str
        Name of the parameter that gave ``path``, for error messages.

    Raises
    ------
    InputError
        If the extension is not accepted or the file cannot be written.
    """
    if record_format(path, option) == "npz":
        return write_record_npz(path, chunks, metadata)
    return write_record_csv(path, chunks)


def write_record_npz(path: str | Path, chunks: Iterable[Record], metadata: Mapping[str, Any] | None = None) -> int:
    """Write record chunks to an ``.npz`` archive as they arrive; returns the number of rows.

    Each chunk's columns are appended as raw float64 bytes to one temporary
    file per column (in a temporary folder next to ``path``); at the end each
    file is copied into the archive behind its ``.npy`` header, so memory
    stays bounded by one chunk whatever the record length.  ``metadata``
    (plus ``samples``, ``duration_s``, ``columns`` and ``units``) is stored
    as JSON in the entry ``metadata``.

    Raises
    ------
    InputError
        If ``path`` cannot be written.
    """
    path = Path(path)

    def cannot_write(error: OSError) -> InputError:
        return InputError(f"cannot write {str(path)!r}: {error.strerror or error}")

    names: list[str] = []
    rows = 0
    with written_then_renamed(path) as temp, ExitStack() as stack:
        try:
            folder = Path(stack.enter_context(tempfile.TemporaryDirectory(prefix=f".{path.name}.", dir=path.parent)))
        except OSError as error:
            raise cannot_write(error) from None
        with ExitStack() as files:
            handles = []
            for chunk in chunks:  # errors of the run itself propagate as they are
                columns = chunk.columns()
                try:
                    if not handles:
                        names = list(columns)
                        handles = [files.enter_context(open(folder / f"{i}.f8", "xb")) for i in range(len(names))]
                    elif list(columns) != names:
                        raise InputError(f"{str(path)!r}: a chunk has the columns {list(columns)}, the first had {names}")
                    for handle, values in zip(handles, columns.values()):
                        handle.write(np.ascontiguousarray(values, dtype="<f8").data)
                except OSError as error:
                    raise cannot_write(error) from None
                rows += chunk.time.size
        info = dict(metadata or {})
        info["samples"] = rows
        rate = info.get("sample_rate_hz")
        info["duration_s"] = rows / rate if isinstance(rate, (int, float)) and rate > 0 else None
        info["columns"] = names
        info["units"] = {name: column_unit(name) for name in names}
        header = {"descr": "<f8", "fortran_order": False, "shape": (rows,)}
        try:
            with zipfile.ZipFile(temp, "x", compression=zipfile.ZIP_STORED, allowZip64=True) as archive:
                for i, name in enumerate(names):
                    with archive.open(f"{name}.npy", "w", force_zip64=True) as entry, open(folder / f"{i}.f8", "rb") as source:
                        np.lib.format.write_array_header_1_0(entry, header)
                        shutil.copyfileobj(source, entry, _COPY_BUFFER)
                with archive.open(f"{METADATA_KEY}.npy", "w") as entry:
                    np.lib.format.write_array(entry, np.array(json.dumps(info)), allow_pickle=False)
        except OSError as error:
            raise cannot_write(error) from None
    return rows


@dataclass(frozen=True)
class RecordFile:
    """A record read back from a file.

    Attributes
    ----------
    columns : dict of str to ndarray (K,)
        Named float64 columns in file order (units as :func:`column_unit`).
    metadata : dict or None
        The run's description for an ``.npz`` (see :func:`record_metadata`); None for a CSV.
    """

    columns: dict[str, np.ndarray]
    metadata: dict[str, Any] | None

    @property
    def sample_rate(self) -> float:
        """fs (Hz): from the metadata, else from the time column ((K - 1) / (t_last - t_first))."""
        if self.metadata is not None:
            return float(self.metadata["sample_rate_hz"])
        time = self.columns["time"]
        return (time.size - 1) / (time[-1] - time[0])


def read_record(path: str | Path, required: Iterable[str] = (), *, option: str = "record") -> RecordFile:
    """Read a record file written by :func:`write_record` (``.csv`` or ``.npz``, by extension).

    Parameters
    ----------
    path : str or Path
        Record file.
    required : iterable of str
        Columns that must be present.
    option : str
        Name of the parameter that gave ``path``, for error messages.

    Raises
    ------
    InputError
        If the extension is not accepted, the file cannot be read, is not a
        record, or lacks a required column.
    """
    required = list(required)
    if record_format(path, option) == "csv":
        return RecordFile(read_columns_csv(path, required), None)
    path = Path(path)
    where = repr(str(path))
    try:
        loaded = np.load(path, allow_pickle=False)
        if not isinstance(loaded, np.lib.npyio.NpzFile):  # a bare .npy array under an .npz name
            raise InputError(f"{where} is not a planetfmu .npz record: it holds one array, not an archive")
        with loaded as archive:
            if METADATA_KEY not in archive.files:
                raise InputError(f"{where} is not a planetfmu .npz record: it holds no '{METADATA_KEY}'")
            metadata = json.loads(str(archive[METADATA_KEY][()]))
            names = metadata.get("columns") if isinstance(metadata, dict) else None
            if not (isinstance(names, list) and all(isinstance(name, str) for name in names)):
                raise InputError(f"{where}: its metadata must list the column names under 'columns'")
            absent = [name for name in names if name not in archive.files]
            if absent:
                raise InputError(f"{where}: the metadata names the column(s) {', '.join(absent)}, which the file lacks")
            columns = {name: archive[name] for name in names}
    except InputError:
        raise  # already says what is wrong (InputError is a ValueError: keep it from the clause below)
    except OSError as error:
        raise InputError(f"cannot read {where}: {error.strerror or error}") from None
    except (ValueError, zipfile.BadZipFile, EOFError) as error:  # incl. json.JSONDecodeError
        raise InputError(f"{where} is not a planetfmu .npz record: {error}") from None
    sizes = {values.size for values in columns.values()}
    for name, values in columns.items():
        if values.dtype != np.float64 or values.ndim != 1:
            raise InputError(f"{where}: column {name!r} must be a float64 array (K,), got {values.dtype} {values.shape}")
    if len(sizes) > 1:
        raise InputError(f"{where}: the columns must have equal lengths, got {sorted(sizes)}")
    rate = metadata.get("sample_rate_hz")
    if isinstance(rate, bool) or not (isinstance(rate, (int, float)) and math.isfinite(rate) and rate > 0):
        raise InputError(f"{where}: its metadata 'sample_rate_hz' must be a finite number > 0 Hz, got {rate!r}")
    missing = [name for name in required if name not in columns]
    if missing:
        raise InputError(f"{where} lacks the column(s) {', '.join(missing)}")
    return RecordFile(columns, metadata)
