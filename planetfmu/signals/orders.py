"""Order tracking and short-time spectra of records at varying speed.

A run-up sweeps every speed-locked line (the mesh harmonics, their
sidebands) across fixed frequencies (the natural frequencies).  Two views
separate them:

* the **spectrogram** (:func:`spectrogram`): Hann-windowed short-time
  amplitude spectra over time; fixed frequencies are horizontal lines and a
  speed-locked line follows its order times the rotation frequency;
* the **order domain** (:func:`resample_to_angle`, :func:`order_spectrum`,
  :func:`order_map`, :func:`order_track`): the signal resampled at uniform
  steps of a rotation angle (computed order tracking), so a line locked to
  that rotation has a fixed order, the number of its periods per
  revolution, whatever the speed, and a fixed frequency f_n sits at the
  order f_n/f_rot.

Nothing here is specific to the gearbox: any record with sample instants
(s), an unwrapped rotation angle at those instants (rad, increasing) and a
signal will do; a record of :func:`planetfmu.simulate` or a master gives
``record.time``, ``record.carrier_angle`` and ``record.signal`` (carrier
orders: the mesh is order Zr), and the sun's angle is the carrier's times
(Zs + Zr)/Zs.

Amplitudes are peak amplitudes in the unit of the signal: a sinusoid of
amplitude A (in time, or in angle at a fixed order) shows a peak of A, the
Hann window corrected for its coherent gain, as in
:func:`planetfmu.signals.spectrum.amplitude_spectrum`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..errors import InputError

__all__ = [
    "AngleSignal",
    "OrderSpectrum",
    "OrderMap",
    "OrderTrack",
    "Spectrogram",
    "Ridge",
    "resample_to_angle",
    "order_spectrum",
    "order_map",
    "order_track",
    "spectrogram",
    "ridge",
    "parabolic_peak",
    "MAX_SAMPLES_PER_REVOLUTION",
]

TWO_PI = 2 * math.pi
# The default angular sampling never exceeds this many samples per revolution
# (2**22: 32 MB per revolution); a slower rotation needs an explicit choice.
MAX_SAMPLES_PER_REVOLUTION = 2**22


# --------------------------------------------------------------------------- validation


def _signal_arrays(time, angle, signal) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The three arrays of a record as float64, checked; InputError naming the array and the rule."""
    arrays = {}
    for name, values in (("time", time), ("angle", angle), ("signal", signal)):
        try:
            array = np.asarray(values, dtype=float)
        except (TypeError, ValueError):
            raise InputError(f"{name} must be a 1-D array of numbers") from None
        if array.ndim != 1:
            raise InputError(f"{name} must be a 1-D array, got shape {array.shape}")
        bad = np.flatnonzero(~np.isfinite(array))
        if bad.size:
            raise InputError(f"{name} must be finite (sample {bad[0]} is {array[bad[0]]!r})")
        arrays[name] = array
    t, theta, x = arrays["time"], arrays["angle"], arrays["signal"]
    if not t.size == theta.size == x.size:
        raise InputError(f"time, angle and signal must have one length, got {t.size}, {theta.size} and {x.size}")
    if t.size < 4:
        raise InputError(f"a record needs at least 4 samples, got {t.size}")
    step = np.diff(t)
    if np.any(step <= 0):
        raise InputError(f"time must increase strictly (sample {int(np.flatnonzero(step <= 0)[0]) + 1})")
    turn = np.diff(theta)
    if np.any(turn <= 0):
        raise InputError(
            f"angle must increase strictly, the rotation may not stop or reverse "
            f"(sample {int(np.flatnonzero(turn <= 0)[0]) + 1}); unwrap it first (numpy.unwrap)"
        )
    return t, theta, x


def _positive(name: str, value, *, integer: bool = False):
    """``value`` as a float (an int with ``integer``) if it is a finite number > 0; InputError naming ``name``."""
    if isinstance(value, bool) or not isinstance(value, (int, float, np.integer, np.floating)):
        raise InputError(f"{name} must be a number > 0, got {value!r}")
    if integer and (not float(value).is_integer()):
        raise InputError(f"{name} must be an integer >= 1, got {value!r}")
    if not (math.isfinite(value) and value > 0):
        raise InputError(f"{name} must be a finite number > 0, got {value!r}")
    return int(value) if integer else float(value)


