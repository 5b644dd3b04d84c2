"""The record every master returns, built by name from the FMUs' output columns."""

from __future__ import annotations

from collections.abc import Mapping

import numpy as np

from ..dynamics.channels import ChannelLayout
from ..runs.record import Record

__all__ = ["record_from_outputs"]


def record_from_outputs(outputs: Mapping[str, np.ndarray], planets: int, index: np.ndarray, sample_rate: float,
                        speeds: np.ndarray, torques: np.ndarray) -> Record:
    """The record of samples ``index`` from FMU output columns named as the FMUs name them.

    Every master builds its record here, by name, from the gearbox outputs
    ``carrier_angle`` and the engine channels
    (:class:`~planetfmu.dynamics.channels.ChannelLayout` names) and the sensor
    outputs ``signal`` and ``mf_1..mf_N``, already aligned to the samples.

    Parameters
    ----------
    outputs : mapping of str to ndarray (K,)
        The columns by FMU variable name (more may be present).
    planets : int
        N.
    index : ndarray of int (K,)
        Sample numbers k; the time is k/``sample_rate``.
    sample_rate : float
        fs (Hz).
    speeds, torques : ndarray
        The sampled inputs of the whole run (rad/s, N*m), indexed by ``index``.

    Returns
    -------
    Record

    Raises
    ------
    KeyError
        If a column is missing.
    """
    layout = ChannelLayout(planets)
    return Record.from_channels(
        index / sample_rate,
        outputs["carrier_angle"],
        np.column_stack([outputs[name] for name in layout.names]),
        np.column_stack([outputs[f"mf_{i}"] for i in range(1, planets + 1)]),
        outputs["signal"],
        speeds[index],
        torques[index],
    )
