"""The dataset: one Zarr (v3) store that ``xarray.open_zarr`` reads.

Layout::

    dimensions  record (one per plan record), time (the longest record's
                samples), planet (1..N, only with per-planet channels)
    channels    signal, ring_acc_x, ... over (record, time) [and planet],
                float64, chunks of one record by TIME_CHUNK samples;
                NaN past a record's own length and in unwritten records
    coordinates time (s); on record: every swept key by its dotted name,
                the labels input_speed_rpm, input_torque_nm, sensor_angle_deg,
                fault_member, fault_tooth, fault_kind, fault_severity,
                fault_planet, fault_extent, fault_flank (fault2_... for a
                second fault), samples, seed, and the state written by the
                workers: status (0 pending, 1 complete, 2 failed), failure
                (the reason), noise_rms (m/s^2)
    attributes  format, planetfmu_version, plan (JSON), plan_digest,
                base_config (JSON), sample_rate, coupling, antialias,
                duration or revolutions, channels

The store is made under a temporary name and renamed when its layout is
written, so a path either holds a whole layout or nothing.  ``status``,
``failure`` and ``noise_rms`` are chunked one value per record, so every
worker writes its own chunks only.
"""

from __future__ import annotations

import json
import math
import os
import shutil
import warnings
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from .. import __version__
from ..config import DEG, RPM
from ..config.schema import gearset_from_dict
from ..errors import InputError
from ..runs.defaults import DEFAULT_REVOLUTIONS
from .compute import COMPLETE, FAILED, PENDING
from .expand import RecordSpec, fault_labels
from .plan import PLANET_CHANNELS, Plan

__all__ = ["FORMAT", "TIME_CHUNK", "UNITS", "create_store", "check_store", "read_status", "record_config",
           "simulate_command", "config_toml", "Layout", "plan_layout"]

FORMAT = "planetfmu sweep"
FORMAT_VERSION = 1
TIME_CHUNK = 65536
"""Samples per store chunk along time (1.3 s at 50 kHz; 0.5 MB per channel)."""

UNITS = {
    "signal": "m/s^2", "ring_acc_x": "m/s^2", "ring_acc_y": "m/s^2", "carrier_angle": "rad",
    "input_speed": "rad/s", "input_torque": "N*m", "tacho": "1", "v": "m/s^2", "mf": "1/m",
    "sun_mesh_force": "N", "ring_mesh_force": "N", "time": "s", "input_speed_rpm": "rpm",
    "sensor_angle_deg": "deg", "input_torque_nm": "N*m", "noise_rms": "m/s^2", "samples": "1",
}


@dataclass(frozen=True)
class Layout:
    """Sizes and labels of a plan's store: samples per record, the time dimension, planets, labels."""

    samples: np.ndarray
    time_samples: int
    time_chunk: int
    planets: int
    labels: dict[str, np.ndarray]


def plan_layout(plan: Plan, specs: Sequence[RecordSpec]) -> Layout:
    """The store's layout for a plan whose records passed the checks."""
    from ..runs.batch import record_length

    run = plan.run
    gearsets = [gearset_from_dict(spec.config) for spec in specs]
    samples = np.array([
        record_length(gs, duration=run.duration, revolutions=run.revolutions, sample_rate=run.sample_rate)
        for gs in gearsets
    ], dtype=np.int64)
    slots = max([len(spec.config.get("fault", [])) for spec in specs] + [1])
    rows = []
    for spec, gs in zip(specs, gearsets):
        row = {key: spec.values[key] for key in plan.swept_keys}
        # The values as written in the plan (exact), else the gear set's defaults in the file's units.
        row.update(input_speed_rpm=_given(spec.config, "operation", "input_speed_rpm", gs.operation.input_speed / RPM),
                   input_torque_nm=_given(spec.config, "operation", "input_torque", gs.operation.input_torque),
                   sensor_angle_deg=_given(spec.config, "sensor", "angle", gs.sensor.angle / DEG))
        row.update(fault_labels(spec.config, slots))
        row["seed"] = spec.seed
        rows.append(row)
    labels = {key: _column([row[key] for row in rows]) for key in rows[0]}
    time_samples = int(samples.max())
    return Layout(samples=samples, time_samples=time_samples, time_chunk=min(TIME_CHUNK, time_samples),
                  planets=gearsets[0].geometry.planets, labels=labels)


