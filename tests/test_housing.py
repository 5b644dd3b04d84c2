"""The ring's acceleration in the fixed frame (planetfmu.dynamics.housing; docs/model.md, 'Fixed-frame acceleration').

References: the kinematics of a rotating frame, p = R(theta_c) q and
R' = Omega_c R J (any dynamics text, e.g. Goldstein, Classical Mechanics,
ch. 4.10), checked here independently by differentiating p numerically; the
whirl direction of the translational response at mesh harmonic l, from
Parker (2000), J. Sound Vib. 236:561-573 (the rule of docs/model.md,
'Mesh phasing'): forward when (l Zs - 1)/N is an integer, backward when
(l Zs + 1)/N is.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

import planetfmu as pf
from planetfmu.config import Errors, ToothFault
from planetfmu.dynamics.channels import ChannelLayout
from planetfmu.dynamics.engine import Engine
from planetfmu.dynamics.housing import fixed_frame_acceleration, rotate
from planetfmu.dynamics.kinematics import kinematics
from planetfmu.signals.acquisition import AntiAliasFilter, Decimator
from planetfmu.signals.spectrum import amplitude_spectrum

GEARSET = pf.GearSet()
KIN = kinematics(GEARSET)
OMEGA = 2 * math.pi * KIN.carrier_frequency_hz
LAYOUT = ChannelLayout(GEARSET.geometry.planets)


def _rms(x) -> float:
    return float(np.sqrt(np.mean(np.square(x))))


@pytest.fixture(scope="module")
def fine():
    """Point samples 20 ns apart over 0.4 ms from an engine with the ring's motion."""
    engine = Engine(GEARSET, ring_motion=True)
    h, n = 2e-8, 20000
    samples = engine.advance(n * h, GEARSET.operation.input_speed, 150.0, sample_times=np.arange(n + 1) * h)
    return h, samples


def test_the_internal_channels_leave_the_public_ones_bit_for_bit():
    inputs = (1e-3, GEARSET.operation.input_speed, 150.0)
    edges = np.arange(401) / 400 * 1e-3
    plain, moving = Engine(GEARSET), Engine(GEARSET, ring_motion=True)
    assert moving.output_count == LAYOUT.count + 4
    for a, b in [(plain.advance(*inputs, mean_edges=edges).values, moving.advance(*inputs, mean_edges=edges).values),
                 (plain.step(*inputs), moving.step(*inputs)),
                 (plain.step_means(*inputs, 8), moving.step_means(*inputs, 8))]:
        assert np.array_equal(a, b[..., : LAYOUT.count])


def test_fixed_frame_acceleration_is_the_second_derivative_of_the_rotated_displacement(fine):
    # Independent of the formula: p = R(theta_c) q from the displacement channels only, differentiated twice.
    h, s = fine
    p = rotate(s.values[:, LAYOUT.ring_motion][:, :2], s.carrier_angle)
    numeric = (p[2:] - 2 * p[1:-1] + p[:-2]) / h**2
    formula = fixed_frame_acceleration(s.values, s.carrier_angle, OMEGA)[1:-1]
    # A stencil across a stiffness switch sees the acceleration's jump: leave those out (a few of 20000).
    jump = np.max(np.abs(np.diff(s.values[:, :2], axis=0)), axis=1)
    switch = jump > 20 * np.median(jump)
    smooth = ~(switch[1:] | switch[:-1])
    assert np.count_nonzero(~smooth) < 20
    error = np.max(np.abs(numeric - formula)[smooth]) / _rms(formula)
    assert error < 1e-4  # measured 5.6e-6: h^2/12 of the fourth derivative


def test_rotating_frame_terms_are_as_large_as_their_factors_say(fine):
    # Coriolis 2*Omega*q' against q'' ~ 2*Omega/omega for lines near 1-9 kHz; centripetal Omega^2 q ~ (Omega/omega)^2.
    _, s = fine
    motion = s.values[:, LAYOUT.ring_motion]
    acc = _rms(s.values[:, :2])
    coriolis = _rms(2 * OMEGA * motion[:, 2:]) / acc
    centripetal = _rms(OMEGA**2 * motion[:, :2]) / acc
    assert 2 * OMEGA / (2 * math.pi * 9000) < coriolis < 2 * OMEGA / (2 * math.pi * 1000)  # measured 3.6e-3
    assert centripetal < 1e-4  # measured 7.4e-6: negligible, but kept


@pytest.fixture(scope="module")
def record():
    return pf.simulate(GEARSET, revolutions=8)


