"""The sweep driver: check the plan, make or reopen the store, run the missing records on Dask.

Without a scheduler address it starts a :class:`dask.distributed.LocalCluster`
of worker processes (one thread each) on the loopback interface; with one it
connects to a running cluster.  Both the checks of every record and the
records themselves run on the cluster.  A worker that dies mid-record has
its tasks rescheduled by Dask on another worker (up to Dask's
``distributed.scheduler.allowed-failures``, default 3); a record that
rewrites its chunks gives the same bytes, and only its final status write
makes it complete.
"""

from __future__ import annotations

import hashlib
import os
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path

from ..errors import ConfigError, InputError
from .compute import COMPLETE, FAILED, RecordResult, compute_record
from .expand import RecordSpec, check_records, expand, record_problems_error
from .plan import Plan
from .store import check_store, create_store, plan_layout, read_status

__all__ = ["SweepSummary", "run_sweep", "local_cluster", "sweep_command"]

_CHECK_BATCH = 32  # records per checking task
_CONNECT_TIMEOUT = "20s"


@dataclass
class SweepSummary:
    """The outcome of one :func:`run_sweep` call.

    Attributes
    ----------
    store : str
        The dataset's path.
    records : int
        Records in the plan.
    skipped : int
        Records already complete in the store, not run again.
    completed : int
        Records completed by this call.
    failed : list of (int, str)
        Records that failed (by this call), with their reasons.
    seconds : float
        Wall time of the call (s).
    """

    store: str
    records: int
    skipped: int = 0
    completed: int = 0
    failed: list[tuple[int, str]] = field(default_factory=list)
    seconds: float = 0.0

    def lines(self) -> list[str]:
        """The summary as printed by ``planetfmu sweep``."""
        out = [f"{self.store}: {self.records} records, {self.completed} written now, {self.skipped} already complete, "
               f"{len(self.failed)} failed ({self.seconds:.1f} s)"]
        out += [f"  record {index} failed: {reason}" for index, reason in self.failed]
        return out


def local_cluster(workers: int | None = None, dashboard: bool = True):
    """A LocalCluster of ``workers`` processes (default: the core count), one thread each, on 127.0.0.1."""
    from dask.distributed import LocalCluster

    return LocalCluster(
        n_workers=workers or os.cpu_count() or 1, threads_per_worker=1, processes=True, host="127.0.0.1",
        dashboard_address="127.0.0.1:8787" if dashboard else None,
    )


def run_sweep(
    plan: Plan,
    out: str | Path,
    *,
    client=None,
    scheduler: str | None = None,
    workers: int | None = None,
    progress: bool = False,
    dashboard: bool = True,
    announce: Callable[[str], None] | None = None,
) -> SweepSummary:
    """Run every record of ``plan`` not yet complete in the store ``out``.

    Parameters
    ----------
    plan : Plan
    out : str or Path
        The Zarr store; made if missing, resumed if it holds this plan's records.
    client : dask.distributed.Client, optional
        Use this client (the caller closes it); else
    scheduler : str, optional
        connect to this scheduler (``tcp://HOST:8786``); else start a LocalCluster of
    workers : int, optional
        processes (default the core count).
    progress : bool
        Show a progress bar (tqdm) over the records.
    dashboard : bool
        Serve the local cluster's dashboard (on 127.0.0.1).
    announce : callable, optional
        Called with one line: the dashboard address.

    Raises
    ------
    ConfigError
        If any record's config, length or operating point is invalid (all listed; nothing is run or written).
    InputError
        If ``out`` holds something other than this plan's store.
    """
    started = time.perf_counter()
    out = str(out)
    specs = expand(plan)
    existing = check_store(out, plan)
    todo = list(specs)
    summary = SweepSummary(store=out, records=len(specs))
    if existing:
        status, _ = read_status(out)
        todo = [spec for spec in specs if status[spec.index] != COMPLETE]
        summary.skipped = len(specs) - len(todo)
    if not todo:
        summary.seconds = time.perf_counter() - started
        return summary
    owned = []
    try:
        if client is None:
            from dask.distributed import Client

            if scheduler is None:
                cluster = local_cluster(workers, dashboard)
                owned.append(cluster)
                client = Client(cluster)
            else:
                try:
                    client = Client(scheduler, timeout=_CONNECT_TIMEOUT)
                except (OSError, TimeoutError, ValueError) as error:  # ValueError: not an address dask reads
                    raise InputError(f"--scheduler {scheduler!r}: cannot connect: {error}") from None
            owned.insert(0, client)
            if announce is not None:
                announce(_dashboard_line(client, local=scheduler is None))
        checked = _submit_checks(client, plan, todo, specs)
        if existing:
            checked()
        else:  # the layout is written while the workers check, and appears only if every record passes
            try:
                layout = plan_layout(plan, specs)
            except (ConfigError, InputError):
                checked()  # raises with every record's problems, not this first one
                raise
            create_store(out, plan, specs, layout, before_publish=checked)
        _run(client, plan, out, todo, summary, progress)
    finally:
        for thing in owned:
            thing.close()
    summary.seconds = time.perf_counter() - started
    return summary


