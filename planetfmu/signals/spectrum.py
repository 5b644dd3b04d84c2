"""Amplitude spectrum and the sideband lines k*f_mesh + m*f_c.

The spectrum is taken over a whole number of carrier revolutions (to the
nearest sample), so that the frequency resolution is f_c/revolutions and every
line k*f_mesh + m*f_c = (k*Zr + m)*f_c falls on a bin, to within the rounding
of the revolutions to whole samples: line j = (k*Zr + m)*revolutions sits up
to j/(2*count) bins off its bin, count being the samples analysed (0.02 bins
at 3000 Hz in the paper's 16-revolution run, which leaves a leakage floor
about 70 dB down with the Hann window).  A Hann window, corrected for its
coherent gain, makes a sinusoid of amplitude A show a peak of A.

Which lines a fixed transducer sees (docs/model.md, 'Sidebands'):

* ``paper`` coupling (every V_i the same ring signal): only m a multiple of N;
* ``per-planet`` coupling (V_i planet i's own vibration): only (k*Zr + m) a
  multiple of N (McFadden & Smith 1985; Inalpolat & Kahraman 2009).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..errors import InputError

__all__ = ["Spectrum", "Line", "amplitude_spectrum", "sideband_lines", "lines_to_rows", "LINE_COLUMNS"]


@dataclass(frozen=True)
class Spectrum:
    """One-sided amplitude spectrum.

    Attributes
    ----------
    frequency : ndarray
        Bin frequencies (Hz).
    amplitude : ndarray
        Peak amplitude of each bin (unit of the signal, e.g. m/s^2).
    revolutions : int
        Carrier revolutions analysed.
    resolution : float
        Bin spacing (Hz).
    """

    frequency: np.ndarray
    amplitude: np.ndarray
    revolutions: int
    resolution: float

    def amplitude_at(self, frequency: float) -> float:
        """Amplitude of the bin nearest to ``frequency`` (Hz); NaN outside the spectrum."""
        index = int(round(frequency / self.resolution))
        if not 0 <= index < self.amplitude.size:
            return float("nan")
        return float(self.amplitude[index])


def amplitude_spectrum(signal, sample_rate: float, carrier_frequency: float) -> Spectrum:
    """Hann-windowed amplitude spectrum over the whole carrier revolutions in ``signal``.

    Parameters
    ----------
    signal : array_like (K,)
        Uniformly sampled signal, starting at any carrier angle.
    sample_rate : float
        fs (Hz).
    carrier_frequency : float
        f_c (Hz), > 0.

    Raises
    ------
    InputError
        If the record holds less than one carrier revolution.
    """
    x = np.asarray(signal, dtype=float)
    if not carrier_frequency > 0:
        raise InputError(f"carrier_frequency must be > 0 Hz, got {carrier_frequency!r}")
    # A record of R revolutions holds round(R*fs/f_c) samples, up to half a
    # sample short of R exact revolutions: count that as R, not R - 1.
    revolutions = int(math.floor((x.size + 0.5) * carrier_frequency / sample_rate + 1e-9))
    if revolutions < 1:
        raise InputError(
            f"the record ({x.size} samples at {sample_rate:g} Hz) is shorter than one carrier revolution"
        )
    count = int(round(revolutions * sample_rate / carrier_frequency))
    count = min(count, x.size)
    x = x[:count]
    window = np.hanning(count + 1)[:-1]  # periodic Hann: exact on whole periods
    amplitude = 2 * np.abs(np.fft.rfft(x * window)) / window.sum()
    amplitude[0] /= 2
    resolution = sample_rate / count
    return Spectrum(np.arange(amplitude.size) * resolution, amplitude, revolutions, resolution)


LINE_COLUMNS = (
    "frequency_hz",
    "harmonic",
    "order",
    "label",
    "amplitude",
    "level_db",
    "paper_rule",
    "per_planet_rule",
)


@dataclass(frozen=True)
class Line:
    """A line k*f_mesh + m*f_c of the spectrum.

    Attributes
    ----------
    harmonic, order : int
        k and m.
    frequency_hz : float
        k*f_mesh + m*f_c (Hz).
    amplitude : float
        Spectrum amplitude there (signal unit).
    level_db : float
        20*log10 of the amplitude over the strongest line of all harmonics
        analysed together (dB, <= 0), so a harmonic that is absent shows as
        far below 0 dB.
    paper_rule, per_planet_rule : bool
        Whether the ``paper`` (m multiple of N) and ``per-planet``
        ((k*Zr + m) multiple of N) rules allow the line.
    """

    harmonic: int
    order: int
    frequency_hz: float
    amplitude: float
    level_db: float
    paper_rule: bool
    per_planet_rule: bool

    @property
    def label(self) -> str:
        if self.order == 0:
            return f"{self.harmonic}*GMF"
        sign = "+" if self.order > 0 else "-"
        return f"{self.harmonic}*GMF {sign} {abs(self.order)}*fc"


def sideband_lines(
    spectrum: Spectrum,
    *,
    mesh_frequency: float,
    carrier_frequency: float,
    ring_teeth: int,
    planets: int,
    harmonics=(1, 2, 3),
    orders: int = 12,
) -> list[Line]:
    """The lines k*f_mesh + m*f_c for k in ``harmonics`` and |m| <= ``orders``.

    Parameters
    ----------
    spectrum : Spectrum
    mesh_frequency, carrier_frequency : float
        f_mesh and f_c (Hz).
    ring_teeth, planets : int
        Zr and N, for the selection rules.
    harmonics : iterable of int
        Mesh harmonics k >= 1.
    orders : int
        Largest |m| (>= 0).
    """
    harmonics = [int(k) for k in harmonics]
    if not harmonics or any(k < 1 for k in harmonics):
        raise InputError(f"harmonics must be integers >= 1, got {harmonics}")
    if not isinstance(orders, int) or orders < 0:
        raise InputError(f"orders must be an integer >= 0, got {orders!r}")
    rows = [
        (k, m, k * mesh_frequency + m * carrier_frequency)
        for k in harmonics
        for m in range(-orders, orders + 1)
    ]
    amplitudes = [spectrum.amplitude_at(f) for _, _, f in rows]
    strongest = max((a for a in amplitudes if np.isfinite(a)), default=float("nan"))
    lines = []
    for (k, m, f), a in zip(rows, amplitudes):
        level = 20 * math.log10(a / strongest) if a > 0 and strongest > 0 else float("-inf")
        lines.append(Line(k, m, f, a, level, m % planets == 0, (k * ring_teeth + m) % planets == 0))
    return lines


def lines_to_rows(lines: list[Line]) -> list[dict]:
    """Lines as dicts with the keys of :data:`LINE_COLUMNS` (for CSV and tables)."""
    return [
        {
            "frequency_hz": line.frequency_hz,
            "harmonic": line.harmonic,
            "order": line.order,
            "label": line.label,
            "amplitude": line.amplitude,
            "level_db": line.level_db,
            "paper_rule": line.paper_rule,
            "per_planet_rule": line.per_planet_rule,
        }
        for line in lines
    ]
