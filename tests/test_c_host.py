"""A non-Python host: a C program runs the gearbox FMU with libpython preloaded."""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
import sysconfig
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("fmpy")
from fmpy import extract, read_model_description  # noqa: E402

from planetfmu.config import GearSet  # noqa: E402
from planetfmu.fmi.build import build_fmus  # noqa: E402
from planetfmu.runs.batch import simulate  # noqa: E402

HOST_SOURCE = Path(__file__).parent / "c_host" / "fmu_host.c"


def libpython() -> Path | None:
    library = Path(sysconfig.get_config_var("LIBDIR") or "") / (sysconfig.get_config_var("INSTSONAME") or "")
    return library if library.is_file() else None


@pytest.mark.skipif(shutil.which("cc") is None, reason="no C compiler")
@pytest.mark.skipif(libpython() is None, reason="this Python has no shared libpython to preload")
@pytest.mark.skipif(sys.platform != "linux", reason="the host uses dlopen on linux64")
def test_c_host_runs_the_gearbox(tmp_path):
    host = tmp_path / "fmu_host"
    subprocess.run(["cc", "-O1", "-o", str(host), str(HOST_SOURCE), "-ldl"], check=True)
    built = build_fmus(GearSet(), tmp_path / "fmus")
    unzipped = Path(extract(str(built.gearbox), str(tmp_path / "unzipped")))
    description = read_model_description(str(built.gearbox))
    ring_acc_y = next(v.valueReference for v in description.modelVariables if v.name == "ring_acc_y")
    binary = unzipped / "binaries" / "linux64" / f"{description.coSimulation.modelIdentifier}.so"
    site_packages = [p for p in sys.path if p.endswith("site-packages")]
    env = dict(
        os.environ,
        LD_PRELOAD=str(libpython()),
        PYTHONHOME=sys.base_prefix,
        PYTHONPATH=os.pathsep.join(site_packages),
    )
    run = subprocess.run(
        [str(host), str(binary), (unzipped / "resources").as_uri(), description.guid, str(ring_acc_y), "200", "2e-5"],
        capture_output=True, text=True, env=env, timeout=120, check=False,
    )
    assert run.returncode == 0, run.stderr
    values = np.array([float(line) for line in run.stdout.split()])
    library = simulate(GearSet(), duration=201 * 2e-5, antialias=False).ring_acc_y[1:]
    assert values.size == 200
    assert np.sqrt(np.mean((values - library) ** 2) / np.mean(library**2)) < 1e-9