def _given(config: dict, section: str, key: str, default: float) -> float:
    value = config.get(section, {}).get(key) if isinstance(config.get(section), dict) else None
    return float(value) if value is not None else float(default)


def _column(values: list) -> np.ndarray:
    if all(isinstance(v, str) for v in values):
        return np.array(values, dtype=object)  # variable-length strings
    if all(isinstance(v, (int, np.integer)) and not isinstance(v, bool) for v in values):
        return np.array(values, dtype=np.int64)
    return np.array(values, dtype=np.float64)


def _attrs(plan: Plan) -> dict[str, Any]:
    run = plan.run
    return {
        "format": FORMAT,
        "format_version": FORMAT_VERSION,
        "planetfmu_version": __version__,
        "plan": plan.to_json(),
        "plan_digest": plan.digest,
        "base_config": json.dumps(plan.base, sort_keys=True),
        "sample_rate": run.sample_rate,
        "coupling": run.coupling,
        "antialias": int(run.antialias),
        "duration": run.duration if run.duration is not None else "",
        "revolutions": run.revolutions if run.revolutions is not None else ("" if run.duration else DEFAULT_REVOLUTIONS),
        "channels": list(run.channels),
        "noise": json.dumps(plan.as_dict()["noise"]),
    }


def create_store(path: str | Path, plan: Plan, specs: Sequence[RecordSpec], layout: Layout,
                 before_publish: Callable[[], None] | None = None) -> None:
    """Write the store's layout (coordinates, attributes, empty channels) at ``path``, which must not exist.

    ``before_publish`` runs once the layout is written under its temporary
    name; if it raises, nothing appears at ``path``.
    """
    import dask.array as da
    import xarray as xr

    path = Path(path)
    n, t, tc = len(specs), layout.time_samples, layout.time_chunk
    coords: dict[str, Any] = {
        "record": np.arange(n, dtype=np.int64),
        "time": np.arange(t) / plan.run.sample_rate,
        "samples": ("record", layout.samples),
        # Dask-backed, so only their layout is written now; unwritten chunks read
        # as the fill values (0 = PENDING, "", NaN): no file per record until a worker writes.
        "status": ("record", da.full(n, PENDING, dtype=np.int8, chunks=1)),
        "failure": ("record", da.full(n, "", dtype=np.dtypes.StringDType(), chunks=1)),
    }
    coords.update({key: ("record", values) for key, values in layout.labels.items()})
    if plan.noise is not None:
        coords["noise_rms"] = ("record", da.full(n, math.nan, chunks=1))
    encoding: dict[str, dict] = {name: {"chunks": (1,)} for name in ("status", "failure", "noise_rms") if name in coords}
    encoding["time"] = {"chunks": (tc,)}
    data = {}
    for name in plan.run.channels:
        if name in PLANET_CHANNELS:
            coords.setdefault("planet", np.arange(1, layout.planets + 1))
            data[name] = (("record", "time", "planet"), da.full((n, t, layout.planets), np.nan, chunks=(1, tc, -1)))
            encoding[name] = {"chunks": (1, tc, layout.planets)}
        else:
            data[name] = (("record", "time"), da.full((n, t), np.nan, chunks=(1, tc)))
            encoding[name] = {"chunks": (1, tc)}
    ds = xr.Dataset(data, coords=coords, attrs=_attrs(plan))
    for name, variable in ds.variables.items():
        if name in UNITS:
            variable.attrs["units"] = UNITS[name]
    ds["status"].attrs["flag_values"] = [PENDING, COMPLETE, FAILED]
    ds["status"].attrs["flag_meanings"] = "pending complete failed"
    partial = path.with_name(f".{path.name}.partial-{os.getpid()}")
    shutil.rmtree(partial, ignore_errors=True)
    try:
        with warnings.catch_warnings():  # zarr notes that v3 consolidated metadata is its own extension
            warnings.filterwarnings("ignore", message="Consolidated metadata", category=UserWarning)
            ds.to_zarr(partial, mode="w-", compute=False, encoding=encoding, zarr_format=3, consolidated=True)
        if before_publish is not None:
            before_publish()
        os.replace(partial, path)
    finally:
        shutil.rmtree(partial, ignore_errors=True)