@pytest.mark.parametrize("harmonic", [1, 3, 5, 7, 9])
def test_every_line_moves_by_one_carrier_frequency_in_the_direction_of_its_whirl(record, harmonic):
    zs, n = GEARSET.geometry.sun_teeth, GEARSET.geometry.planets
    assert (harmonic * zs - 1) % n == 0 or (harmonic * zs + 1) % n == 0  # translational (Parker 2000)
    sign = 1 if (harmonic * zs - 1) % n == 0 else -1  # forward whirl: +f_c; backward: -f_c
    f, fc = harmonic * KIN.mesh_frequency_hz, KIN.carrier_frequency_hz
    for axis in ("x", "y"):
        carrier = amplitude_spectrum(getattr(record, f"ring_acc_{axis}"), record.sample_rate, fc)
        fixed = amplitude_spectrum(getattr(record, f"ring_acc_fixed_{axis}"), record.sample_rate, fc)

        def line(spectrum, frequency):
            return spectrum.amplitude[int(round(frequency / spectrum.resolution))]

        before = line(carrier, f)
        assert line(fixed, f) < 1e-3 * before  # gone from f (measured below -90 dB)
        assert line(fixed, f - sign * fc) < 1e-3 * before  # and not mirrored
        # A circular whirl of displacement amplitude A at f in the carrier frame is one at f + sign*f_c in the
        # fixed frame with the same A: its acceleration scales with the frequency squared.  Without the
        # rotating-frame terms the ratio would be 1 (a 2 % error at 1 kHz).
        expected = ((f + sign * fc) / f) ** 2
        assert line(fixed, f + sign * fc) / before == pytest.approx(expected, rel=2e-3)


def _acquired_fixed(samples: int, subdivisions: int) -> np.ndarray:
    """The batch record's fixed-frame channel, each internal mean from ``subdivisions`` finer means, each rotated."""
    fs = 50e3
    design = AntiAliasFilter(fs)
    D, L = design.delay_samples, design.oversampling
    engine = Engine(GEARSET, ring_motion=True, mesh_phase=-KIN.mesh_frequency_hz * D / fs)
    steps = samples + 2 * D - 1
    m = L * subdivisions
    edges = np.arange(steps * m + 1) / (m * fs)
    means = engine.advance(steps / fs, GEARSET.operation.input_speed, 150.0, mean_edges=edges)
    rotated = fixed_frame_acceleration(means.values, means.carrier_angle, OMEGA)
    coarse = rotated.reshape(-1, subdivisions, 2).mean(axis=1)
    return Decimator(design, 2).push(coarse)


def test_acquired_fixed_frame_converges_as_the_rotation_is_applied_on_finer_intervals():
    # The record rotates each internal mean (2.5 us) at its centre; the exact acquisition rotates the signal
    # at every instant.  Finer intervals converge on it; the record is within the bound of housing.py.
    count = 200
    record = pf.simulate(GEARSET, duration=count / 50e3)
    recorded = np.column_stack([record.ring_acc_fixed_x, record.ring_acc_fixed_y])
    one = _acquired_fixed(count, 1)
    assert np.max(np.abs(one - recorded)) < 1e-12 * _rms(recorded)  # the same computation
    results = {M: _acquired_fixed(count, M) for M in (2, 4, 8)}
    steps = [np.max(np.abs(a - b)) for a, b in [(one, results[2]), (results[2], results[4]), (results[4], results[8])]]
    assert steps[1] < 0.5 * steps[0] and steps[2] < 0.5 * steps[1]  # converging (measured about 1/M^2)
    error = np.max(np.abs(one - results[8])) / _rms(recorded)
    assert error < 1e-4  # Omega_c dt / 8 = 2e-5 of a jump; measured in the docs (docs/model.md)


def _all_fields_but_fixed(record) -> dict:
    return {f.name: getattr(record, f.name) for f in dataclasses.fields(record) if not f.name.startswith("ring_acc_fixed")}


def _lean_equals_full(gearset, **options):
    # fixed_frame=False runs the engine without its ring-motion channels and the second decimator.
    full = pf.simulate(gearset, **options)
    lean = pf.simulate(gearset, fixed_frame=False, **options)
    assert lean.ring_acc_fixed_x is None and lean.ring_acc_fixed_y is None
    expected, got = _all_fields_but_fixed(full), _all_fields_but_fixed(lean)
    assert [name for name in expected if not np.array_equal(got[name], expected[name])] == []


@pytest.mark.parametrize("antialias", [True, False])
@pytest.mark.parametrize("linear", [False, True])
def test_a_record_without_the_fixed_frame_keeps_every_other_field_bit_for_bit(antialias, linear):
    t = np.linspace(0.0, 0.02, 21)
    speed = GEARSET.operation.input_speed * (1 + 0.05 * t / 0.02)
    schedule = pf.InputSchedule(t, speed, np.full(t.size, 150.0), interpolation="linear" if linear else "hold")
    _lean_equals_full(GEARSET, duration=0.02, antialias=antialias, inputs=schedule)


@pytest.mark.parametrize("antialias", [True, False])
@pytest.mark.parametrize("case", ["all errors", "crack"])
def test_without_the_fixed_frame_excited_gear_sets_keep_every_other_field_bit_for_bit(case, antialias):
    # The exciters' output rows are formed apart from the ring-motion ones, as the structural modes' are.
    if case == "crack":
        gearset = dataclasses.replace(GEARSET, faults=(ToothFault("sun", 1, "crack", 0.3),))
    else:
        gearset = dataclasses.replace(GEARSET, errors=Errors(
            sun_planet_transmission_error=(0.5e-6,) * 4, ring_planet_transmission_error=(0.5e-6,) * 4,
            sun_eccentricity=10e-6, carrier_eccentricity=5e-6))
    _lean_equals_full(gearset, duration=0.01, antialias=antialias, coupling="per-planet")


def test_fixed_frame_must_be_a_bool():
    with pytest.raises(pf.InputError, match="fixed_frame must be True or False"):
        pf.simulate(GEARSET, duration=1e-3, fixed_frame="no")