def _overlap(value) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float, np.integer, np.floating)):
        raise InputError(f"overlap must be a number in [0, 1), got {value!r}")
    if not 0 <= value < 1:
        raise InputError(f"overlap must be in [0, 1) (a fraction of a segment), got {value!r}")
    return float(value)


def _hann(count: int) -> np.ndarray:
    """Periodic Hann window: exact on whole periods, coherent gain 1/2."""
    return 0.5 - 0.5 * np.cos(TWO_PI * np.arange(count) / count)


# --------------------------------------------------------------------------- angle domain


@dataclass(frozen=True, eq=False)
class AngleSignal:
    """A signal sampled at uniform steps of a rotation angle.

    Attributes
    ----------
    angle : ndarray (J,)
        Angle of each sample (rad): the record's first angle plus j*2*pi/P.
    time : ndarray (J,)
        Instant at which the rotation reaches each angle (s).
    signal : ndarray (J,)
        The signal at those instants (unit of the signal).
    samples_per_revolution : int
        P (-), so orders up to P/2 are represented.

    Its methods :meth:`order_spectrum`, :meth:`order_map` and
    :meth:`order_track` analyse it without resampling again.
    """

    angle: np.ndarray
    time: np.ndarray
    signal: np.ndarray
    samples_per_revolution: int

    @property
    def revolutions(self) -> float:
        """Revolutions covered (-): samples over P."""
        return self.signal.size / self.samples_per_revolution

    # The analyses of one resampling, so a record resampled once serves several.

    def order_spectrum(self, *, max_order: float | None = None, padding: int = 1) -> "OrderSpectrum":
        """:func:`order_spectrum` of this resampled signal (options and errors as there)."""
        return _order_spectrum(self, max_order, padding)

    def order_map(self, *, revolutions: float = 1.0, overlap: float = 0.75, max_order: float | None = None,
                  padding: int = 1) -> "OrderMap":
        """:func:`order_map` of this resampled signal (options and errors as there)."""
        return _order_map(self, revolutions, overlap, max_order, padding)

    def order_track(self, order: float, *, revolutions: float = 1.0, overlap: float = 0.75) -> "OrderTrack":
        """:func:`order_track` of this resampled signal (options and errors as there)."""
        return _order_track(self, order, revolutions, overlap)


def _default_samples_per_revolution(theta: np.ndarray) -> int:
    """The smallest power of two whose angular step is no coarser than the record's finest one."""
    finest = float(np.min(np.diff(theta)))
    needed = TWO_PI / finest
    if needed > MAX_SAMPLES_PER_REVOLUTION:
        raise InputError(
            f"the rotation turns only {finest:.3g} rad between two samples somewhere, which would need "
            f"{needed:.3g} samples per revolution (more than {MAX_SAMPLES_PER_REVOLUTION}); give "
            f"samples_per_revolution explicitly and low-pass the signal below order samples_per_revolution/2"
        )
    return 1 << max(2, math.ceil(math.log2(needed) - 1e-12))


