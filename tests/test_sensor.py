"""Modulation function (eq. 1-3) against analytical values and the paper."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from planetfmu.config import GearSet, Geometry, Sensor
from planetfmu.dynamics.channels import ChannelLayout
from planetfmu.signals.sensor import (
    COUPLINGS,
    attenuation,
    coupled_vibrations,
    coupling_sources,
    modulation_functions,
    sensor_connections,
    sensor_signal,
)


def test_closest_and_farthest_values():
    sensor = Sensor()
    rr, rc = sensor.ring_radius, sensor.carrier_radius
    # Planet 1 (psi = 0) is closest when theta_c equals the transducer angle.
    mf = modulation_functions(np.array([sensor.angle, sensor.angle + math.pi]), 4, sensor)[:, 0]
    assert mf[0] == pytest.approx(1 / (rr - rc), rel=1e-14)
    assert mf[1] == pytest.approx(1 / (rr + rc), rel=1e-14)


def test_default_position_is_the_papers_sine_form():
    # Eq. (2): MF = 1/sqrt(Rr^2 + Rc^2 - 2 Rr Rc sin(theta_c)) for the paper's transducer.
    sensor = Sensor()
    theta = np.linspace(0, 2 * math.pi, 721)
    rr, rc = sensor.ring_radius, sensor.carrier_radius
    paper = 1 / np.sqrt(rr**2 + rc**2 - 2 * rr * rc * np.sin(theta))
    assert modulation_functions(theta, 4, sensor)[:, 0] == pytest.approx(paper, rel=1e-13)


def test_attenuation_matches_the_paper():
    # Paper, discussion of Fig. 7: with the Table 1 radii the transducer still
    # acquires "18 %" of the vibration of the farthest planet; analytically
    # (Rr - Rc)/(Rr + Rc) = 0.054/0.318 = 16.98 %.
    assert attenuation(Sensor()) == pytest.approx(0.054 / 0.318, rel=1e-12)
    assert attenuation(Sensor()) == pytest.approx(0.18, abs=0.015)


def test_sum_of_equally_shifted_windows_holds_only_planet_pass_harmonics():
    # docs/model.md, 'Sidebands': the sum of the N shifted MFs is periodic in 2*pi/N.
    sensor = Sensor()
    theta = np.arange(4096) * 2 * math.pi / 4096
    for planets in (3, 4, 5):
        total = modulation_functions(theta, planets, sensor).sum(axis=1)
        spectrum = np.abs(np.fft.rfft(total)) / theta.size
        orders = np.arange(spectrum.size)
        assert spectrum[orders % planets != 0].max() < 1e-12 * spectrum[0]
        assert spectrum[planets] > 1e-3 * spectrum[0]


def test_hann_window_limits():
    sensor = Sensor(window="hann", hann_alpha=0.8, hann_beta=0.6)
    mf = modulation_functions(np.array([sensor.angle, sensor.angle + math.pi]), 1, sensor)[:, 0]
    scale = sensor.ring_radius - sensor.carrier_radius
    assert mf[0] * scale == pytest.approx(0.8)
    assert mf[1] * scale == pytest.approx(0.8 * (1 - 0.6))


def test_signal_equals_vibration_at_closest_approach():
    # One planet at the transducer: the scaled eq. (3) returns V itself.
    sensor = Sensor(angle=0.3)
    mf = modulation_functions(np.array([0.3]), 1, sensor)
    assert sensor_signal(mf, np.array([[7.5]]), sensor)[0] == pytest.approx(7.5, rel=1e-14)


def test_couplings():
    acc = np.array([1.0, 2.0])
    v = np.array([[3.0, 4.0], [5.0, 6.0]])
    assert coupled_vibrations("paper", acc, v).tolist() == [[1, 1], [2, 2]]
    assert coupled_vibrations("per-planet", acc, v).tolist() == v.tolist()
    with pytest.raises(ValueError, match="coupling must be one of"):
        coupled_vibrations("both", acc, v)


def test_coupling_names_the_channels_that_feed_the_sensor():
    assert coupling_sources("paper", 3) == ["ring_acc_y"] * 3
    assert coupling_sources("per-planet", 3) == ["v_1", "v_2", "v_3"]
    with pytest.raises(ValueError, match="coupling must be one of paper, per-planet, got 'both'"):
        coupling_sources("both", 3)
    # Engine rows whose every channel holds its own column number: the batch
    # run's V_n are exactly the named channels' columns.
    layout = ChannelLayout(3)
    rows = np.tile(np.arange(layout.count, dtype=float), (2, 1))
    v = coupled_vibrations("per-planet", rows[:, layout.ring_acc_y], rows[:, layout.v])
    assert v[0].tolist() == [layout.names.index(f"v_{n}") for n in (1, 2, 3)]
    assert coupled_vibrations("paper", rows[:, layout.ring_acc_y], rows[:, layout.v])[0].tolist() == [1.0] * 3


@pytest.mark.parametrize("coupling", COUPLINGS)
def test_connections_join_gearbox_outputs_to_every_sensor_input(coupling):
    # The FMU chain's wiring (fmpy master, OSP and SSP files) against the FMUs' own interfaces.
    from planetfmu.fmi.variables import gearbox_variables, sensor_variables

    gearset = GearSet(geometry=Geometry(planets=3, sun_teeth=30, planet_teeth=30, ring_teeth=90))
    outputs = {s.name for s in gearbox_variables(gearset) if s.causality == "output"}
    inputs = [s.name for s in sensor_variables(gearset) if s.causality == "input"]
    pairs = sensor_connections(coupling, 3)
    assert sorted(target for _, target in pairs) == sorted(inputs)
    assert {source for source, _ in pairs} <= outputs
    assert [source for source, target in pairs if target != "carrier_angle"] == coupling_sources(coupling, 3)


def test_any_transducer_angle_rotates_the_pattern():
    base = Sensor()
    turned = dataclasses.replace(base, angle=base.angle + 0.7)
    theta = np.linspace(0, 6, 50)
    assert modulation_functions(theta + 0.7, 3, turned) == pytest.approx(modulation_functions(theta, 3, base))


@pytest.mark.parametrize("window", ["distance", "hann"])
def test_scalar_transducer_equals_the_array_form(window):
    from planetfmu.signals.sensor import transducer_sample

    sensor = Sensor(window=window, hann_alpha=0.9, hann_beta=0.7, angle=1.1)
    rng = np.random.default_rng(3)
    for angle in rng.uniform(-10, 10, 20):
        v = rng.normal(size=4)
        signal, mf = transducer_sample(float(angle), list(v), sensor)
        mf_array = modulation_functions(np.array([angle]), 4, sensor)
        assert mf == pytest.approx(mf_array[0].tolist(), rel=1e-14)
        assert signal == pytest.approx(sensor_signal(mf_array, v[None], sensor)[0], rel=1e-12, abs=1e-12)
