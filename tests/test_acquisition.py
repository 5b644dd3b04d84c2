"""Anti-aliasing filter design and the one streaming decimator (batch records and the stream)."""

from __future__ import annotations

import numpy as np
import pytest
import scipy.signal

from planetfmu.signals.acquisition import AntiAliasFilter, Decimator
from planetfmu.errors import InputError


def test_filter_meets_its_specification():
    design = AntiAliasFilter(50e3)
    fs_in = design.internal_rate
    w, h = scipy.signal.freqz(design.taps, worN=2**16, fs=fs_in)
    gain = 20 * np.log10(np.abs(h) + 1e-300)
    passband = w <= design.passband_edge
    stopband = w >= 0.6 * design.sample_rate
    assert np.abs(gain[passband]).max() < 1e-3  # dB ripple
    assert gain[stopband].max() < -design.attenuation_db
    assert design.taps.size == 2 * design.oversampling * design.delay_samples
    assert design.taps == pytest.approx(design.taps[::-1])  # linear phase


def test_streaming_equals_one_block():
    design = AntiAliasFilter(10e3, oversampling=4)
    rng = np.random.default_rng(1)
    data = rng.normal(size=(4 * 300 + design.taps.size, 3))
    whole = Decimator(design, 3).push(data)
    stream = Decimator(design, 3)
    pieces = [stream.push(data[a:b]) for a, b in [(0, 7), (7, 500), (500, 501), (501, data.shape[0])]]
    assert np.concatenate(pieces) == pytest.approx(whole, rel=1e-13, abs=1e-15)
    assert whole.shape[0] == (data.shape[0] - design.taps.size) // 4 + 1


def test_in_band_sinusoid_passes_unchanged_and_undelayed():
    fs = 10e3
    design = AntiAliasFilter(fs)
    L, D = design.oversampling, design.delay_samples
    f = 1234.5
    k = np.arange(200)
    # Internal sample j (from -L*D) is the exact mean of sin over [j, j+1]/(L*fs).
    j = np.arange(-L * D, (k.size + D) * L - 1)
    dt = 1 / (L * fs)
    w = 2 * np.pi * f
    means = (np.cos(w * j * dt) - np.cos(w * (j + 1) * dt)) / (w * dt)
    out = Decimator(design, 1).push(means[:, None])[:, 0]
    droop = np.sinc(f * dt)
    assert out[: k.size] == pytest.approx(droop * np.sin(w * k / fs), abs=1e-5)


def test_bad_design_parameters():
    with pytest.raises(InputError, match="oversampling must be an integer >= 2"):
        AntiAliasFilter(50e3, oversampling=1)
    with pytest.raises(InputError, match="sample_rate must be > 0"):
        AntiAliasFilter(-1.0)


def _direct(design, data):
    """Output m = sum_j taps[j] * data[m*L + T - 1 - j]: the definition, one window at a time."""
    T, L = design.taps.size, design.oversampling
    count = (data.shape[0] - T) // L + 1
    return np.array([design.taps @ data[m * L : m * L + T][::-1] for m in range(count)])


def test_decimator_is_the_convolution_and_upfirdn():
    # The one FIR of the package against its definition and against scipy's
    # polyphase upfirdn (the batch record's former implementation).
    design = AntiAliasFilter(50e3)
    T, L = design.taps.size, design.oversampling
    data = np.random.default_rng(2).normal(size=(T + 40 * L + 3, 2))
    out = Decimator(design, 2).push(data)
    assert out.shape == (41, 2)
    assert out == pytest.approx(_direct(design, data), rel=1e-13, abs=1e-15)
    pad = (-(T - 1)) % L
    full = scipy.signal.upfirdn(design.taps, np.concatenate([np.zeros((pad, 2)), data]), up=1, down=L, axis=0)
    first = (T - 1 + pad) // L
    assert out == pytest.approx(full[first : first + 41], rel=1e-13, abs=1e-15)


def test_one_step_at_a_time_gives_one_output_per_step():
    # The stream's use: L rows per push, one output per push once T rows came.
    design = AntiAliasFilter(50e3)
    T, L = design.taps.size, design.oversampling
    data = np.random.default_rng(3).normal(size=(T + 30 * L, 5))
    stream = Decimator(design, 5)
    counts = [stream.push(data[a : a + L]).shape[0] for a in range(0, data.shape[0], L)]
    assert counts == [0] * (T // L - 1) + [1] * 31
    again = Decimator(design, 5)
    outputs = np.concatenate([again.push(data[a : a + L]) for a in range(0, data.shape[0], L)])
    assert np.array_equal(outputs, Decimator(design, 5).push(data))  # the same sums, bit for bit
    assert again.pending.shape == (T - L, 5)


def test_decimator_state_round_trip_and_refusals():
    design = AntiAliasFilter(10e3, oversampling=4)
    data = np.random.default_rng(4).normal(size=(design.taps.size + 50, 3))
    first = Decimator(design, 3)
    first.push(data[:70])
    saved = first.get_state()
    reference = first.push(data[70:])
    restored = Decimator(design, 3)
    restored.set_state(saved)
    assert np.array_equal(restored.push(data[70:]), reference)
    with pytest.raises(InputError, match="block must be a 2-D array of 3 columns, got shape \\(5, 2\\)"):
        restored.push(np.zeros((5, 2)))
    before = restored.pending
    with pytest.raises(InputError, match="pending must hold fewer than"):
        restored.set_state({"pending": np.zeros((design.taps.size, 3)).tolist()})
    assert np.array_equal(restored.pending, before)


def test_batch_and_stream_share_the_one_fir():
    import planetfmu.runs.stream as stream_module
    from planetfmu.config import GearSet
    from planetfmu.runs.stream import GearboxStream

    stream = GearboxStream(GearSet(), antialias=True)
    stream.step(2e-5, GearSet().operation.input_speed, 150.0)
    assert type(stream._fir) is Decimator
    assert not [name for name in vars(stream_module) if "fir" in name.lower()]  # no FIR of its own
