"""What the fmpy masters of the FMI 2 and the FMI 3 chain share: the run's options, parameters and frame alignment.

:func:`prepare_chain` turns a master's options into a :class:`ChainRun` (the
frame size, step and rate, the sampled inputs, the FMUs' parameter values);
:func:`frame_chunks` aligns the frames of the gearbox's steps to the record
(docs/time.md, 'Frames') and cuts them into chunks; :func:`frame_record`
builds each chunk's :class:`~planetfmu.runs.record.Record`, and
:func:`frame_records` does both with a progress bar.
"""

from __future__ import annotations

from collections.abc import Callable, Iterator
from dataclasses import dataclass

import numpy as np

from ..config import GearSet
from ..fmi.variables import FRAME_CODES, WINDOW_CODES, gearbox_variables, sensor_variables
from ..runs.batch import DEFAULT_SAMPLE_RATE, prepare_run, sample_progress
from ..runs.inputs import InputSchedule
from ..runs.record import Record
from .records import frame_run_options, record_from_outputs

__all__ = ["ChainRun", "prepare_chain", "parameters", "frame_chunks", "frame_rows", "frame_record", "frame_records"]


def parameters(specs) -> dict:
    """The start values of the parameters among the variable ``specs``, by name."""
    return {spec.name: spec.start for spec in specs if spec.causality == "parameter"}


@dataclass(frozen=True, eq=False)
class ChainRun:
    """One run of the chain: its timing, inputs and the FMUs' parameter values.

    Attributes
    ----------
    frame_size : int
        K, samples per communication step (-).
    step : float
        The communication step H (s).
    sample_rate : float
        The record's rate K/H (Hz).
    total : int
        Samples in the record.
    speeds, torques : ndarray (total,)
        The schedule sampled at every record instant k/fs (rad/s, N*m).
    gearbox_parameters, sensor_parameters : dict
        Parameter values by variable name: the gear set's, ``antialias`` and the window and frame codes.
    coupling : str
        How the sensor is wired (:func:`planetfmu.signals.sensor.sensor_connections`).
    chunk_samples : int
        Samples per record chunk.
    """

    frame_size: int
    step: float
    sample_rate: float
    total: int
    speeds: np.ndarray
    torques: np.ndarray
    gearbox_parameters: dict
    sensor_parameters: dict
    coupling: str
    chunk_samples: int

    def step_inputs(self, m: int) -> list[float]:
        """Speed and torque at the communication point m*H (the record's sample m*K), beyond the record its last."""
        i = min(m * self.frame_size, self.total - 1)
        return [float(self.speeds[i]), float(self.torques[i])]


def prepare_chain(
    gearset: GearSet, *, duration: float | None = None, revolutions: float | None = None,
    sample_rate: float = DEFAULT_SAMPLE_RATE, coupling: str = "paper", antialias: bool = True,
    inputs: InputSchedule | None = None, chunk_samples: int = 8192, frame_size: int = 1, step: float | None = None,
) -> ChainRun:
    """The :class:`ChainRun` of a master's options (as :func:`planetfmu.masters.fmpy_master.iter_run`).

    K = 1 without ``step`` runs at ``sample_rate``; otherwise
    :func:`.records.frame_run_options` fixes K, H and the rate K/H.

    Raises
    ------
    InputError
        For invalid options (:func:`planetfmu.runs.batch.prepare_run`, :func:`.records.frame_run_options`).
    """
    if frame_size == 1 and step is None:
        K, H, fs = 1, None, sample_rate
    else:
        K, H, fs = frame_run_options(frame_size, step, sample_rate)
    inputs, total, fs = prepare_run(
        gearset, duration=duration, revolutions=revolutions, sample_rate=fs,
        coupling=coupling, inputs=inputs, chunk_samples=chunk_samples,
    )
    speeds, torques = inputs.at(np.arange(total) / fs)
    gearbox = parameters(gearbox_variables(gearset, K))
    gearbox["antialias"] = bool(antialias)
    sensor = parameters(sensor_variables(gearset, K))
    sensor["window"] = WINDOW_CODES[gearset.sensor.window]
    sensor["frame"] = FRAME_CODES[gearset.sensor.frame]
    return ChainRun(K, K / fs if H is None else H, fs, total, speeds, torques, gearbox, sensor, coupling, chunk_samples)


def frame_chunks(
    initial: np.ndarray, step_rows: Callable[[int], np.ndarray], *, frame_size: int, delay: int, total: int,
    chunk_samples: int,
) -> Iterator[tuple[int, np.ndarray]]:
    """The record's rows from the frames of a run, in chunks: (first sample, rows (chunk, columns)).

    Frame sample j (0-based over the run, K per step) is the record's sample
    j + 1 - ``delay``; with ``delay`` 0 the record's sample 0 is the
    initialised state, the last row of ``initial``.  ``step_rows(m)`` steps
    the chain over communication step m and returns its K rows; it is called
    until the last sample is out.  Every chunk holds ``chunk_samples`` rows
    but the last.
    """
    K = frame_size
    blocks: list[np.ndarray] = []
    pending = 0  # rows in blocks
    first = 0
    if delay == 0:  # sample 0: the initialised state (every sample of a frame holds it)
        blocks.append(initial[-1:])
        pending = 1
    steps = -(-(total + delay - 1) // K)  # frame samples j = 0..total+D-2 are needed
    for m in range(steps):
        rows = step_rows(m)
        labels = m * K + np.arange(K) + 1 - delay  # the record sample of each frame sample
        keep = (labels >= 0) & (labels < total)
        if keep.any():
            blocks.append(rows[keep])
            pending += int(keep.sum())
        while pending >= chunk_samples:
            data = np.concatenate(blocks)
            yield first, data[:chunk_samples]
            first += chunk_samples
            blocks, pending = [data[chunk_samples:]], pending - chunk_samples
    if pending:
        yield first, np.concatenate(blocks)


def frame_rows(gearbox_values, sensor_values, frame_size: int) -> np.ndarray:
    """(K, columns): the gearbox's frames, then the sensor's, sample by sample (each variable's K values in a row)."""
    K = frame_size
    return np.concatenate([np.asarray(gearbox_values).reshape(-1, K), np.asarray(sensor_values).reshape(-1, K)]).T


def frame_record(names, angle: str, planets: int, data: np.ndarray, first: int, run: ChainRun) -> Record:
    """The record of rows ``data`` (columns ``names``) from sample ``first`` on; ``angle`` is each sample's angle."""
    columns = dict(zip(names, data.T))
    columns["carrier_angle"] = columns[angle]
    index = first + np.arange(len(data))
    return record_from_outputs(columns, planets, index, run.sample_rate, run.speeds, run.torques)


def frame_records(
    names, angle: str, planets: int, run: ChainRun, initial: np.ndarray, step_rows: Callable[[int], np.ndarray],
    delay: int, progress: bool = False,
) -> Iterator[Record]:
    """The run's record in chunks: :func:`frame_chunks` as :func:`frame_record`, with a progress bar."""
    bar = sample_progress(run.total, "cosim", progress)
    try:
        for first, data in frame_chunks(initial, step_rows, frame_size=run.frame_size, delay=delay, total=run.total,
                                        chunk_samples=run.chunk_samples):
            yield frame_record(names, angle, planets, data, first, run)
            bar.update(len(data))
    finally:
        bar.close()
