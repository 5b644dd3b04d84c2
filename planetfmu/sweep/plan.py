"""The sweep plan: a TOML file naming a base gear set, run options and what to vary.

Sections (every one but ``[base]`` optional; unknown sections or keys are errors):

``[base]``
    ``config = "gearset.toml"`` (relative to the plan file) and/or inline
    gear set sections as sub-tables (``[base.operation]``, ``[[base.fault]]``,
    ...), which override the file's.
``[run]``
    ``duration`` (s) or ``revolutions`` (carrier revolutions at each record's
    speed, default 16), ``sample_rate`` (Hz, default 50000), ``coupling``,
    ``antialias``, ``channels`` (names of :data:`CHANNELS`).
``[grid]``
    ``"SECTION.KEY" = [values]``: the full product over every key, in the
    order written (the last key varies fastest).  Fault keys are
    ``"fault.N.KEY"`` (N-th ``[[base.fault]]``, from 1).
``[random]``
    ``count`` draws per grid point, ``seed``, and ``"SECTION.KEY" = [low,
    high]``: uniform in [low, high) (integer keys: low..high inclusive).
``[noise]``
    ``rms`` (m/s^2) or ``snr_db`` (dB against the record's noise-free RMS):
    white Gaussian noise added to ``signal``, and ``seed``.

Parsing checks the plan's shape only; :mod:`.expand` builds each record's
gear set and checks those.
"""

from __future__ import annotations

import hashlib
import json
import math
import re
import tomllib
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from ..config.schema import ERROR_KEYS, FAULT_KEYS, SCHEMA
from ..errors import ConfigError
from ..runs.defaults import DEFAULT_SAMPLE_RATE
from ..signals.couplings import COUPLINGS

__all__ = [
    "CHANNELS",
    "PLANET_CHANNELS",
    "DEFAULT_CHANNELS",
    "Plan",
    "RunOptions",
    "RandomDraws",
    "Noise",
    "load_plan",
    "plan_from_dict",
    "key_kind",
]

# Channels over (record, time): the record's own columns and the key-phasor.
SCALAR_CHANNELS = ("signal", "ring_acc_x", "ring_acc_y", "carrier_angle", "input_speed", "input_torque", "tacho")
# Channels over (record, time, planet).
PLANET_CHANNELS = ("v", "mf", "sun_mesh_force", "ring_mesh_force")
CHANNELS = SCALAR_CHANNELS + PLANET_CHANNELS
DEFAULT_CHANNELS = SCALAR_CHANNELS

_SECTIONS = ("base", "run", "grid", "random", "noise")
_RUN_KEYS = ("duration", "revolutions", "sample_rate", "coupling", "antialias", "channels")
_NOISE_KEYS = ("rms", "snr_db", "seed")
_INTEGER_FAULT_KEYS = {key for key, kind in FAULT_KEYS.items() if kind is int}
_INTEGER_SCHEMA_KEYS = {"planets", "sun_teeth", "planet_teeth", "ring_teeth"}


@dataclass(frozen=True)
class RunOptions:
    """Options of every record's run (the keyword arguments of :func:`planetfmu.simulate`)."""

    duration: float | None = None
    revolutions: float | None = None
    sample_rate: float = DEFAULT_SAMPLE_RATE
    coupling: str = "paper"
    antialias: bool = True
    channels: tuple[str, ...] = DEFAULT_CHANNELS


@dataclass(frozen=True)
class RandomDraws:
    """``count`` uniform draws per grid point of each key's [low, high] range, from ``seed``."""

    count: int
    seed: int
    ranges: dict[str, tuple[Any, Any]]


@dataclass(frozen=True)
class Noise:
    """Measurement noise on ``signal``: an RMS level (m/s^2) or an SNR (dB); seeded per record."""

    seed: int
    rms: float | None = None
    snr_db: float | None = None


