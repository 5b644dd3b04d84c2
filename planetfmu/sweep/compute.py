"""One record of a sweep: simulate it in chunks, derive the tacho, add noise, write it to the store.

The record streams from :func:`planetfmu.runs.batch.iter_simulation` one
store chunk at a time, so a worker holds one chunk of samples whatever the
record's length.  Each chunk is written to the record's own Zarr chunks
(chunks span one record), so workers never write the same chunk.  The
record's ``status`` is set last: a reader sees ``COMPLETE`` only after every
sample is written.  Any exception stores ``FAILED`` and its reason.

Tacho (key-phasor): 1 at the first sample at or after the start of each
input-shaft (sun) revolution, 0 elsewhere; the sun angle is the carrier
angle divided by the ratio Zs / (Zs + Zr), 0 at t = 0 (so sample 0 is a
pulse).

Noise: ``numpy.random.default_rng(seed).standard_normal(K) * noise_rms`` is
added to ``signal``, drawn in sample order (the same numbers in any chunking).
With ``snr_db``, noise_rms = RMS(noise-free signal) / 10^(snr_db/20): the
noise-free signal is written first, then read back chunk by chunk with the
noise added.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass

import numpy as np

from .expand import RecordSpec
from .plan import PLANET_CHANNELS, Plan

__all__ = ["RecordResult", "compute_record", "tacho", "PENDING", "COMPLETE", "FAILED"]

PENDING, COMPLETE, FAILED = 0, 1, 2
"""Values of the store's ``status`` coordinate."""


@dataclass(frozen=True)
class RecordResult:
    """What a worker reports about one record: index, status, failure reason ('' if none), wall time (s)."""

    index: int
    status: int
    reason: str
    seconds: float


def tacho(carrier_angle: np.ndarray, ratio: float, previous: float) -> tuple[np.ndarray, float]:
    """Key-phasor pulses of one chunk, and the last sample's revolution count.

    Parameters
    ----------
    carrier_angle : ndarray (K,)
        Carrier angle (rad).
    ratio : float
        Carrier speed per sun speed, Zs / (Zs + Zr) (-).
    previous : float
        Revolution count ``floor(sun angle / 2 pi)`` of the sample before the
        chunk; -1 before the first sample.
    """
    revolutions = np.floor(carrier_angle / ratio / (2 * math.pi))
    before = np.concatenate([[previous], revolutions[:-1]])
    pulses = (revolutions != before).astype(np.float64)
    return pulses, float(revolutions[-1]) if revolutions.size else previous


def compute_record(store: str, plan: Plan, spec: RecordSpec, time_chunk: int) -> RecordResult:
    """Simulate record ``spec`` of ``plan`` and write it into the Zarr ``store``; never raises on a bad record.

    Parameters
    ----------
    store : str
        Path of the dataset (made by :func:`planetfmu.sweep.store.create_store`).
    plan : Plan
    spec : RecordSpec
    time_chunk : int
        Samples per store chunk along time (and per simulated chunk).
    """
    import zarr

    started = time.perf_counter()
    group = zarr.open_group(store, mode="r+")
    try:
        noise_rms = _write_channels(group, plan, spec, time_chunk)
    except Exception as error:  # a failing record is stored as failed; the sweep goes on
        reason = f"{type(error).__name__}: {error}".replace("\n", " ")
        group["failure"][spec.index] = reason
        group["status"][spec.index] = FAILED
        return RecordResult(spec.index, FAILED, reason, time.perf_counter() - started)
    if "noise_rms" in group:
        group["noise_rms"][spec.index] = noise_rms
    group["failure"][spec.index] = ""
    group["status"][spec.index] = COMPLETE  # last: the record is complete only now
    return RecordResult(spec.index, COMPLETE, "", time.perf_counter() - started)


def _write_channels(group, plan: Plan, spec: RecordSpec, time_chunk: int) -> float:
    from ..config.schema import gearset_from_dict
    from ..dynamics.kinematics import carrier_speed
    from ..runs.batch import iter_simulation

    gearset = gearset_from_dict(spec.config)
    run = plan.run
    writer = _ChunkWriter({name: group[name] for name in run.channels}, spec.index, time_chunk)
    ratio = carrier_speed(gearset, 1.0)
    noise = plan.noise
    rng = np.random.default_rng(spec.seed) if noise is not None else None
    revolution, squares = -1.0, 0.0
    # The simulator's own chunking (as `planetfmu simulate` runs it), so the
    # samples equal that command's bit for bit; the writer regroups them.
    # No sweep channel is a fixed-frame acceleration: leaving those out saves about a quarter of each run.
    chunks = iter_simulation(
        gearset, duration=run.duration, revolutions=run.revolutions, sample_rate=run.sample_rate,
        coupling=run.coupling, antialias=run.antialias, fixed_frame=False,
    )
    for chunk in chunks:
        values = {}
        for name in run.channels:
            if name == "tacho":
                values[name], revolution = tacho(chunk.carrier_angle, ratio, revolution)
            else:
                values[name] = getattr(chunk, name)
        if noise is not None:
            squares += float(np.dot(values["signal"], values["signal"]))
            if noise.rms is not None:
                values["signal"] = values["signal"] + noise.rms * rng.standard_normal(chunk.time.size)
        writer.push(values, chunk.time.size)
    writer.flush()
    samples = writer.written
    if noise is None:
        return math.nan
    if noise.rms is not None:
        return noise.rms
    level = math.sqrt(squares / samples) / 10 ** (noise.snr_db / 20)
    signal = group["signal"]
    for first in range(0, samples, time_chunk):
        span = slice(first, min(first + time_chunk, samples))
        clean = signal[spec.index, span]
        signal[spec.index, span] = clean + level * rng.standard_normal(clean.size)
    return level


class _ChunkWriter:
    """Collects a record's samples and writes them in whole store chunks (the last one may be short)."""

    def __init__(self, arrays: dict, index: int, time_chunk: int):
        self.arrays = arrays
        self.index = index
        self.time_chunk = time_chunk
        self.pending: dict[str, list[np.ndarray]] = {name: [] for name in arrays}
        self.count = 0  # samples pending
        self.written = 0  # samples written

    def push(self, values: dict[str, np.ndarray], count: int) -> None:
        for name, value in values.items():
            self.pending[name].append(value)
        self.count += count
        while self.count >= self.time_chunk:
            self._write(self.time_chunk)

    def flush(self) -> None:
        if self.count:
            self._write(self.count)

    def _write(self, count: int) -> None:
        span = slice(self.written, self.written + count)
        for name, array in self.arrays.items():
            joined = np.concatenate(self.pending[name])
            if name in PLANET_CHANNELS:
                array[self.index, span, :] = joined[:count]
            else:
                array[self.index, span] = joined[:count]
            self.pending[name] = [joined[count:]]
        self.count -= count
        self.written += count
