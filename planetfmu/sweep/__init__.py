"""Condition-monitoring datasets: scenario sweeps run on Dask into one labelled Zarr store.

* :mod:`.plan`: the plan file (TOML) and its shape checks;
* :mod:`.expand`: the grid and random draws as records, and each record's checks;
* :mod:`.compute`: one record, simulated in chunks, with tacho and noise, written to the store;
* :mod:`.store`: the store's layout, its creation, resume checks and reproduction helpers;
* :mod:`.driver`: the Dask driver (LocalCluster or a running scheduler).

docs/datasets.md describes the plan, the dataset and running on a cluster.
"""

from .compute import COMPLETE, FAILED, PENDING
from .driver import SweepSummary, local_cluster, run_sweep
from .expand import RecordSpec, expand
from .plan import CHANNELS, Plan, load_plan, plan_from_dict
from .store import config_toml, record_config, simulate_command

__all__ = [
    "CHANNELS",
    "COMPLETE",
    "FAILED",
    "PENDING",
    "Plan",
    "RecordSpec",
    "SweepSummary",
    "config_toml",
    "expand",
    "load_plan",
    "local_cluster",
    "plan_from_dict",
    "record_config",
    "run_sweep",
    "simulate_command",
]
