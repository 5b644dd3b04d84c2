"""fmpy's SSP runner on the chain's SSP package.

fmpy's ``simulate_ssp`` is a third master: Jacobi like libcosim (every
component steps, then the connections are applied), with the connector values
starting at 0.  It records each connector after the step that starts at the
row's time, so row k holds the gearbox outputs at t_{k+1} and the sensor
outputs computed from the gearbox outputs at t_k: the sensor columns of row k
are the record at t_k (row 0 still sees the zero initial connector values).
With the gearbox's acquisition on, its outputs lag by 17 steps more, so the
sensor columns of row k are the record at t_{k-17}.

Two fmpy 0.3.32 quirks are handled here: it ignores the parameter bindings
inside the .ssd, so the package's ``gearbox.ssv`` and ``sensor.ssv`` are passed
explicitly (names prefixed with their component), and
it sets a Boolean parameter read as the text "false" to true, so Boolean
values are converted first.
"""

from __future__ import annotations

import shutil
import tempfile
import zipfile
from pathlib import Path

import numpy as np

__all__ = ["simulate_ssp_fmpy"]


def simulate_ssp_fmpy(ssp_path: str | Path, *, duration: float, step_size: float) -> np.ndarray:
    """Run ``ssp_path`` with fmpy's SSP runner; returns its structured array.

    Columns are ``time`` and ``<component>.<connector>`` for every connector,
    e.g. ``sensor.signal`` (m/s^2) and ``gearbox.carrier_angle`` (rad).
    """
    from fmpy.ssp.simulation import simulate_ssp
    from fmpy.ssp.ssd import read_ssv

    folder = Path(tempfile.mkdtemp(prefix="planetfmu_ssp_"))
    try:
        with zipfile.ZipFile(ssp_path) as archive:
            for component in ("gearbox", "sensor"):
                archive.extract(f"resources/{component}.ssv", folder)
        parameters = read_ssv(str(folder / "resources" / "gearbox.ssv"))
        for parameter in parameters.parameters:
            parameter.name = f"gearbox.{parameter.name}"  # fmpy matches "<component>.<variable>"
        for parameter in read_ssv(str(folder / "resources" / "sensor.ssv")).parameters:
            parameter.name = f"sensor.{parameter.name}"
            parameters.parameters.append(parameter)
    finally:
        shutil.rmtree(folder, ignore_errors=True)
    for parameter in parameters.parameters:
        if parameter.type == "Boolean":
            parameter.value = parameter.value.strip().lower() in ("true", "1")
    # The runner advances time by repeated addition: stop half a step early so
    # that exactly round(duration/step_size) rows come out.
    return simulate_ssp(
        str(ssp_path), stop_time=duration - step_size / 2, step_size=step_size, parameter_set=parameters
    )
