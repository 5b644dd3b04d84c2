"""The run-up study and its order tracking: the physics a run-up shows, and the signal processing against exact answers.

* Order tracking and short-time spectra (planetfmu.signals.orders) on
  synthetic records whose orders and frequencies are known exactly.
* The run-up through the frame FMUs (simulations/run_up.py, fmpy master,
  K = 50 samples per 1 ms step, the speed changing every step): 0.3 s of a
  ramp from 85 % to 96 % of the operating speed, which takes the first mesh
  harmonic (859 -> 951 Hz) across the translational pair at 895.9 Hz and the
  second (1718 -> 1902 Hz) across the translational pair at 1771.7 Hz, which
  harmonic 2 cannot excite.  300 steps: 7 to 25 s (idle to loaded machine)
  if every new speed costs a modal decomposition, less if the engine makes
  varying speed cheap.
* The run-up figures (planetfmu.reports.run_up): the overlays drawn are the
  natural frequencies and the kinematic mesh lines.
"""

from __future__ import annotations

import importlib.util
import math
from pathlib import Path

import numpy as np
import pytest

from planetfmu.config import GearSet
from planetfmu.dynamics.modes import Mode, natural_modes
from planetfmu.errors import InputError
from planetfmu.signals import orders as ot

SIMULATIONS = Path(__file__).resolve().parent.parent / "simulations"
# Graja et al., Table 1: sun and ring teeth, planets; Rayleigh damping b (s), docs/model.md 'Damping'.
ZS, ZR, N = 39, 93, 4
RATIO = ZS / (ZS + ZR)
B_DAMPING = 5e-6