def resample_to_angle(time, angle, signal, *, samples_per_revolution: int | None = None) -> AngleSignal:
    """Resample a signal at uniform steps of its rotation angle (computed order tracking).

    The instant of each angle sample comes from a cubic spline of time over
    angle, the signal's value there from a cubic spline of the signal over
    time.  By default the angular step is no coarser than the record's
    finest one, so the resampling only interpolates and nothing aliases: a
    signal band-limited to the record's Nyquist frequency fs/2 has no
    content above order P/2 at any speed.  A smaller ``samples_per_revolution``
    folds every component above order P/2 at its speed back into the order
    range: low-pass the signal first.

    Parameters
    ----------
    time : array_like (K,)
        Strictly increasing sample instants (s), not necessarily uniform.
    angle : array_like (K,)
        Unwrapped rotation angle at those instants (rad), strictly increasing.
    signal : array_like (K,)
        The signal (any unit).
    samples_per_revolution : int, optional
        P (-), >= 4.  Default: the smallest power of two with
        2*pi/P <= the smallest angle step of the record.

    Returns
    -------
    AngleSignal
        Samples from the first angle on, up to the last angle of the record.

    Raises
    ------
    InputError
        If the arrays are not 1-D, finite and of one length (>= 4), time or
        angle do not increase strictly, ``samples_per_revolution`` is not an
        integer >= 4, the record covers less than 4 angle samples, or the
        default P would exceed :data:`MAX_SAMPLES_PER_REVOLUTION`.
    """
    from scipy.interpolate import CubicSpline

    t, theta, x = _signal_arrays(time, angle, signal)
    if samples_per_revolution is None:
        P = _default_samples_per_revolution(theta)
    else:
        P = _positive("samples_per_revolution", samples_per_revolution, integer=True)
        if P < 4:
            raise InputError(f"samples_per_revolution must be >= 4, got {P}")
    count = int(math.floor((theta[-1] - theta[0]) * P / TWO_PI * (1 + 1e-12))) + 1
    if count < 4:
        raise InputError(
            f"the record turns {theta[-1] - theta[0]:.3g} rad, fewer than 4 steps of 2*pi/{P}; "
            f"raise samples_per_revolution or give a longer record"
        )
    grid = theta[0] + TWO_PI * np.arange(count) / P
    grid[-1] = min(grid[-1], theta[-1])
    instants = CubicSpline(theta, t)(grid)
    instants = np.clip(instants, t[0], t[-1])
    values = CubicSpline(t, x)(instants)
    return AngleSignal(grid, instants, values, P)


@dataclass(frozen=True, eq=False)
class OrderSpectrum:
    """One-sided amplitude spectrum over orders of a rotation.

    Attributes
    ----------
    order : ndarray (O,)
        Orders (periods per revolution, -), from 0 in steps of ``resolution``.
    amplitude : ndarray (O,)
        Peak amplitude at each order (unit of the signal).
    revolutions : float
        Revolutions analysed (-).
    resolution : float
        Order spacing (-): 1/(revolutions*padding).
    """

    order: np.ndarray
    amplitude: np.ndarray
    revolutions: float
    resolution: float

    def amplitude_at(self, order: float) -> float:
        """Amplitude of the order bin nearest to ``order``; NaN outside the spectrum."""
        index = int(round(order / self.resolution))
        if not 0 <= index < self.amplitude.size:
            return float("nan")
        return float(self.amplitude[index])


def _padding(value) -> int:
    return _positive("padding", value, integer=True)


def _segment_spectrum(segment: np.ndarray, window: np.ndarray, size: int, bins: int) -> np.ndarray:
    """Peak amplitudes of the first ``bins`` bins of the ``size``-point spectrum of a windowed segment.

    One-sided: every bin is doubled but DC and, for an even ``size``, the
    Nyquist bin (order P/2), which have no negative twin (as :func:`spectrogram`).
    """
    amplitude = 2 * np.abs(np.fft.rfft(segment * window, size)[:bins]) / window.sum()
    amplitude[0] /= 2
    if size % 2 == 0 and bins == size // 2 + 1:
        amplitude[-1] /= 2
    return amplitude


def _max_order_bins(max_order, samples: int, P: int, padding: int) -> int:
    """Number of order bins up to ``max_order`` (all below P/2 when None)."""
    size = samples * padding
    available = size // 2 + 1
    if max_order is None:
        return available
    limit = _positive("max_order", max_order)
    if limit > P / 2:
        raise InputError(
            f"max_order ({limit:g}) must not exceed half the samples per revolution ({P}/2 = {P / 2:g})"
        )
    resolution = P / size  # orders per bin
    return min(available, int(math.floor(limit / resolution + 1e-9)) + 1)


