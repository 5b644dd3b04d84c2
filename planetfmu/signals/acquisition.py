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
    """Streaming FIR decimation of internal-rate blocks.

    Internal sample 0 is the interval that starts ``delay_samples`` output
    samples before the first output instant; each pushed block continues the
    stream.  :meth:`push` returns every output sample whose filter window is
    complete.
    """

    def __init__(self, design: AntiAliasFilter, channels: int):
        self.design = design
        self._buffer = np.zeros((0, channels))

    def push(self, block: np.ndarray) -> np.ndarray:
        """Add internal samples (rows) and return the completed outputs (rows)."""
        h = self.design.taps
        L, T = self.design.oversampling, h.size
        buffer = np.concatenate([self._buffer, np.asarray(block, dtype=float)])
        count = (buffer.shape[0] - T) // L + 1 if buffer.shape[0] >= T else 0
        if count == 0:
            self._buffer = buffer
            return np.zeros((0, buffer.shape[1]))
        # Output k is the full convolution at buffer index k*L + T - 1; upfirdn
        # returns it at multiples of L, so shift with leading zeros to align.
        pad = (-(T - 1)) % L
        padded = np.concatenate([np.zeros((pad, buffer.shape[1])), buffer])
        full = scipy.signal.upfirdn(h, padded, up=1, down=L, axis=0)
        first = (T - 1 + pad) // L
        out = full[first : first + count]
        self._buffer = buffer[count * L :]
        return out

