"""The amplitude spectrum: whole revolutions, amplitudes, bins."""

from __future__ import annotations

import math

import numpy as np
import pytest

from planetfmu.signals.spectrum import amplitude_spectrum


@pytest.mark.parametrize("revolutions", [1, 2, 3, 4, 7, 8, 16])
@pytest.mark.parametrize("sample_rate, carrier_frequency", [(50e3, 10.752688), (48e3, 7.3), (20e3, 13.01)])
def test_a_record_of_r_revolutions_is_analysed_whole(revolutions, sample_rate, carrier_frequency):
    # A runner rounds R revolutions to whole samples, so the record may fall
    # half a sample short of R exact revolutions: it still holds R of them.
    samples = round(revolutions * sample_rate / carrier_frequency)
    t = np.arange(samples) / sample_rate
    amplitude, order = 0.7, 40  # a sinusoid on a carrier harmonic: exactly on a bin
    signal = amplitude * np.sin(2 * math.pi * order * carrier_frequency * t)
    spectrum = amplitude_spectrum(signal, sample_rate, carrier_frequency)
    assert spectrum.revolutions == revolutions
    assert spectrum.resolution == pytest.approx(carrier_frequency / revolutions, rel=0.5 / samples + 1e-12)
    # Off its bin by at most order*revolutions/(2*samples) bins: the Hann
    # window's scalloping loss for that offset d is about (pi*d)^2/6.
    offset = order * revolutions / (2 * samples)
    assert spectrum.amplitude_at(order * carrier_frequency) == pytest.approx(amplitude, rel=2 * (math.pi * offset) ** 2 / 6 + 1e-9)