def order_spectrum(
    time, angle, signal, *, samples_per_revolution: int | None = None, max_order: float | None = None,
    padding: int = 1,
) -> OrderSpectrum:
    """Hann-windowed amplitude spectrum over the whole revolutions of a record.

    The record is resampled at uniform angle (:func:`resample_to_angle`) and
    cut to whole revolutions, so integer orders fall on bins (with
    ``padding`` 1, the order resolution is 1/revolutions) and a component
    A*cos(o*angle + phase) shows a peak of A at order o however the speed
    varied.

    Parameters
    ----------
    time, angle, signal : array_like (K,)
        As :func:`resample_to_angle`.
    samples_per_revolution : int, optional
        As :func:`resample_to_angle`.
    max_order : float, optional
        Keep orders up to this one (<= P/2); default all.
    padding : int
        Zero-padding factor (>= 1): bins ``padding`` times finer, for locating peaks.

    Returns
    -------
    OrderSpectrum

    Raises
    ------
    InputError
        For the reasons of :func:`resample_to_angle`, if the record turns
        less than one revolution, or for an invalid ``max_order`` or ``padding``.
    """
    resampled = resample_to_angle(time, angle, signal, samples_per_revolution=samples_per_revolution)
    return resampled.order_spectrum(max_order=max_order, padding=padding)


def _order_spectrum(resampled: AngleSignal, max_order, padding) -> OrderSpectrum:
    padding = _padding(padding)
    P = resampled.samples_per_revolution
    revolutions = resampled.signal.size // P
    if revolutions < 1:
        raise InputError(
            f"the record turns {resampled.revolutions:.3g} revolutions; an order spectrum needs at least one"
        )
    count = revolutions * P
    bins = _max_order_bins(max_order, count, P, padding)
    amplitude = _segment_spectrum(resampled.signal[:count], _hann(count), count * padding, bins)
    resolution = 1.0 / (revolutions * padding)
    return OrderSpectrum(np.arange(bins) * resolution, amplitude, float(revolutions), resolution)


def _segments(resampled: AngleSignal, revolutions: float, overlap: float) -> tuple[int, int, np.ndarray]:
    """Samples per segment, hop and the first sample of every segment that fits."""
    P = resampled.samples_per_revolution
    length = int(round(revolutions * P))
    if length < 4:
        raise InputError(
            f"revolutions ({revolutions:g}) gives {length} angle samples per segment at {P} per revolution; "
            f"at least 4 are needed"
        )
    if length > resampled.signal.size:
        raise InputError(
            f"a segment of {revolutions:g} revolutions is longer than the record ({resampled.revolutions:.3g} revolutions)"
        )
    hop = max(1, int(round(length * (1 - overlap))))
    starts = np.arange(0, resampled.signal.size - length + 1, hop)
    return length, hop, starts


def _segment_times(resampled: AngleSignal, starts: np.ndarray, length: int) -> tuple[np.ndarray, np.ndarray]:
    """Instant of each segment's centre angle (s) and the rotation frequency there (Hz).

    The Hann window of a segment is centred on sample start + length/2; the
    rotation frequency there is 1/(P*dt/dj), dt/dj the central difference of
    the resampled instants (exact to second order in the angle step).
    """
    t = resampled.time
    index = np.arange(t.size)
    middle = starts + length / 2
    centre = np.interp(middle, index, t)
    seconds_per_sample = np.interp(middle, index, np.gradient(t))
    return centre, 1.0 / (resampled.samples_per_revolution * seconds_per_sample)


@dataclass(frozen=True, eq=False)
class OrderMap:
    """Order spectra of successive segments of a record: amplitude over order and speed.

    Attributes
    ----------
    order : ndarray (O,)
        Orders (-), from 0 in steps of ``resolution``.
    time : ndarray (S,)
        Instant at which each segment's centre angle is reached (s).
    rotation_frequency : ndarray (S,)
        Rotation frequency at each segment's centre angle (Hz).
    amplitude : ndarray (S, O)
        Peak amplitude (unit of the signal).
    revolutions : float
        Revolutions per segment (-).
    resolution : float
        Order spacing (-): 1/(revolutions*padding).
    """

    order: np.ndarray
    time: np.ndarray
    rotation_frequency: np.ndarray
    amplitude: np.ndarray
    revolutions: float
    resolution: float


