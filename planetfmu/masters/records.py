"""The record every master returns, built by name from the FMUs' output columns."""

from __future__ import annotations

from collections.abc import Mapping

import numpy as np

from ..dynamics.channels import FIXED_FRAME, ChannelLayout
from ..errors import InputError
from ..runs.defaults import DEFAULT_SAMPLE_RATE
from ..runs.record import Record

__all__ = ["record_from_outputs", "frame_run_options"]


def record_from_outputs(outputs: Mapping[str, np.ndarray], planets: int, index: np.ndarray, sample_rate: float,
                        speeds: np.ndarray, torques: np.ndarray) -> Record:
    """The record of samples ``index`` from FMU output columns named as the FMUs name them.

    Every master builds its record here, by name, from the gearbox outputs
    ``carrier_angle`` and the engine channels
    (:class:`~planetfmu.dynamics.channels.ChannelLayout` names), the
    fixed-frame ``ring_acc_fixed_x``/``_y`` where the master read them, and the sensor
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
    fixed = np.column_stack([outputs[name] for name in FIXED_FRAME]) if all(n in outputs for n in FIXED_FRAME) else None
    return Record.from_channels(
        index / sample_rate,
        outputs["carrier_angle"],
        np.column_stack([outputs[name] for name in layout.names]),
        np.column_stack([outputs[f"mf_{i}"] for i in range(1, planets + 1)]),
        outputs["signal"],
        speeds[index],
        torques[index],
        fixed=fixed,
    )


def frame_run_options(frame_size, step, sample_rate) -> tuple[int, float, float]:
    """(K, H in s, sample rate K/H in Hz) of a frame run, or InputError naming the option and rule.

    ``step`` None: H = K/``sample_rate``.  Both given: ``sample_rate`` must be
    the default or K/H (to 1e-9).
    """
    if isinstance(frame_size, bool) or not isinstance(frame_size, (int, np.integer)) or frame_size < 1:
        raise InputError(f"frame_size must be an integer >= 1 (samples per communication step), got {frame_size!r}")
    K = int(frame_size)
    if step is None:
        if not (np.isfinite(sample_rate) and sample_rate > 0):
            raise InputError(f"sample_rate must be a finite number > 0 Hz, got {sample_rate!r}")
        return K, K / float(sample_rate), float(sample_rate)
    if isinstance(step, bool) or not isinstance(step, (int, float, np.floating)) or not (np.isfinite(step) and step > 0):
        raise InputError(f"step must be a finite number > 0 s (the communication step), got {step!r}")
    fs = K / float(step)
    if sample_rate != DEFAULT_SAMPLE_RATE and abs(sample_rate - fs) > 1e-9 * fs:
        raise InputError(
            f"sample_rate must be frame_size/step = {K}/{step!r} s = {fs!r} Hz when step is given, got {sample_rate!r}"
        )
    return K, float(step), fs
