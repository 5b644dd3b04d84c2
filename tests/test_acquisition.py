"""Anti-aliasing filter design and streaming decimation."""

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