def order_map(
    time, angle, signal, *, revolutions: float = 1.0, overlap: float = 0.75, max_order: float | None = None,
    samples_per_revolution: int | None = None, padding: int = 1,
) -> OrderMap:
    """Order spectra of Hann-windowed segments of equal angle along a record.

    Each segment spans ``revolutions`` of the rotation, so the order
    resolution is the same at every speed (1/revolutions) while the time a
    segment covers shrinks as the speed grows.

    Parameters
    ----------
    time, angle, signal : array_like (K,)
        As :func:`resample_to_angle`.
    revolutions : float
        Segment length in revolutions (> 0); a whole number puts integer
        orders on bins.
    overlap : float
        Overlap of successive segments, a fraction in [0, 1).
    max_order : float, optional
        Keep orders up to this one (<= P/2); default all.
    samples_per_revolution : int, optional
        As :func:`resample_to_angle`.
    padding : int
        Zero-padding factor (>= 1).

    Returns
    -------
    OrderMap

    Raises
    ------
    InputError
        For the reasons of :func:`resample_to_angle`, if a segment is longer
        than the record, or for an invalid option.
    """
    resampled = resample_to_angle(time, angle, signal, samples_per_revolution=samples_per_revolution)
    return resampled.order_map(revolutions=revolutions, overlap=overlap, max_order=max_order, padding=padding)


def _order_map(resampled: AngleSignal, revolutions, overlap, max_order, padding) -> OrderMap:
    revolutions = _positive("revolutions", revolutions)
    overlap = _overlap(overlap)
    padding = _padding(padding)
    P = resampled.samples_per_revolution
    length, _, starts = _segments(resampled, revolutions, overlap)
    bins = _max_order_bins(max_order, length, P, padding)
    window = _hann(length)
    amplitude = np.empty((starts.size, bins))
    for row, start in enumerate(starts):
        amplitude[row] = _segment_spectrum(resampled.signal[start : start + length], window, length * padding, bins)
    centre, frequency = _segment_times(resampled, starts, length)
    resolution = P / (length * padding)
    return OrderMap(np.arange(bins) * resolution, centre, frequency, amplitude, length / P, resolution)


@dataclass(frozen=True, eq=False)
class OrderTrack:
    """The amplitude of one order along a record.

    Attributes
    ----------
    order : float
        The order tracked (-).
    time : ndarray (S,)
        Instant of each segment's centre angle (s).
    rotation_frequency : ndarray (S,)
        Rotation frequency at each segment's centre angle (Hz); the order's
        frequency there is order*rotation_frequency.
    amplitude : ndarray (S,)
        Peak amplitude of the order in each segment (unit of the signal).
    revolutions : float
        Revolutions per segment (-).
    """

    order: float
    time: np.ndarray
    rotation_frequency: np.ndarray
    amplitude: np.ndarray
    revolutions: float

    @property
    def frequency(self) -> np.ndarray:
        """Frequency of the tracked order in each segment (Hz)."""
        return self.order * self.rotation_frequency


def order_track(
    time, angle, signal, order: float, *, revolutions: float = 1.0, overlap: float = 0.75,
    samples_per_revolution: int | None = None,
) -> OrderTrack:
    """Amplitude of one order in Hann-windowed segments of equal angle.

    The amplitude is the windowed Fourier coefficient at exactly ``order``
    (no bin rounding, so any real order, e.g. a sun order of a carrier
    angle), 2*|sum(w*x*exp(-i*order*angle))|/sum(w).  Neighbouring orders
    leak in through the window: with ``revolutions`` R the Hann window has
    zeros at order offsets that are multiples of 1/R from 2/R on, so orders
    spaced by at least 2/R are separated.

    Parameters
    ----------
    time, angle, signal : array_like (K,)
        As :func:`resample_to_angle`.
    order : float
        The order to track (> 0, < P/2).
    revolutions, overlap, samples_per_revolution
        As :func:`order_map`.

    Returns
    -------
    OrderTrack

    Raises
    ------
    InputError
        As :func:`order_map`, or if ``order`` is not a number in (0, P/2).
    """
    resampled = resample_to_angle(time, angle, signal, samples_per_revolution=samples_per_revolution)
    return resampled.order_track(order, revolutions=revolutions, overlap=overlap)


