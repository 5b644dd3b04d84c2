"""A plan's records: the grid product times the random draws, each a full gear set config.

Record r is grid point ``r // count`` with draw ``r % count`` (count = 1
without ``[random]``).  The draws come from one generator seeded by
``random.seed``, one array per key in plan order, so they do not depend on
the number of workers.  Each record's noise seed is drawn from
``SeedSequence(noise.seed, spawn_key=(r,))``: independent streams, fixed by
the plan and the record index alone.
"""

from __future__ import annotations

import copy
import itertools
import json
import math
from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from ..config.schema import gearset_from_dict
from ..errors import ConfigError
from .plan import Plan, key_kind

__all__ = ["RecordSpec", "expand", "apply_key", "check_record", "check_records", "record_problems_error",
           "fault_labels"]


@dataclass(frozen=True)
class RecordSpec:
    """One record of a plan.

    Attributes
    ----------
    index : int
        Position on the store's ``record`` dimension.
    values : dict
        Swept key -> this record's value (grid, then random keys).
    config : dict
        The record's whole gear set config (TOML-schema dict).
    seed : int
        Seed of the record's noise generator (``numpy.random.default_rng(seed)``); 0 without noise.
    """

    index: int
    values: dict[str, Any]
    config: dict[str, Any]
    seed: int

    def describe(self) -> str:
        """``record 3 (operation.input_speed_rpm=1500, ...)``, for messages."""
        shown = ", ".join(f"{key}={value!r}" for key, value in self.values.items())
        return f"record {self.index}" + (f" ({shown})" if shown else "")


def apply_key(config: dict[str, Any], key: str, value: Any) -> None:
    """Set the dotted ``key`` (``SECTION.KEY`` or ``fault.N.KEY``) of a TOML-schema dict in place."""
    parts = key.split(".")
    if parts[0] == "fault":
        config["fault"][int(parts[1]) - 1][parts[2]] = value
        return
    *path, name = parts
    table = config
    for part in path:
        table = table.setdefault(part, {})
    table[name] = value


def expand(plan: Plan) -> list[RecordSpec]:
    """Every record of ``plan``, in store order."""
    grid_points = list(itertools.product(*plan.grid.values())) if plan.grid else [()]
    count = plan.random.count if plan.random else 1
    total = len(grid_points) * count
    draws: dict[str, np.ndarray] = {}
    if plan.random:
        rng = np.random.default_rng(plan.random.seed)
        faults = len(plan.base.get("fault", []))
        for key, (low, high) in plan.random.ranges.items():
            if key_kind(key, faults)[1] is int:
                draws[key] = rng.integers(low, high, size=total, endpoint=True)
            else:
                draws[key] = rng.uniform(low, high, size=total)
    seeds = _noise_seeds(plan, total)
    records = []
    for index in range(total):
        values = dict(zip(plan.grid, grid_points[index // count]))
        values.update({key: draws[key][index].item() for key in draws})
        config = copy.deepcopy(plan.base)
        for key, value in values.items():
            apply_key(config, key, value)
        records.append(RecordSpec(index=index, values=values, config=config, seed=seeds[index]))
    return records


def _noise_seeds(plan: Plan, total: int) -> list[int]:
    if plan.noise is None:
        return [0] * total
    seeds = []
    for index in range(total):
        words = np.random.SeedSequence(plan.noise.seed, spawn_key=(index,)).generate_state(2, np.uint32)
        seeds.append(int(words[0]) << 31 | int(words[1]) >> 1)  # 62 bits: fits int64 stores
    return seeds


def check_record(spec: RecordSpec, plan: Plan, cache: dict | None = None) -> list[str]:
    """Problems of one record: its gear set, its length, and its engine (stability).

    ``cache`` maps an engine-relevant config (no sensor) to its problems, so
    records that differ only in the transducer build one engine.
    """
    from ..dynamics.engine import Engine
    from ..errors import InputError
    from ..runs.batch import record_length

    try:
        gearset = gearset_from_dict(spec.config)
    except ConfigError as error:
        return [str(problem) for problem in error.problems]  # plain strings: Problem does not pickle
    run = plan.run
    try:
        record_length(gearset, duration=run.duration, revolutions=run.revolutions, sample_rate=run.sample_rate)
    except InputError as error:
        return [str(error)]
    key = json.dumps({k: v for k, v in spec.config.items() if k != "sensor"}, sort_keys=True)
    if cache is not None and key in cache:
        return cache[key]
    try:
        Engine(gearset)
        problems = []
    except (InputError, ConfigError) as error:
        problems = [str(error)]
    if cache is not None:
        cache[key] = problems
    return problems


def check_records(specs: Sequence[RecordSpec], plan: Plan) -> list[tuple[int, list[str]]]:
    """(index, problems) of every record of ``specs`` that has problems."""
    cache: dict = {}
    out = []
    for spec in specs:
        problems = check_record(spec, plan, cache)
        if problems:
            out.append((spec.index, problems))
    return out


def record_problems_error(found: Iterable[tuple[int, list[str]]], specs: Sequence[RecordSpec]) -> ConfigError | None:
    """One ConfigError for every record problem, records with the same problem grouped; None if none."""
    by_problem: dict[str, list[int]] = {}
    for index, problems in found:
        for problem in problems:
            by_problem.setdefault(problem, []).append(index)
    if not by_problem:
        return None
    lines = []
    for problem, indices in by_problem.items():
        if len(indices) == 1:
            where = specs[indices[0]].describe()
        else:
            shown = ", ".join(str(i) for i in indices[:10]) + (f" and {len(indices) - 10} more" if len(indices) > 10 else "")
            where = f"records {shown}"
        lines.append(f"{where}: {problem}")
    return ConfigError(lines)


FAULT_FIELDS = ("member", "tooth", "kind", "severity", "planet", "extent", "flank")


def fault_labels(config: dict[str, Any], slots: int) -> dict[str, Any]:
    """Labels of the first ``slots`` faults of a config: ``fault_member``, ..., ``fault2_member``, ...

    A missing fault reads member ``"none"``, tooth 0, kind ``"none"``,
    severity 0, planet 0, extent NaN, flank ``""``; a breakage has severity 1.
    """
    faults = config.get("fault", [])
    out: dict[str, Any] = {}
    for slot in range(slots):
        prefix = "fault_" if slot == 0 else f"fault{slot + 1}_"
        fault = faults[slot] if slot < len(faults) else None
        kind = fault.get("kind", "crack") if fault else "none"
        severity = fault.get("severity") if fault else 0.0
        if severity is None:
            severity = 1.0 if kind == "breakage" else math.nan
        out[prefix + "member"] = fault["member"] if fault else "none"
        out[prefix + "tooth"] = int(fault["tooth"]) if fault else 0
        out[prefix + "kind"] = kind
        out[prefix + "severity"] = float(severity)
        out[prefix + "planet"] = int(fault.get("planet") or 0) if fault else 0
        out[prefix + "extent"] = float(fault["extent"]) if fault and fault.get("extent") is not None else math.nan
        out[prefix + "flank"] = (fault.get("flank") or "") if fault else ""
    return out