def _dashboard_line(client, local: bool) -> str:
    """Where the Dask dashboard is; a local cluster serves it only if bokeh is installed."""
    import importlib.util

    if local and importlib.util.find_spec("bokeh") is None:
        return "dask dashboard: not served (it needs bokeh: pip install 'planetfmu[dashboard]')"
    return f"dask dashboard: {client.dashboard_link}"


def _submit_checks(client, plan: Plan, todo: Sequence[RecordSpec], specs: Sequence[RecordSpec]) -> Callable[[], None]:
    """Start checking ``todo`` on the cluster; returns the call that waits and raises every problem found."""
    batches = [list(todo[i : i + _CHECK_BATCH]) for i in range(0, len(todo), _CHECK_BATCH)]
    futures = client.map(check_records, batches, plan=plan, pure=False)

    def wait() -> None:
        found = [item for result in client.gather(futures) for item in result]
        error = record_problems_error(sorted(found), specs)
        if error is not None:
            raise error

    return wait


def _run(client, plan: Plan, out: str, todo: Sequence[RecordSpec], summary: SweepSummary, progress: bool) -> None:
    import zarr
    from dask.distributed import as_completed
    from tqdm import tqdm

    group = zarr.open_group(out, mode="r")
    first = plan.run.channels[0]
    time_chunk = group[first].chunks[1]
    # Dask reuses a task whose key it already holds: the key names the store too, so two sweeps of one plan
    # into two stores on one scheduler never share a task.
    store_tag = hashlib.sha256(str(Path(out).resolve()).encode()).hexdigest()[:12]
    keys = [f"record-{plan.digest[:12]}-{store_tag}-{spec.index}" for spec in todo]
    futures = client.map(compute_record, [out] * len(todo), [plan] * len(todo), todo, time_chunk=time_chunk,
                         key=keys, pure=False)
    index_of = {future.key: spec.index for future, spec in zip(futures, todo)}
    with tqdm(total=len(todo), unit="record", desc="sweep", disable=not progress) as bar:
        for future in as_completed(futures):
            try:
                result: RecordResult = future.result()
            except Exception as error:  # the task itself died (e.g. its workers kept being killed)
                result = _mark_failed(out, index_of[future.key], f"{type(error).__name__}: {error}")
            if result.status == COMPLETE:
                summary.completed += 1
            else:
                summary.failed.append((result.index, result.reason))
            bar.update(1)
            future.release()
    summary.failed.sort()


def _mark_failed(out: str, index: int, reason: str) -> RecordResult:
    import zarr

    group = zarr.open_group(out, mode="r+")
    group["failure"][index] = reason
    group["status"][index] = FAILED
    return RecordResult(index, FAILED, reason, 0.0)


def sweep_command(plan_file: str, out: str, scheduler: str | None = None, workers: int | None = None) -> SweepSummary:
    """``planetfmu sweep``: load the plan, run it with a progress bar, print the summary."""
    import sys

    from .plan import load_plan

    if workers is not None and scheduler is not None:
        raise InputError("--workers sets the local cluster's size: give it without --scheduler")
    if workers is not None and workers < 1:
        raise InputError(f"--workers must be an integer >= 1, got {workers}")
    if not str(out).rstrip("/").endswith(".zarr"):
        raise InputError(f"--out must name a .zarr store, got {out!r}")
    parent = Path(out).resolve().parent
    if not parent.is_dir():
        raise InputError(f"--out: folder {str(parent)!r} does not exist")
    plan = load_plan(plan_file)
    try:
        summary = run_sweep(plan, out, scheduler=scheduler, workers=workers, progress=True,
                            announce=lambda line: print(line, flush=True))
    except (KeyboardInterrupt, SystemExit):  # Ctrl-C, or a `kill` (the CLI turns SIGTERM into SystemExit)
        print(f"planetfmu: rerun the same command to resume: complete records in {out} are kept", file=sys.stderr)
        raise
    for line in summary.lines():
        print(line)
    return summary