def _order_track(resampled: AngleSignal, order, revolutions, overlap) -> OrderTrack:
    order = _positive("order", order)
    revolutions = _positive("revolutions", revolutions)
    overlap = _overlap(overlap)
    P = resampled.samples_per_revolution
    if order >= P / 2:
        raise InputError(f"order ({order:g}) must be below half the samples per revolution ({P}/2 = {P / 2:g})")
    length, _, starts = _segments(resampled, revolutions, overlap)
    window = _hann(length)
    # Relative to the segment start the phasor is the same for every segment; the
    # start's own phase only turns the coefficient, which |.| discards.
    phasor = np.exp(-1j * order * TWO_PI * np.arange(length) / P) * window
    amplitude = np.array([abs(resampled.signal[s : s + length] @ phasor) for s in starts]) * 2 / window.sum()
    centre, frequency = _segment_times(resampled, starts, length)
    return OrderTrack(order, centre, frequency, amplitude, length / P)


# --------------------------------------------------------------------------- time domain


@dataclass(frozen=True, eq=False)
class Spectrogram:
    """Short-time amplitude spectra of a uniformly sampled signal.

    Attributes
    ----------
    time : ndarray (S,)
        Centre of each segment (s).
    frequency : ndarray (F,)
        Bin frequencies (Hz), from 0 in steps of ``resolution``.
    amplitude : ndarray (S, F)
        Peak amplitude (unit of the signal).
    window_duration : float
        Segment length (s).
    resolution : float
        Bin spacing (Hz): sample rate over the FFT length.
    """

    time: np.ndarray
    frequency: np.ndarray
    amplitude: np.ndarray
    window_duration: float
    resolution: float


def spectrogram(
    signal, sample_rate: float, *, window_duration: float, overlap: float = 0.75, padding: int = 1,
    max_frequency: float | None = None, start_time: float = 0.0,
) -> Spectrogram:
    """Hann-windowed short-time amplitude spectra (scipy.signal.stft).

    Parameters
    ----------
    signal : array_like (K,)
        Uniformly sampled signal.
    sample_rate : float
        fs (Hz), > 0.
    window_duration : float
        Segment length (s); rounded to whole samples, at least 4 and at most the record.
    overlap : float
        Overlap of successive segments, a fraction in [0, 1).
    padding : int
        Zero-padding factor (>= 1): bins ``padding`` times finer than 1/window_duration.
    max_frequency : float, optional
        Keep bins up to this frequency (Hz, <= fs/2); default all.
    start_time : float
        Instant of the first sample (s), so that ``time`` is absolute.

    Returns
    -------
    Spectrogram

    Raises
    ------
    InputError
        If the signal is not a finite 1-D array, or an option is out of range.
    """
    import scipy.signal

    try:
        x = np.asarray(signal, dtype=float)
    except (TypeError, ValueError):
        raise InputError("signal must be a 1-D array of numbers") from None
    if x.ndim != 1:
        raise InputError(f"signal must be a 1-D array, got shape {x.shape}")
    if not np.all(np.isfinite(x)):
        raise InputError(f"signal must be finite (sample {int(np.flatnonzero(~np.isfinite(x))[0])} is not)")
    fs = _positive("sample_rate", sample_rate)
    duration = _positive("window_duration", window_duration)
    overlap = _overlap(overlap)
    padding = _padding(padding)
    if isinstance(start_time, bool) or not isinstance(start_time, (int, float, np.integer, np.floating)) or not math.isfinite(start_time):
        raise InputError(f"start_time must be a finite number (s), got {start_time!r}")
    length = int(round(duration * fs))
    if length < 4:
        raise InputError(f"window_duration ({duration:g} s) holds {length} samples at {fs:g} Hz; at least 4 are needed")
    if length > x.size:
        raise InputError(f"window_duration ({duration:g} s, {length} samples) is longer than the signal ({x.size} samples)")
    hop = max(1, int(round(length * (1 - overlap))))
    size = length * padding
    frequency, centres, z = scipy.signal.stft(
        x, fs=fs, window="hann", nperseg=length, noverlap=length - hop, nfft=size, detrend=False,
        return_onesided=True, boundary=None, padded=False, scaling="spectrum",
    )
    # "spectrum" scaling divides by the window's sum: a sinusoid of amplitude A gives A/2.
    amplitude = 2 * np.abs(z.T)
    amplitude[:, 0] /= 2
    if size % 2 == 0:
        amplitude[:, -1] /= 2
    if max_frequency is not None:
        limit = _positive("max_frequency", max_frequency)
        if limit > fs / 2 * (1 + 1e-12):
            raise InputError(f"max_frequency ({limit:g} Hz) must not exceed fs/2 ({fs / 2:g} Hz)")
        keep = frequency <= limit * (1 + 1e-12)
        frequency, amplitude = frequency[keep], amplitude[:, keep]
    return Spectrogram(centres + float(start_time), frequency, np.ascontiguousarray(amplitude), length / fs, fs / size)