@dataclass(frozen=True)
class Plan:
    """A parsed, shape-checked sweep plan.

    Attributes
    ----------
    base : dict
        The base gear set as a TOML-schema dict (file and inline sections merged).
    run : RunOptions
    grid : dict of str to list
        Swept keys and their values, in plan order.
    random : RandomDraws or None
    noise : Noise or None
    """

    base: dict[str, Any]
    run: RunOptions = field(default_factory=RunOptions)
    grid: dict[str, list[Any]] = field(default_factory=dict)
    random: RandomDraws | None = None
    noise: Noise | None = None

    def as_dict(self) -> dict[str, Any]:
        """The plan as plain JSON-serialisable data (the base config resolved)."""
        run = self.run
        return {
            "base": self.base,
            "run": {
                "duration": run.duration, "revolutions": run.revolutions, "sample_rate": run.sample_rate,
                "coupling": run.coupling, "antialias": run.antialias, "channels": list(run.channels),
            },
            # Lists of [key, values] pairs, not objects: the records are numbered in the grid's key order and
            # drawn in the ranges' order, so the digest (of sorted JSON) must see that order.
            "grid": [[key, values] for key, values in self.grid.items()],
            "random": None if self.random is None else {
                "count": self.random.count, "seed": self.random.seed,
                "ranges": [[key, list(bounds)] for key, bounds in self.random.ranges.items()],
            },
            "noise": None if self.noise is None else {
                "seed": self.noise.seed, "rms": self.noise.rms, "snr_db": self.noise.snr_db,
            },
        }

    def to_json(self) -> str:
        """Canonical JSON of :meth:`as_dict` (sorted object keys; the swept keys keep their order): what the digest hashes."""
        return json.dumps(self.as_dict(), sort_keys=True, separators=(",", ":"))

    @property
    def digest(self) -> str:
        """SHA-256 of :meth:`to_json` (hex): equal digests, equal records."""
        return hashlib.sha256(self.to_json().encode()).hexdigest()

    @property
    def swept_keys(self) -> tuple[str, ...]:
        """Grid keys, then random keys."""
        return tuple(self.grid) + (tuple(self.random.ranges) if self.random else ())


def load_plan(path: str | Path) -> Plan:
    """Read and shape-check a plan file.

    Raises
    ------
    ConfigError
        Listing every problem of the file (and of its base config file).
    """
    path = Path(path)
    data, problem = _read_toml(path, "plan file")
    if problem:
        raise ConfigError([problem])
    return plan_from_dict(data, root=path.parent)


def _read_toml(path: Path, what: str) -> tuple[dict[str, Any], str | None]:
    """The TOML file's data, or ({}, the one readable problem) if it cannot be read or parsed."""
    try:
        return tomllib.loads(path.read_text(encoding="utf-8")), None
    except OSError as error:
        return {}, f"cannot read {what} {str(path)!r}: {error.strerror or error}"
    except tomllib.TOMLDecodeError as error:
        return {}, f"{what} {str(path)!r} is not valid TOML: {error}"


def plan_from_dict(data: dict[str, Any], root: str | Path = ".") -> Plan:
    """A :class:`Plan` from a dict shaped like the plan file; ``root`` resolves ``base.config``.

    Raises
    ------
    ConfigError
        Listing every problem at once.
    """
    problems: list[str] = []
    for name in data:
        if name not in _SECTIONS:
            problems.append(f"unknown plan section [{name}] (known: {', '.join(_SECTIONS)})")
    tables = {name: _table(data, name, problems) for name in _SECTIONS}
    base = _base(tables["base"], Path(root), problems) if "base" in data else None
    if base is None and "base" not in data:
        problems.append("the plan needs a [base] section (config = \"FILE.toml\" and/or inline gear set sections)")
    run = _run(tables["run"], problems)
    faults = len(base.get("fault", [])) if isinstance(base, dict) and isinstance(base.get("fault"), list) else 0
    grid = _grid(tables["grid"], faults, problems)
    random = _random(tables["random"], faults, problems) if "random" in data else None
    noise = _noise(tables["noise"], problems) if "noise" in data else None
    if noise is not None and "signal" not in run.channels:
        problems.append("[noise] is added to the signal channel: run.channels must include 'signal'")
    if random is not None:
        for key in set(random.ranges) & set(grid):
            problems.append(f"{key!r} is in both [grid] and [random]: sweep it in one of them")
    if isinstance(base, dict):
        swept = set(grid) | set(random.ranges if random else ()) | set(table_keys(tables["grid"], tables["random"]))
        problems.extend(_base_problems(base, swept))
        if random is not None:
            problems.extend(_range_problems(base, random))
    if problems:
        raise ConfigError(problems)
    return Plan(base=base, run=run, grid=grid, random=random, noise=noise)


