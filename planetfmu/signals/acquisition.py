"""Anti-aliased acquisition, like a data-acquisition chain.

The stiffness jumps make the accelerations discontinuous, so their spectrum
decays only as 1/f and plain point samples fold it back into the band of
interest (about 30 dB below the mesh lines at 50 kHz).  Acquisition therefore
works as an integrating ADC followed by a digital decimation filter:

1. the engine returns the exact mean of every channel over each internal
   interval [j*dt, (j+1)*dt], dt = 1/(L*fs) with oversampling L (default 8);
2. a linear-phase FIR low-pass (Kaiser window, even length T = 2*L*D taps)
   filters the internal samples and keeps every L-th one.

The pass band ends at 0.4*fs (20 kHz at 50 kHz sampling) and the stop band
starts at 0.6*fs with ``attenuation_db`` (default 100 dB), so nothing folds
into [0, 0.4*fs]; [0.4, 0.5]*fs is the transition band.  The interval mean
costs a droop of sinc(f*dt): 0.04 dB at 0.4*fs, 1e-4 dB at 3 kHz.

Box and FIR together are symmetric about the output instants, so the batch
record has no delay: output k at t0 + k/fs uses internal intervals from
t0 - D/fs to t0 + (k + D)/fs.  A causal (streaming) use sees a delay of
exactly D output samples.

:class:`Decimator` is the one FIR of the package: the batch record
(:mod:`planetfmu.runs.batch`) pushes many output steps of internal samples at
once, the streaming gearbox (:mod:`planetfmu.runs.stream`) one step of L rows
at a time, and both get the same sums.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import scipy.signal

from ..errors import InputError

__all__ = ["AntiAliasFilter", "Decimator"]


@dataclass(frozen=True, eq=False)
class AntiAliasFilter:
    """Design of the decimation filter for one output sample rate.

    Parameters
    ----------
    sample_rate : float
        Output sample rate fs (Hz).
    oversampling : int
        L, internal rate over output rate (-), >= 2.
    attenuation_db : float
        Minimum stop-band attenuation (dB).
    passband : float
        Pass-band edge over fs (-); the stop band starts at 1 - passband.
    """

    sample_rate: float
    oversampling: int = 8
    attenuation_db: float = 100.0
    passband: float = 0.4

    def __post_init__(self):
        problems = []
        if not (math.isfinite(self.sample_rate) and self.sample_rate > 0):
            problems.append(f"sample_rate must be > 0 Hz, got {self.sample_rate!r}")
        if not isinstance(self.oversampling, int) or self.oversampling < 2:
            problems.append(f"oversampling must be an integer >= 2, got {self.oversampling!r}")
        if not 0 < self.passband < 0.5:
            problems.append(f"passband must be in (0, 0.5) of the sample rate, got {self.passband!r}")
        if not self.attenuation_db > 20:
            problems.append(f"attenuation_db must be > 20 dB, got {self.attenuation_db!r}")
        if problems:
            raise InputError("; ".join(problems))
        L = self.oversampling
        width = (1 - 2 * self.passband) / L  # transition width over the internal rate
        estimate = (self.attenuation_db - 7.95) / (2.285 * 2 * math.pi * width) + 1
        half_delay = math.ceil(estimate / (2 * L))
        taps = scipy.signal.firwin(
            2 * L * half_delay,
            0.5 / L,
            window=("kaiser", scipy.signal.kaiser_beta(self.attenuation_db)),
            fs=1.0,
        )
        taps.setflags(write=False)
        object.__setattr__(self, "taps", taps)
        object.__setattr__(self, "delay_samples", half_delay)

    @property
    def internal_rate(self) -> float:
        """L*fs (Hz)."""
        return self.oversampling * self.sample_rate

    @property
    def passband_edge(self) -> float:
        """Highest alias-free frequency (Hz)."""
        return self.passband * self.sample_rate

    @property
    def delay(self) -> float:
        """Delay of a causal use of the filter (s); the batch record has none."""
        return self.delay_samples / self.sample_rate


class Decimator:
    """The package's one FIR decimator: streaming, for batch records and the stream alike.

    Internal samples (rows, one column per channel) are pushed in blocks of
    any size; :meth:`push` returns every output whose filter window is
    complete.  Output m is the convolution of the taps with the internal
    samples m*L .. m*L + T - 1 counted from the first row ever pushed (the
    newest sample meets ``taps[0]``), so the first output needs T rows and
    every further L rows complete one more.  A batch record pushes the
    internal samples of many outputs at once (its internal sample 0 is the
    interval that starts ``delay_samples`` output samples before its first
    output instant); :class:`planetfmu.runs.stream.GearboxStream` pushes the
    L rows of one communication step and gets one output back.

    Parameters
    ----------
    design : AntiAliasFilter
        The filter (taps, oversampling L).
    channels : int
        Columns of every pushed block (-).
    """

    def __init__(self, design: AntiAliasFilter, channels: int):
        if isinstance(channels, bool) or not isinstance(channels, (int, np.integer)) or channels < 1:
            raise InputError(f"channels must be an integer >= 1, got {channels!r}")
        self.design = design
        self.channels = int(channels)
        # Reversed taps: a window of rows (oldest first) times this is the convolution.
        self._kernel = np.ascontiguousarray(design.taps[::-1])
        self._taps, self._step = design.taps.size, design.oversampling  # T and L, read every push
        self._buffer = np.zeros((2 * design.taps.size, self.channels))
        self._start = 0  # first row still needed by a coming output
        self._end = 0  # one past the last row pushed

    @property
    def pending(self) -> np.ndarray:
        """The internal samples held for outputs to come (rows, a copy)."""
        return self._buffer[self._start : self._end].copy()

    def get_state(self) -> dict:
        """The held samples as plain JSON-ready values (for an FMU state)."""
        return {"pending": self.pending.tolist()}

    def set_state(self, state: dict) -> None:
        """Restore :meth:`get_state` of a decimator of the same design and channels.

        Raises
        ------
        InputError
            If ``state`` does not fit (its pending rows cannot come from this
            decimator); the decimator is then unchanged.
        """
        try:
            rows = np.array(state["pending"], dtype=float)
        except (KeyError, TypeError, ValueError) as error:
            raise InputError(f"not a decimator state: {error}") from None
        if rows.size == 0:
            rows = np.zeros((0, self.channels))
        T = self.design.taps.size
        # A push leaves fewer than T rows: T of them would have completed an output.
        if rows.ndim != 2 or rows.shape[1] != self.channels or rows.shape[0] >= T:
            raise InputError(
                f"decimator state: pending must hold fewer than {T} rows of {self.channels} channels, "
                f"got shape {rows.shape}"
            )
        self._buffer = np.zeros((max(2 * T, 2 * rows.shape[0]), self.channels))
        self._buffer[: rows.shape[0]] = rows
        self._start, self._end = 0, rows.shape[0]

    def push(self, block: np.ndarray) -> np.ndarray:
        """Add internal samples (rows) and return the completed outputs (rows, possibly none).

        Raises
        ------
        InputError
            If ``block`` is not a 2-D array of ``channels`` columns; nothing
            is then added.
        """
        if type(block) is not np.ndarray or block.dtype != np.float64:  # a stream's step: no conversion to pay
            block = np.asarray(block, dtype=float)
        if block.ndim != 2 or block.shape[1] != self.channels:
            raise InputError(f"block must be a 2-D array of {self.channels} columns, got shape {block.shape}")
        end = self._end + len(block)
        if end <= len(self._buffer):  # the usual case, inline: room behind the pending rows
            self._buffer[self._end : end] = block
            self._end = end
        else:
            self._store(block)
        T, L = self._taps, self._step
        start = self._start
        available = self._end - start
        if available < T:
            return np.zeros((0, self.channels))
        count = (available - T) // L + 1
        if count == 1:  # a stream's step: the window at once, no view of all the pending rows
            self._start = start + L
            return (self._kernel @ self._buffer[start : start + T])[None, :]
        # Every output window at once, as overlapping views (no copy).
        data = self._buffer[start : self._end]
        rows, cols = data.strides
        windows = np.lib.stride_tricks.as_strided(
            data, shape=(count, T, self.channels), strides=(L * rows, rows, cols), writeable=False
        )
        self._start = start + count * L
        return np.matmul(self._kernel, windows)

    def _store(self, block: np.ndarray) -> None:
        """Append ``block`` behind the pending rows, compacting or growing the buffer when full."""
        n = len(block)
        if self._end + n > len(self._buffer):
            pending = self._buffer[self._start : self._end]
            needed = pending.shape[0] + n
            floor = 2 * self.design.taps.size
            if needed <= self._buffer.shape[0] <= 4 * max(floor, needed):
                self._buffer[: pending.shape[0]] = pending  # numpy copies overlapping rows safely
            else:  # too small, or far too large after a big block: reallocate
                fresh = np.zeros((max(floor, needed), self.channels))
                fresh[: pending.shape[0]] = pending
                self._buffer = fresh
            self._start, self._end = 0, pending.shape[0]
        self._buffer[self._end : self._end + n] = block
        self._end += n