@dataclass(frozen=True, eq=False)
class Ridge:
    """The strongest line of each spectrum near an expected frequency.

    Attributes
    ----------
    time : ndarray (S,)
        Segment centres (s).
    expected : ndarray (S,)
        The frequency searched around (Hz).
    frequency : ndarray (S,)
        The peak (Hz), refined by a parabola through the log amplitudes of
        its bin and the two neighbours.
    amplitude : ndarray (S,)
        Amplitude of the peak bin (unit of the signal).
    """

    time: np.ndarray
    expected: np.ndarray
    frequency: np.ndarray
    amplitude: np.ndarray


def ridge(spectra: Spectrogram, expected, *, band: float = 0.1) -> Ridge:
    """Follow a line through a spectrogram: per segment, the peak within +/-band*expected.

    Parameters
    ----------
    spectra : Spectrogram
    expected : float or array_like (S,)
        Expected frequency of the line in each segment (Hz, > 0), e.g.
        order*f_rot at the segment centres.
    band : float
        Half-width of the search window relative to ``expected`` (> 0).

    Returns
    -------
    Ridge

    Raises
    ------
    InputError
        If ``expected`` is not positive and finite, of one value or one per
        segment, ``band`` is not > 0, or a search window holds no bin.
    """
    band = _positive("band", band)
    try:
        f0 = np.broadcast_to(np.asarray(expected, dtype=float), spectra.time.shape).copy()
    except (TypeError, ValueError):
        raise InputError(
            f"expected must be one frequency or one per segment ({spectra.time.size}), got {np.shape(expected)}"
        ) from None
    if not np.all(np.isfinite(f0) & (f0 > 0)):
        raise InputError("expected must hold finite frequencies > 0 Hz")
    f = spectra.frequency
    peaks, amplitudes = np.empty_like(f0), np.empty_like(f0)
    for row, centre in enumerate(f0):
        inside = np.flatnonzero(np.abs(f - centre) <= band * centre)
        if inside.size == 0:
            raise InputError(f"no bin within +/-{band:g}*{centre:g} Hz (resolution {spectra.resolution:g} Hz)")
        a = spectra.amplitude[row]
        i = int(inside[np.argmax(a[inside])])
        peaks[row] = f[i] + parabolic_peak(a, i) * spectra.resolution
        amplitudes[row] = a[i]
    return Ridge(spectra.time.copy(), f0, peaks, amplitudes)


def parabolic_peak(amplitude, i: int) -> float:
    """Offset (in bins) of the vertex of the parabola through the log amplitudes at bins i-1, i, i+1.

    The usual refinement of a peak's position between bins (exact for a
    Gaussian line shape).  0 where bin ``i`` has no neighbour on both sides, an amplitude is
    not positive, or the three do not make a maximum (the curvature is not
    negative).  Multiply by the bin spacing for a frequency or an order.
    """
    a = np.asarray(amplitude, dtype=float)
    if not (0 < i < a.size - 1) or not np.all(a[i - 1 : i + 2] > 0):
        return 0.0
    lo, mid, hi = np.log(a[i - 1 : i + 2])
    curvature = lo - 2 * mid + hi
    return float(0.5 * (lo - hi) / curvature) if curvature < 0 else 0.0