def key_kind(key: str, faults: int) -> tuple[str | None, type | None]:
    """Check a dotted config key; returns (problem or None, the value type: int, float or str).

    Parameters
    ----------
    key : str
        ``"SECTION.KEY"`` (e.g. ``"mesh.sun_planet.stiffness_max"``) or ``"fault.N.KEY"``.
    faults : int
        Number of ``[[fault]]`` tables of the base config (N must be 1..faults).
    """
    parts = key.split(".")
    if parts[0] == "fault":
        if len(parts) != 3 or not parts[1].isdigit():
            return f"fault key {key!r} must read fault.N.KEY (N-th [[base.fault]], from 1)", None
        n, name = int(parts[1]), parts[2]
        if not 1 <= n <= faults:
            return f"{key!r} names fault {n}, but the base config has {faults} [[fault]] table(s)", None
        if name not in FAULT_KEYS:
            return f"unknown fault key {name!r} in {key!r} (known: {', '.join(FAULT_KEYS)})", None
        return None, FAULT_KEYS[name]
    if parts[0] == "errors":  # manufacturing errors: the scalar ones (docs/faults.md)
        name = ".".join(parts[1:])
        if name not in ERROR_KEYS:
            return f"unknown key {name!r} in {key!r} (known in [errors]: {', '.join(ERROR_KEYS)})", None
        if name == "planet_position_deg":
            return "'errors.planet_position_deg' is a list per planet and cannot be swept", None
        return None, float
    section, _, name = key.rpartition(".")
    if section not in SCHEMA:
        return f"unknown key {key!r}: SECTION.KEY with a section of {', '.join(SCHEMA)}, errors.KEY or fault.N.KEY", None
    if name not in SCHEMA[section][1]:
        return f"unknown key {name!r} in {key!r} (known in [{section}]: {', '.join(SCHEMA[section][1])})", None
    if key == "gearset.planets":
        return "'gearset.planets' cannot be swept: the store's planet dimension is one size", None
    if name in _INTEGER_SCHEMA_KEYS:
        return None, int
    return None, (str if name == "window" else float)


def table_keys(*tables: dict) -> list[str]:
    """The dotted config keys a plan's [grid] and [random] tables name (valid or not)."""
    return [key for table in tables for key in table if key not in ("count", "seed")]


def _base_problems(base: dict, swept: set[str]) -> list[str]:
    """Problems of the base config that no swept key can change (the records' own checks find the rest)."""
    from ..config.checks import Problem
    from ..config.schema import gearset_from_dict

    try:
        gearset_from_dict(base)
    except ConfigError as error:
        problems = error.problems
    else:
        return []
    out = []
    for problem in problems:
        if isinstance(problem, Problem):
            named = {problem.field, *problem.mentions} - {None}
            names = {re.sub(r"^fault\[(\d+)\]", r"fault.\1", name) for name in named}
            if names & swept:
                continue
        out.append(f"[base] {problem}")
    return out