def load(name):
    spec = importlib.util.spec_from_file_location(f"simulation_{name}", SIMULATIONS / f"{name}.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


# --------------------------------------------------------------------------- synthetic: exact answers

FS = 20_000.0
F0, RATE = 5.0, 5.0  # rotation frequency 5 Hz + 5 Hz/s * t


def chirp_record(duration=4.0):
    """A rotation speeding up linearly (5 -> 25 Hz over 4 s) and a signal of known orders and one fixed tone.

    Order 17 (amplitude 2), order 40 (0.5) and 0.3*sin(2*pi*700*t), a fixed
    frequency (a 'natural frequency'), whose order falls from 140 to 28.
    """
    t = np.arange(int(round(duration * FS))) / FS
    theta = 2 * math.pi * (F0 * t + 0.5 * RATE * t**2) + 0.3
    x = 2.0 * np.cos(17 * theta + 0.4) + 0.5 * np.cos(40 * theta) + 0.3 * np.sin(2 * math.pi * 700 * t)
    return t, theta, x


def test_order_spectrum_of_a_chirp_peaks_at_its_order_with_its_amplitude():
    t, theta, x = chirp_record()
    spectrum = ot.order_spectrum(t, theta, x, max_order=100)
    # 60 revolutions turned (5*4 + 2.5*16 = 60, to the 0.3 rad offset): 59 whole ones analysed.
    assert spectrum.revolutions == 59 and spectrum.resolution == pytest.approx(1 / 59)
    assert spectrum.order[np.argmax(spectrum.amplitude)] == pytest.approx(17)
    # Integer orders fall on bins: the amplitude comes back (cubic resampling;
    # 1.3e-7 measured) where nothing else passes ...
    assert spectrum.amplitude_at(17) == pytest.approx(2.0, rel=1e-4)
    # ... and order 40 gains the smear of the fixed tone, which sweeps through
    # orders 140 -> 28 and adds about 0.3/sqrt(its 2000 bins) with some phase (measured -0.5 %).
    assert spectrum.amplitude_at(40) == pytest.approx(0.5, rel=0.02)
    # Nothing else is locked to the rotation: away from 17, 40 (and the fixed
    # tone's orders 28..140, spread thin) the spectrum is the window's leakage.
    quiet = (spectrum.order > 1) & (spectrum.order < 15)
    assert spectrum.amplitude[quiet].max() < 1e-3
    # In time the same order-17 component sweeps 85 -> 425 Hz: a plain spectrum smears it.
    # (its 2.0 spread over 340 Hz at 0.25 Hz resolution), while the fixed tone stays a line of 0.3.
    plain = 2 * np.abs(np.fft.rfft(x * np.hanning(x.size))) / np.hanning(x.size).sum()
    frequency = np.fft.rfftfreq(x.size, 1 / FS)
    assert plain[(frequency > 85) & (frequency < 425)].max() < 0.2
    assert plain[np.argmin(np.abs(frequency - 700))] == pytest.approx(0.3, rel=0.01)


def test_order_map_columns_and_the_fixed_tone_at_order_f_over_f_rot():
    t, theta, x = chirp_record()
    m = ot.order_map(t, theta, x, revolutions=4, overlap=0.5, max_order=160)
    assert m.resolution == pytest.approx(0.25) and m.revolutions == 4
    # Each segment is dated by its centre angle, and its speed is the speed there.
    theta_c = 2 * math.pi * (F0 * m.time + 0.5 * RATE * m.time**2) + 0.3
    starts = theta[0] + 2 * math.pi * (np.arange(m.time.size) * 2 + 2)  # hop 2 revolutions, centre 2 in
    assert theta_c == pytest.approx(starts, abs=1e-6)
    assert m.rotation_frequency == pytest.approx(F0 + RATE * m.time, rel=1e-7)
    # Order 17 in every segment with amplitude 2, whatever the speed.
    i17 = int(round(17 / m.resolution))
    assert m.amplitude[:, i17] == pytest.approx(2.0, rel=1e-4)
    # A fixed frequency sits at order f/f_rot: the curves the run-up figures
    # draw for f_n.  Within a segment f_rot changes, so the tone alone (here
    # without the order lines) is smeared over the orders 700/f_rot spans
    # over the segment; its peak lies among them.
    tone = ot.order_map(t, theta, np.sin(2 * math.pi * 700 * t), revolutions=4, overlap=0.5, max_order=160)
    for row in range(tone.time.size):
        peak = tone.order[np.argmax(tone.amplitude[row])]
        t0 = np.interp(theta_c[row] - 4 * math.pi, theta, t)
        t1 = np.interp(theta_c[row] + 4 * math.pi, theta, t)
        low, high = 700 / (F0 + RATE * t1), 700 / (F0 + RATE * t0)
        assert low - tone.resolution <= peak <= high + tone.resolution, row
        assert low <= 700 / tone.rotation_frequency[row] <= high


def test_order_track_at_any_order_and_its_leakage_rule():
    t, theta, x = chirp_record()
    # Exactly order 17 in every segment, even half a revolution (Hann zeros at
    # multiples of 2 orders from 4 on: order 40 is 23 orders off).
    track = ot.order_track(t, theta, x, 17, revolutions=2, overlap=0.75)
    assert track.amplitude == pytest.approx(2.0, rel=1e-3)
    assert track.frequency == pytest.approx(17 * (F0 + RATE * track.time), rel=1e-7)
    # A non-integer order (e.g. a sun order on the carrier angle) is evaluated
    # exactly, not at the nearest bin: 0 where there is nothing.
    t2 = t
    y = np.cos(27.48 * theta) + np.cos(17 * theta)
    exact = ot.order_track(t2, theta, y, 27.48, revolutions=2)
    assert exact.amplitude == pytest.approx(1.0, rel=1e-3)
    empty = ot.order_track(t2, theta, y, 22.0, revolutions=2)
    assert empty.amplitude.max() < 1e-3


def test_resample_to_angle_default_never_coarser_than_the_record():
    t, theta, x = chirp_record(duration=1.0)
    resampled = ot.resample_to_angle(t, theta, x)
    finest = np.min(np.diff(theta))
    P = resampled.samples_per_revolution
    assert P & (P - 1) == 0 and 2 * math.pi / P <= finest < 4 * math.pi / P
    assert np.diff(resampled.angle) == pytest.approx(2 * math.pi / P)
    # Each angle is reached at the instant the exact rotation gives.
    exact_theta = 2 * math.pi * (F0 * resampled.time + 0.5 * RATE * resampled.time**2) + 0.3
    assert exact_theta == pytest.approx(resampled.angle, abs=1e-9)
    assert resampled.signal == pytest.approx(
        2.0 * np.cos(17 * resampled.angle + 0.4) + 0.5 * np.cos(40 * resampled.angle)
        + 0.3 * np.sin(2 * math.pi * 700 * resampled.time), abs=1e-4)
    # Resampled once, it serves every analysis alike.
    assert resampled.order_map(revolutions=2).amplitude == pytest.approx(
        ot.order_map(t, theta, x, revolutions=2).amplitude, abs=0)
    assert resampled.order_track(17).amplitude == pytest.approx(ot.order_track(t, theta, x, 17).amplitude, abs=0)
    assert resampled.order_spectrum(max_order=50).amplitude == pytest.approx(
        ot.order_spectrum(t, theta, x, max_order=50).amplitude, abs=0)


def test_spectrogram_amplitude_and_ridge_of_a_linear_chirp():
    # A fixed tone of amplitude 1.5 at 1234.5 Hz: peak 1.5 there in every segment.
    fs = 50_000.0
    t = np.arange(50_000) / fs
    s = ot.spectrogram(1.5 * np.sin(2 * math.pi * 1234.5 * t + 0.2), fs, window_duration=0.05, padding=4,
                       max_frequency=5000.0, start_time=2.0)
    assert s.resolution == pytest.approx(5.0) and s.frequency[-1] <= 5000.0
    assert s.time[0] == pytest.approx(2.025) and np.diff(s.time) == pytest.approx(0.0125)
    tone = ot.ridge(s, 1234.5, band=0.05)
    assert tone.frequency == pytest.approx(1234.5, abs=0.05)
    assert s.amplitude.max(axis=1) == pytest.approx(1.5, rel=2e-3)  # 0.5 % scalloping at most, measured
    # A linear chirp f(t) = 500 + 300 t: the ridge sits at f at each segment's centre.
    chirp = np.cos(2 * math.pi * (500 * t + 150 * t**2))
    c = ot.spectrogram(chirp, fs, window_duration=0.05, padding=4, max_frequency=2000.0)
    r = ot.ridge(c, 500 + 300 * c.time, band=0.1)
    assert r.frequency == pytest.approx(500 + 300 * c.time, abs=0.1)


def test_dc_and_the_nyquist_order_show_their_amplitude():
    # One-sided spectra double every bin but DC and, for an even segment, the
    # Nyquist bin (order P/2), which have no negative twin.  Sampled exactly
    # at the angle grid (P = 64 per revolution of a 100 Hz rotation), the
    # resampling is exact and 1.5 + 0.25*cos(32*theta) shows 1.5 at order 0
    # and 0.25 at order 32, in the spectrum and in every segment of the map.
    P, f_rot, revolutions = 64, 100.0, 8
    theta = 2 * math.pi * np.arange(revolutions * P + 1) / P
    t = theta / (2 * math.pi * f_rot)
    x = 1.5 + 0.25 * np.cos(P / 2 * theta)
    spectrum = ot.order_spectrum(t, theta, x, samples_per_revolution=P)
    assert spectrum.order[-1] == P / 2
    assert spectrum.amplitude_at(0) == pytest.approx(1.5, rel=1e-9)
    assert spectrum.amplitude_at(P / 2) == pytest.approx(0.25, rel=1e-9)
    assert spectrum.amplitude[2:-2].max() < 1e-9  # the Hann window spreads each line over its neighbours only
    m = ot.order_map(t, theta, x, samples_per_revolution=P, revolutions=2, overlap=0.5)
    assert m.order[-1] == P / 2
    assert m.amplitude[:, 0] == pytest.approx(1.5, rel=1e-9)
    assert m.amplitude[:, -1] == pytest.approx(0.25, rel=1e-9)
    # The spectrogram agrees (it halved both already): fs = P*f_rot, Nyquist at fs/2.
    s = ot.spectrogram(x, P * f_rot, window_duration=2 / f_rot)
    assert s.amplitude[:, 0] == pytest.approx(1.5, rel=1e-9)
    assert s.amplitude[:, -1] == pytest.approx(0.25, rel=1e-9)
    # With max_order below P/2 the last bin kept is an ordinary one, doubled as before.
    below = ot.order_spectrum(t, theta, 0.25 * np.cos(8 * theta), samples_per_revolution=P, max_order=8)
    assert below.amplitude[-1] == pytest.approx(0.25, rel=1e-9)


def test_parabolic_peak_finds_the_vertex_between_bins():
    # exp(-(k - 10.3)^2/8): a Gaussian line, whose log is a parabola with its vertex at 10.3.
    a = np.exp(-((np.arange(20) - 10.3) ** 2) / 8)
    assert ot.parabolic_peak(a, 10) == pytest.approx(0.3, abs=1e-12)
    # No neighbour on one side, a non-positive amplitude, or no maximum: no shift.
    assert ot.parabolic_peak(a, 0) == 0.0 and ot.parabolic_peak(a, 19) == 0.0
    assert ot.parabolic_peak([1.0, 0.0, 2.0], 1) == 0.0
    assert ot.parabolic_peak([1.0, 2.0, 4.0], 1) == 0.0


@pytest.mark.parametrize(
    "call, message",
    [
        (lambda t, a, x: ot.resample_to_angle(t, a[::-1], x), "angle must increase strictly"),
        (lambda t, a, x: ot.resample_to_angle(t[::-1], a, x), "time must increase strictly"),
        (lambda t, a, x: ot.resample_to_angle(t, a, x[:-1]), "one length"),
        (lambda t, a, x: ot.resample_to_angle(t, a, np.where(t > 0.5, np.nan, x)), "signal must be finite"),
        (lambda t, a, x: ot.resample_to_angle(t[:3], a[:3], x[:3]), "at least 4 samples"),
        (lambda t, a, x: ot.resample_to_angle(t, a, x, samples_per_revolution=2), ">= 4"),
        (lambda t, a, x: ot.resample_to_angle(t, a, x, samples_per_revolution=4.5), "integer"),
        (lambda t, a, x: ot.order_spectrum(t[:100], a[:100], x[:100]), "at least one"),
        (lambda t, a, x: ot.order_spectrum(t, a, x, samples_per_revolution=64, max_order=40), "max_order"),
        (lambda t, a, x: ot.order_map(t, a, x, overlap=1.0), "overlap"),
        (lambda t, a, x: ot.order_map(t, a, x, revolutions=100), "longer than the record"),
        (lambda t, a, x: ot.order_track(t, a, x, -3), "order must be"),
        (lambda t, a, x: ot.order_track(t, a, x, 40, samples_per_revolution=64), "below half"),
        (lambda t, a, x: ot.spectrogram(x, 0.0, window_duration=0.1), "sample_rate"),
        (lambda t, a, x: ot.spectrogram(x, FS, window_duration=10.0), "longer than the signal"),
        (lambda t, a, x: ot.spectrogram(x, FS, window_duration=0.1, max_frequency=2 * FS), "fs/2"),
        (lambda t, a, x: ot.ridge(ot.spectrogram(x, FS, window_duration=0.1), [1.0, 2.0]), "one per segment"),
    ],
)
def test_invalid_inputs_are_refused_by_name(call, message):
    t, theta, x = chirp_record(duration=1.0)
    with pytest.raises(InputError, match=message):
        call(t, theta, x)


def test_a_rotation_too_slow_for_the_default_asks_for_samples_per_revolution():
    t = np.arange(1000) / 1000.0
    theta = 1e-7 * (t + 1)
    with pytest.raises(InputError, match="samples_per_revolution explicitly"):
        ot.resample_to_angle(t, theta, np.sin(t))


# --------------------------------------------------------------------------- the run-up through the FMUs

DURATION, START, END = 0.3, 0.85, 0.96


@pytest.fixture(scope="module")
def run_up(tmp_path_factory):
    from planetfmu.fmi.build import build_fmus

    fmu_dir = tmp_path_factory.mktemp("run_up_fmus")
    build_fmus(GearSet(), fmu_dir, frame_size=50)
    out = tmp_path_factory.mktemp("run_up_figures")
    return load("run_up").run(duration=DURATION, start_fraction=START, end_fraction=END, fmu_dir=fmu_dir,
                              spectrogram_path=out / "spectrogram.png", order_map_path=out / "order_map.png")


def _sweep():
    """Kinematic mesh frequency at t (Hz) and its rate (Hz/s) of the test ramp (Graja et al., section 6)."""
    full = GearSet().operation.input_speed
    f_start = ZR * RATIO * START * full / (2 * math.pi)
    rate = ZR * RATIO * (END - START) * full / (2 * math.pi) / DURATION
    return (lambda t: f_start + rate * np.asarray(t)), rate


def _forward_branch():
    """The translational natural frequency the first mesh harmonic meets (Hz), at the speed where it meets it.

    At speed the 895.9 Hz pair splits (gyroscopic terms); the mesh
    excitation drives the upper branch (the steady-state response at
    constant speeds peaks there: 904 Hz).  Iterate f_mesh = f_n(f_c).
    """
    gearset = GearSet()
    fc = 895.9 / ZR
    for _ in range(5):
        pair = [m.frequency_hz for m in natural_modes(gearset, 2 * math.pi * fc) if 850 < m.frequency_hz < 950]
        fc = max(pair) / ZR
    return max(pair)


def _damping_ratio(f_n):
    # Stiffness-proportional Rayleigh damping C = b K (a = 0): zeta = b*omega_n/2.
    return B_DAMPING * 2 * math.pi * f_n / 2


def test_run_up_inputs_change_every_communication_step(run_up):
    record, inputs = run_up["record"], run_up["inputs"]
    assert record.sample_rate == pytest.approx(50_000.0) and record.time.size == 15_000
    # One row per communication step, starting on it (the master's k/fs land an ulp either side).
    assert np.array_equal(inputs.times, np.arange(300) * 1e-3)
    assert run_up["seconds"] > 0
    # Every step a new speed: 300 distinct speeds, held over 50 samples each.
    assert np.unique(record.input_speed).size == 300
    assert np.all(np.diff(record.input_speed.reshape(300, 50), axis=1) == 0)
    # Over every step the carrier turns at the ramp's mid-step speed times the
    # kinematic ratio r = Zs/(Zs + Zr) (Graja et al., section 6), so its angle
    # follows the continuous ramp; within a step the speed is held.
    full = GearSet().operation.input_speed
    mid = (np.arange(299) + 0.5) * 1e-3
    turned = np.diff(record.carrier_angle[::50]) / 1e-3
    assert turned == pytest.approx(RATIO * full * (START + (END - START) * mid / DURATION), rel=1e-9)


def test_mesh_line_follows_the_speed(run_up):
    # (a) In each 50 ms spectrogram segment the strongest line near Zr*f_c(t)
    # sits at Zr*f_c(t) of the segment's centre, except for the lag a
    # resonance imposes on a swept response: the response's phase falls
    # through the resonance at d(phi)/df = 1/(zeta*f_n) at most (a single
    # mode), so at a sweep rate S its instantaneous frequency trails the
    # excitation by up to S/(2*pi*zeta*f_n) (4.5 Hz here: S = 367 Hz/s,
    # zeta = 0.014 at 904 Hz).  0.5 Hz on top covers the peak estimate of a
    # line swept by 18 Hz within a window (measured: 0.5 Hz lag 36 Hz before the
    # resonance, 4.4 Hz at most just after it, 0.2 Hz at both ends).
    mesh, rate = _sweep()
    ridge = run_up["mesh_ridge"]
    assert ridge.expected == pytest.approx(mesh(ridge.time), rel=1e-12)
    f_n = _forward_branch()
    lag = rate / (2 * math.pi * _damping_ratio(f_n) * f_n)
    assert 4.0 < lag < 5.0
    error = ridge.frequency - ridge.expected
    assert np.all(error <= 0.5) and np.all(error >= -(lag + 0.5))
    # The line trails most where the mesh frequency is at the resonance, and
    # over the whole ramp it moves exactly as far as the kinematics say.
    assert abs(ridge.expected[np.argmin(error)] - f_n) < 4 * _damping_ratio(f_n) * f_n
    assert ridge.frequency[-1] - ridge.frequency[0] == pytest.approx(ridge.expected[-1] - ridge.expected[0], abs=1.0)
    # In the order domain the mesh line does not move at all: in every
    # one-revolution segment the strongest order near Zr is Zr.
    m = run_up["order_map"]
    near = (m.order > ZR - 10) & (m.order < ZR + 10)
    assert np.all(m.order[near][np.argmax(m.amplitude[:, near], axis=1)] == ZR)


def test_mesh_harmonic_peaks_at_the_translational_mode_it_crosses(run_up):
    # (b) Harmonic 1 excites translational modes only ((Zs + 1)/N = 10; Parker
    # 2000), which move the ring, which the paper coupling senses.  Its
    # tracked amplitude has a true maximum where the mesh frequency crosses
    # the 895.9 Hz pair: within 2 % of the stationary frequency, and
    # precisely at the upper gyroscopic branch at that speed, delayed by the
    # sweep: the response builds up over a time constant 1/(zeta*omega_n),
    # during which the mesh moves on by S/(zeta*omega_n) = 4.5 Hz (measured:
    # peak at 908.6 Hz, the branch at 903.9 Hz, stationary 895.9 Hz: +1.4 %).
    crossings = [c for c in run_up["crossings"] if c.visible]
    assert [(c.harmonic, round(c.mode.frequency_hz, 1)) for c in crossings] == [(1, 895.9)]
    (peak,) = run_up["peaks"]
    assert peak["peak_hz"] is not None
    assert peak["peak_amplitude"] > 2 * peak["edge_amplitude"]
    assert peak["peak_hz"] == pytest.approx(895.9, rel=0.02)
    f_n = _forward_branch()
    _, rate = _sweep()
    delay = rate / (_damping_ratio(f_n) * 2 * math.pi * f_n)
    assert f_n <= peak["peak_hz"] <= f_n + 2 * delay
    # The sensor signal is the ring's y acceleration modulated by sum(MF):
    # the tracked peak is the signal's, and the ring's own response peaks alike.
    record = run_up["record"]
    ring = ot.order_track(record.time, record.carrier_angle, record.ring_acc_y, ZR, revolutions=0.5, overlap=0.9)
    assert ring.frequency[np.argmax(ring.amplitude)] == pytest.approx(peak["peak_hz"], abs=3.0)


def test_a_mode_the_harmonic_cannot_excite_shows_nothing(run_up):
    # Harmonic 2 crosses the 1771.7 Hz translational pair during the ramp, but
    # it excites planet modes only (2*Zs/N and (2*Zs +/- 1)/N are not integers),
    # which leave the ring still: the paper coupling never sees harmonic 2
    # (steady state: below 1e-6; during the ramp measured 3e-4 of harmonic 1).
    (hidden,) = [c for c in run_up["crossings"] if c.harmonic == 2]
    assert hidden.mode.type == "translational" and not hidden.excited and not hidden.visible
    tracks = run_up["tracks"]
    assert np.all(tracks[2].amplitude < 3e-3 * tracks[1].amplitude)
    # Harmonic 3 (translational again, (3 Zs + 1)/N = 29.5 no, (3 Zs - 1)/N = 29)
    # is there, with no mode between 2580 and 2860 Hz: no resonance, and about
    # -20 dB re harmonic 1 (measured -18 to -26 dB).
    assert np.all(tracks[3].amplitude > 0.03 * tracks[1].amplitude)


def test_run_up_figures_draw_the_modes_and_the_mesh_lines(run_up):
    for path in run_up["figures"]:
        assert path.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert [p.name for p in run_up["figures"]] == ["spectrogram.png", "order_map.png"]
    # What the figures show, read back from their axes.
    zr = ZR
    modes = [m for m in run_up["modes"] if m.frequency_hz > 0]
    spectra = run_up["spectrogram"]
    (ax, _colorbar) = run_up["drawn"]["spectrogram"].figure.axes
    lines = [(line.get_xdata(), line.get_ydata()) for line in ax.get_lines()]
    horizontal = sorted(float(y[0]) for x, y in lines if len(y) == 2 and y[0] == y[1])
    assert horizontal == pytest.approx(sorted(m.frequency_hz for m in modes if m.frequency_hz <= spectra.frequency[-1]))
    mesh, _ = _sweep()
    rising = [(np.asarray(x), np.asarray(y)) for x, y in lines if len(y) > 2]
    assert len(rising) == 3  # harmonics 1, 2, 3 of Zr*f_c(t)
    for k, (x, y) in enumerate(rising, start=1):
        assert y == pytest.approx(k * mesh(x), rel=1e-9)
    # The colours are the spectrogram in dB re its largest value.
    (mesh_image,) = ax.collections
    levels = np.asarray(mesh_image.get_array()).reshape(spectra.frequency.size, spectra.time.size)
    assert levels.max() == 0.0 and levels.min() >= -60.0
    peak = np.unravel_index(np.argmax(spectra.amplitude), spectra.amplitude.shape)
    assert levels[peak[1], peak[0]] == 0.0
    ax, lower, _colorbar = run_up["drawn"]["order_map"].figure.axes
    flat = sorted(float(line.get_ydata()[0]) for line in ax.get_lines() if len(line.get_ydata()) == 2)
    assert flat == [zr, 2 * zr, 3 * zr]  # the mesh orders k*Zr, whatever the speed
    orders = run_up["order_map"]
    curves = [np.asarray(line.get_ydata()) for line in ax.get_lines() if len(line.get_ydata()) > 2]
    expected = [m.frequency_hz / orders.rotation_frequency for m in modes
                if (m.frequency_hz / orders.rotation_frequency).min() <= orders.order[-1]]
    assert len(curves) == len(expected) > 0
    for curve, order in zip(curves, expected):
        assert curve == pytest.approx(order)
    # Beneath, the tracked mesh orders in dB re the largest of them.
    tracks = run_up["tracks"]
    largest = max(float(np.max(track.amplitude)) for track in tracks.values())
    drawn = [np.asarray(line.get_ydata()) for line in lower.get_lines()]
    assert len(drawn) == 3
    for level, k in zip(drawn, (1, 2, 3)):
        assert level == pytest.approx(20 * np.log10(np.maximum(tracks[k].amplitude / largest, 1e-6)))


# --------------------------------------------------------------------------- the figures' overlays


def test_excited_mode_types_follow_parker():
    from planetfmu.reports.run_up import excited_mode_type

    gearset = GearSet()
    # docs/model.md, 'Mesh phasing': Zs = 39, N = 4.
    assert [excited_mode_type(gearset, k) for k in (1, 2, 3, 4)] == ["translational", "planet", "translational",
                                                                       "rotational"]
    with pytest.raises(InputError, match="harmonic"):
        excited_mode_type(gearset, 0)


def test_full_run_up_crossings():
    # The 10 s study (10 % -> 100 %): which crossings should show a resonance.
    from planetfmu.reports.run_up import resonance_crossings

    gearset = GearSet()
    fc_full = RATIO * gearset.operation.input_speed / (2 * math.pi)
    crossings = resonance_crossings(gearset, natural_modes(gearset), (0.1 * fc_full, fc_full))
    visible = sorted((c.harmonic, round(c.mode.frequency_hz)) for c in crossings if c.visible)
    assert visible == [(1, 500), (1, 896), (3, 500), (3, 896), (3, 1284), (3, 1772)]
    hidden = {(c.harmonic, round(c.mode.frequency_hz)) for c in crossings if not c.visible}
    assert {(3, 1483), (3, 1636), (3, 1667), (2, 1636), (2, 1772)} <= hidden


def test_figure_overlays_are_the_natural_frequencies_and_the_kinematic_lines():
    from planetfmu.reports.run_up import order_map_figure, spectrogram_figure

    t, theta, x = chirp_record(duration=2.0)
    modes = [Mode(0.0, "rotational", 1), Mode(700.0, "translational", 2), Mode(1200.0, "planet", 1)]
    m = ot.order_map(t, theta, x, revolutions=2, max_order=150)
    fig = order_map_figure(m, modes=modes, mesh_order=17, harmonics=(1, 2), speed_scale=60.0,
                           tracks=[ot.order_track(t, theta, x, 17)])
    # A natural frequency f_n is the curve order = f_n / f_rot, over the speed axis.
    assert fig.curves["mode 700.0 Hz"].y == pytest.approx(700.0 / m.rotation_frequency)
    assert fig.curves["mode 700.0 Hz"].x == pytest.approx(60.0 * m.rotation_frequency)
    assert "mode 0.0 Hz" not in fig.curves
    assert fig.curves["mesh harmonic 2"].y == pytest.approx([34.0, 34.0])
    assert fig.curves["track 17"].y.max() == pytest.approx(0.0)
    s = ot.spectrogram(x, FS, window_duration=0.05, max_frequency=1500.0)
    line_t = np.linspace(0, 2, 11)
    fig = spectrogram_figure(s, modes=modes, mesh_time=line_t, mesh_frequency=17 * (F0 + RATE * line_t))
    assert fig.curves["mode 700.0 Hz"].y == pytest.approx([700.0, 700.0])
    assert fig.curves["mode 1200.0 Hz"].y == pytest.approx([1200.0, 1200.0])
    assert fig.curves["mesh harmonic 3"].y == pytest.approx(51 * (F0 + RATE * line_t))