def check_store(path: str | Path, plan: Plan) -> bool:
    """Whether ``path`` holds this plan's store (True) or nothing yet (False).

    Raises
    ------
    InputError
        If ``path`` holds anything else: another plan's store (digests
        differ), one of another planetfmu version, or not a sweep store.
    """
    import zarr

    path = Path(path)
    if not path.exists():
        return False
    if path.is_dir() and not any(path.iterdir()):
        path.rmdir()
        return False
    try:
        attrs = dict(zarr.open_group(path, mode="r").attrs)
    except Exception:  # zarr raises several types for "no group here"
        attrs = {}
    if attrs.get("format") != FORMAT:
        raise InputError(f"--out {str(path)!r} exists and is not a planetfmu sweep dataset: give a new path")
    if attrs.get("plan_digest") != plan.digest:
        raise InputError(
            f"--out {str(path)!r} holds another plan's dataset (plan digest {str(attrs.get('plan_digest'))[:12]}, "
            f"this plan {plan.digest[:12]}): records of two plans are never mixed; give a new --out or remove it"
        )
    if attrs.get("planetfmu_version") != __version__:
        raise InputError(
            f"--out {str(path)!r} was written by planetfmu {attrs.get('planetfmu_version')}, this is {__version__}: "
            "records of two versions are never mixed; give a new --out"
        )
    return True


def read_status(path: str | Path) -> tuple[np.ndarray, np.ndarray]:
    """(status, failure) of every record of the store at ``path``."""
    import zarr

    group = zarr.open_group(path, mode="r")
    return np.asarray(group["status"][:]), np.asarray(group["failure"][:], dtype=object)


def record_config(dataset, index: int) -> dict[str, Any]:
    """The gear set config (TOML-schema dict) of record ``index`` of an opened dataset (``xarray.open_zarr``)."""
    from .expand import apply_key

    config = json.loads(dataset.attrs["base_config"])
    plan = json.loads(dataset.attrs["plan"])
    keys = [key for key, _ in plan["grid"]] + ([key for key, _ in plan["random"]["ranges"]] if plan["random"] else [])
    for key in keys:
        value = dataset[key].values[index]
        apply_key(config, key, value.item() if hasattr(value, "item") else value)
    return config


def simulate_command(dataset, index: int, config_file: str = "record.toml", out: str = "record.npz") -> str:
    """The ``planetfmu simulate`` command that reproduces record ``index`` (noise-free) from its config file."""
    attrs = dataset.attrs
    length = f"--duration {attrs['duration']!r}" if attrs["duration"] != "" else f"--revolutions {attrs['revolutions']!r}"
    parts = ["planetfmu simulate", f"--config {config_file}", length, f"--sample-rate {attrs['sample_rate']!r}",
             f"--coupling {attrs['coupling']}"]
    if not attrs["antialias"]:
        parts.append("--no-antialias")
    parts.append(f"--out {out}")
    return " ".join(parts)


def config_toml(config: dict[str, Any]) -> str:
    """A gear set config dict as TOML text (for ``planetfmu simulate --config``)."""
    lines: list[str] = []

    def value(v) -> str:
        if isinstance(v, bool):
            return "true" if v else "false"
        if isinstance(v, str):
            return json.dumps(v)
        if isinstance(v, float):
            return repr(v) if math.isfinite(v) else ("nan" if math.isnan(v) else ("inf" if v > 0 else "-inf"))
        if isinstance(v, (list, tuple)):
            return "[" + ", ".join(value(x) for x in v) + "]"
        return repr(v)

    def table(name: str, data: dict, header: str) -> None:
        scalars = {k: v for k, v in data.items() if not isinstance(v, dict) and not _tables(v)}
        if scalars or not data:
            lines.append(header)
            lines.extend(f"{k} = {value(v)}" for k, v in scalars.items())
        for k, v in data.items():
            full = f"{name}.{k}" if name else k
            if isinstance(v, dict):
                table(full, v, f"[{full}]")
            elif _tables(v):
                for item in v:
                    table(full, item, f"[[{full}]]")

    for key, data in config.items():
        if isinstance(data, dict):
            table(key, data, f"[{key}]")
        elif _tables(data):
            for item in data:
                table(key, item, f"[[{key}]]")
    return "\n".join(lines) + "\n"


def _tables(v) -> bool:
    return isinstance(v, list) and bool(v) and all(isinstance(x, dict) for x in v)