def _range_problems(base: dict, random: RandomDraws) -> list[str]:
    """The rules a [random] range breaks at its ends, whatever the seed: each end set alone in the base config.

    An integer range is drawn with both ends, a real one up to just below
    ``high``; only the problems that name the drawn key count.
    """
    import copy

    import numpy as np

    from ..config.checks import Problem
    from ..config.schema import gearset_from_dict
    from .expand import apply_key

    out = []
    for key, (low, high) in random.ranges.items():
        ends = (low, high) if isinstance(low, int) else (low, float(np.nextafter(high, low)))
        for end in ends:
            config = copy.deepcopy(base)
            apply_key(config, key, end)
            try:
                gearset_from_dict(config)
            except ConfigError as error:
                for problem in error.problems:
                    named = {problem.field, *problem.mentions} - {None} if isinstance(problem, Problem) else set()
                    if key in {re.sub(r"^fault\[(\d+)\]", r"fault.\1", name) for name in named}:
                        out.append(f"[random] {key!r} = [{low!r}, {high!r}] reaches {end!r}, where {problem}")
    return out


def _table(data: dict, name: str, problems: list[str]) -> dict:
    value = data.get(name, {})
    if not isinstance(value, dict):
        problems.append(f"[{name}] must be a table")
        return {}
    return value


def _base(table: dict, root: Path, problems: list[str]) -> dict[str, Any]:
    merged: dict[str, Any] = {}
    inline = {key: value for key, value in table.items() if key != "config"}
    if "config" in table:
        config = table["config"]
        if not isinstance(config, str):
            problems.append(f"base.config must be a file name, got {config!r}")
        else:
            merged, problem = _read_toml(root / config, "base.config file")
            if problem:
                problems.append(problem)
    for section, value in inline.items():
        if isinstance(value, dict) and isinstance(merged.get(section), dict):
            merged[section] = _merge(merged[section], value)
        else:
            merged[section] = value
    return merged


def _merge(old: dict, new: dict) -> dict:
    out = dict(old)
    for key, value in new.items():
        out[key] = _merge(out[key], value) if isinstance(value, dict) and isinstance(out.get(key), dict) else value
    return out


def _number(value) -> bool:
    return isinstance(value, (int, float)) and not isinstance(value, bool) and math.isfinite(value)


def _run(table: dict, problems: list[str]) -> RunOptions:
    for key in table:
        if key not in _RUN_KEYS:
            problems.append(f"unknown key {key!r} in [run] (known: {', '.join(_RUN_KEYS)})")
    values: dict[str, Any] = {}
    for key in ("duration", "revolutions", "sample_rate"):
        if key in table:
            if _number(table[key]) and table[key] > 0:
                values[key] = float(table[key])
            else:
                problems.append(f"run.{key} must be a finite number > 0, got {table[key]!r}")
    if "duration" in table and "revolutions" in table:
        problems.append("[run] takes either duration or revolutions, not both")
    if "coupling" in table:
        if table["coupling"] in COUPLINGS:
            values["coupling"] = table["coupling"]
        else:
            problems.append(f"run.coupling must be one of {', '.join(COUPLINGS)}, got {table['coupling']!r}")
    if "antialias" in table:
        if isinstance(table["antialias"], bool):
            values["antialias"] = table["antialias"]
        else:
            problems.append(f"run.antialias must be true or false, got {table['antialias']!r}")
    if "channels" in table:
        channels = table["channels"]
        if not isinstance(channels, list) or not channels or not all(isinstance(c, str) for c in channels):
            problems.append(f"run.channels must be a non-empty list of channel names, got {channels!r}")
        else:
            for name in channels:
                if name not in CHANNELS:
                    problems.append(f"unknown channel {name!r} in run.channels (known: {', '.join(CHANNELS)})")
            if len(set(channels)) != len(channels):
                problems.append("run.channels names a channel twice")
            values["channels"] = tuple(channels)
    return RunOptions(**values)


def _value_problem(key: str, kind: type | None, value) -> str | None:
    if kind is None:
        return None
    if kind is str:
        ok = isinstance(value, str)
    elif kind is int:
        ok = isinstance(value, int) and not isinstance(value, bool)
    else:
        ok = _number(value)
    if ok:
        return None
    what = {str: "a string", int: "an integer", float: "a finite number"}[kind]
    return f"{key!r}: every value must be {what}, got {value!r}"


def _grid(table: dict, faults: int, problems: list[str]) -> dict[str, list[Any]]:
    grid: dict[str, list[Any]] = {}
    for key, values in table.items():
        problem, kind = key_kind(key, faults)
        if problem:
            problems.append(f"[grid] {problem}")
            continue
        if not isinstance(values, list) or not values:
            problems.append(f"[grid] {key!r} must be a non-empty list of values, got {values!r}")
            continue
        bad = [p for p in (_value_problem(key, kind, v) for v in values) if p]
        if bad:
            problems.append(f"[grid] {bad[0]}")
            continue
        if len(set(values)) != len(values):
            problems.append(f"[grid] {key!r} lists a value twice: {values!r}")
            continue
        grid[key] = [float(v) if kind is float else v for v in values]
    return grid


def _integer(value) -> bool:
    return isinstance(value, int) and not isinstance(value, bool)


def _random(table: dict, faults: int, problems: list[str]) -> RandomDraws | None:
    count, seed = table.get("count"), table.get("seed")
    ok = True
    if not (_integer(count) and count >= 1):
        problems.append(f"random.count must be an integer >= 1 (draws per grid point), got {count!r}")
        ok = False
    if not (_integer(seed) and seed >= 0):
        problems.append(f"random.seed must be an integer >= 0, got {seed!r}")
        ok = False
    ranges: dict[str, tuple[Any, Any]] = {}
    for key, bounds in table.items():
        if key in ("count", "seed"):
            continue
        problem, kind = key_kind(key, faults)
        if problem:
            problems.append(f"[random] {problem}")
            ok = False
            continue
        if kind is str:
            problems.append(f"[random] {key!r} takes strings: sweep it in [grid]")
            ok = False
            continue
        if not (isinstance(bounds, list) and len(bounds) == 2 and all(_number(b) for b in bounds)):
            problems.append(f"[random] {key!r} must be a range [low, high] of two finite numbers, got {bounds!r}")
            ok = False
            continue
        low, high = bounds
        if kind is int and not (_integer(low) and _integer(high)):
            problems.append(f"[random] {key!r} is an integer key: its range needs integer bounds, got {bounds!r}")
            ok = False
        elif not low < high:
            problems.append(f"[random] {key!r}: the range needs low < high, got {bounds!r}")
            ok = False
        else:
            ranges[key] = (low, high) if kind is int else (float(low), float(high))
    if not any(key not in ("count", "seed") for key in table):
        problems.append("[random] names no key to draw (add \"SECTION.KEY\" = [low, high])")
        ok = False
    return RandomDraws(count=count, seed=seed, ranges=ranges) if ok else None


def _noise(table: dict, problems: list[str]) -> Noise | None:
    for key in table:
        if key not in _NOISE_KEYS:
            problems.append(f"unknown key {key!r} in [noise] (known: {', '.join(_NOISE_KEYS)})")
    seed = table.get("seed")
    ok = True
    if not (_integer(seed) and seed >= 0):
        problems.append(f"noise.seed must be an integer >= 0, got {seed!r}")
        ok = False
    if ("rms" in table) == ("snr_db" in table):
        problems.append("[noise] takes exactly one of rms (m/s^2) and snr_db (dB)")
        return None
    if "rms" in table and not (_number(table["rms"]) and table["rms"] >= 0):
        problems.append(f"noise.rms must be a finite number >= 0 (m/s^2), got {table['rms']!r}")
        ok = False
    if "snr_db" in table and not _number(table["snr_db"]):
        problems.append(f"noise.snr_db must be a finite number (dB), got {table['snr_db']!r}")
        ok = False
    if not ok:
        return None
    rms = float(table["rms"]) if "rms" in table else None
    snr = float(table["snr_db"]) if "snr_db" in table else None
    return Noise(seed=seed, rms=rms, snr_db=snr)
