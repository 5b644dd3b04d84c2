"""Displacement errors: sun and carrier run-out and static transmission error (docs/faults.md).

Oracles:
- the independent expm integrator (tests/reference_integrator.py), which takes
  the errors from their definitions (mesh_errors) and fits its own exciter
  coefficients;
- a second formulation of the carrier's run-out: an offset of the carrier-planet
  bearings' rest positions instead of mesh errors;
- kinematics: with constant mesh stiffness a sun run-out makes a cyclically
  symmetric set's ring whirl at exactly the sun's speed in the fixed frame, a
  carrier run-out at the carrier's;
- the frequency response of the full model (all 3(N+3) coordinates, no
  rigid-body constraint) for the amplitude;
- the exact path (a decomposition at every speed) for the interpolating one.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from conftest import lin_parker_gearset
from planetfmu.config import Errors, GearSet
from planetfmu.config.schema import gearset_from_dict, gearset_to_dict
from planetfmu.dynamics.engine import Engine
from planetfmu.dynamics.kinematics import carrier_speed, mesh_frequency
from planetfmu.dynamics.mesh_schedule import MeshSchedule
from planetfmu.dynamics.model import StructuralModel
from planetfmu.errors import ConfigError, InputError
from fmu_cases import gearbox_ring_acc_y
from reference_integrator import mesh_errors, pin_offset_shift, reference_outputs

STE = {"sun_planet_transmission_error": [1e-6, 2e-6, 0.0, 0.5e-6], "ring_planet_transmission_error": 0.7e-6}
SUN = {"sun_eccentricity": 5e-6, "sun_eccentricity_angle_deg": 40.0}
CARRIER = {"carrier_eccentricity": 5e-6, "carrier_eccentricity_angle_deg": -70.0}
ALL = {**STE, **SUN, **CARRIER}


def rel_rms(a, b):
    return float(np.sqrt(np.mean((np.asarray(a) - b) ** 2)) / np.sqrt(np.mean(np.asarray(b) ** 2)))


def with_errors(base: GearSet, **errors) -> GearSet:
    data = gearset_to_dict(base)
    data["errors"] = errors
    return gearset_from_dict(data)


def initial_condition(engine):
    x = engine.physical_state()
    nr = x.size // 2
    return engine.basis @ x[:nr], engine.basis @ x[nr:]


@pytest.fixture(scope="module")
def samples():
    return np.arange(1, 201) * 2e-5 + 3.3e-7  # 4 ms, off the switching grid


@pytest.mark.parametrize("errors", [STE, SUN, CARRIER, ALL], ids=["transmission", "sun", "carrier", "all"])
def test_matches_independent_expm_reference(paper_gearset, samples, errors):
    gearset = with_errors(paper_gearset, **errors)
    engine, healthy = Engine(gearset), Engine(paper_gearset)
    engine.advance(1.3e-3)
    healthy.advance(1.3e-3)
    q0, dq0 = initial_condition(engine)
    reference = reference_outputs(gearset, q0, dq0, engine.phase, samples, basis=engine.basis)
    got = engine.advance(samples[-1], sample_times=samples).values[:, :10]
    base = healthy.advance(samples[-1], sample_times=samples).values[:, :10]
    for channel in range(10):
        # The errors' share of each channel (a few % of it) to 2e-8: both are exact, and what is left is
        # the round-off of the whole signal (1e-11 of it, amplified by the 1e15 N/m ring support).
        assert rel_rms(got[:, channel] - base[:, channel], reference[:, channel] - base[:, channel]) < 2e-8, channel


def test_carrier_runout_equals_pin_offset(paper_gearset, samples):
    # The same run-out as an offset of the planet bearings' rest positions: the planets then sit
    # shifted by the offset, and every output is the same.
    gearset = with_errors(paper_gearset, **CARRIER)
    engine, healthy = Engine(gearset), Engine(paper_gearset)
    engine.advance(1.3e-3)
    healthy.advance(1.3e-3)
    q0, dq0 = initial_condition(engine)
    shifted = reference_outputs(gearset, q0 + pin_offset_shift(gearset), dq0, engine.phase, samples,
                                basis=engine.basis, carrier_pin_offset=True)
    got = engine.advance(samples[-1], sample_times=samples).values[:, :10]
    base = healthy.advance(samples[-1], sample_times=samples).values[:, :10]
    for channel in range(10):
        assert rel_rms(got[:, channel] - base[:, channel], shifted[:, channel] - base[:, channel]) < 2e-8, channel


def fixed_frame_ring(samples):
    """The ring's acceleration (carrier-frame channels) turned into the fixed frame, as x + iy (m/s^2)."""
    return np.exp(1j * samples.carrier_angle) * (samples.values[:, 0] + 1j * samples.values[:, 1])


def complex_rel_rms(a, b):
    return float(np.sqrt(np.mean(np.abs(a - b) ** 2) / np.mean(np.abs(b) ** 2)))


@pytest.mark.parametrize("planets", [3, 4, 5])
def test_sun_runout_whirls_the_ring_at_the_sun_speed(planets):
    # Constant mesh stiffness: no parametric excitation, and the cyclically symmetric set's translation
    # is isotropic.  The run-out turns with the sun, so the ring whirls forward at exactly the sun's
    # speed in the fixed frame, with no backward part.
    base = lin_parker_gearset(planets)
    speed = base.operation.input_speed
    times = np.arange(1, 4001) * 2e-5
    run = Engine(with_errors(base, sun_eccentricity=3e-6, sun_eccentricity_angle_deg=25.0)).advance(
        times[-1], sample_times=times)
    ring = fixed_frame_ring(run)
    whirl = np.exp(1j * speed * times)
    amplitude = np.vdot(whirl, ring) / times.size
    assert abs(amplitude) > 1e-3  # m/s^2: a real response
    assert complex_rel_rms(ring, amplitude * whirl) < 1e-9


@pytest.mark.parametrize("planets", [3, 4, 5])
def test_carrier_runout_is_static_on_the_carrier_with_a_once_per_turn_load_pattern(planets):
    # Constant stiffness: the pin circle's offset is fixed on the carrier, so every output is constant
    # (a fixed transducer sees it once per carrier revolution); by cyclic symmetry the planets' extra
    # mesh loads are the wave-number-1 pattern Re(A exp(i psi_n)), for any N >= 3.
    base = lin_parker_gearset(planets)
    times = np.arange(1, 1001) * 2e-5
    run = Engine(with_errors(base, carrier_eccentricity=3e-6, carrier_eccentricity_angle_deg=25.0)).advance(
        times[-1], sample_times=times)
    healthy = Engine(base).advance(times[-1], sample_times=times)
    extra = run.values[:, 2:2 + 2 * planets] - healthy.values[:, 2:2 + 2 * planets]
    assert np.max(np.ptp(extra, axis=0)) < 1e-9 * np.max(np.abs(extra))
    psi = 2 * np.pi * np.arange(planets) / planets
    pattern = np.column_stack([np.cos(psi), np.sin(psi)])
    for mesh in (extra[0, :planets], extra[0, planets:]):
        fit, *_ = np.linalg.lstsq(pattern, mesh, rcond=None)
        assert np.linalg.norm(fit) > 1.0  # N: a real load
        assert np.max(np.abs(pattern @ fit - mesh)) < 1e-8 * np.max(np.abs(mesh))


def test_transmission_error_amplitude_matches_full_frequency_response():
    # Constant stiffness: the steady response to the transmission error is harmonic at the mesh
    # frequency.  The full model's impedance (all coordinates, the rigid rotation free) gives its
    # phasor independently; the engine's rigid-body constraint drops O(Omega^2 m_p / k) ~ 1e-6 of it.
    gearset = with_errors(lin_parker_gearset(4), sun_planet_transmission_error=[1e-6, 0.0, 2e-6, 0.0],
                          ring_planet_transmission_error=1e-6)
    model = StructuralModel.from_gearset(gearset)
    schedule = MeshSchedule.from_gearset(gearset)
    speed = gearset.operation.input_speed
    omega_c = carrier_speed(gearset, speed)
    f_mesh = mesh_frequency(gearset, omega_c)
    n = model.planets
    k = np.repeat([model.mean_sun_stiffness, model.mean_ring_stiffness], n)
    directions = np.vstack([model.sun_mesh_vectors, model.ring_mesh_vectors])
    # Phasor of the errors (e = Re(E exp(2*pi*i*phi))) from their definition at two phases.
    error = mesh_errors(gearset, model, schedule, 0.0) - 1j * mesh_errors(gearset, model, schedule, 0.25)
    w = 2 * math.pi * f_mesh
    impedance = (model.stiffness(k[:n], k[n:], omega_c) - w**2 * model.mass
                 + 1j * w * (model.damping + omega_c * model.gyroscopic))
    q = np.linalg.solve(impedance, -directions.T @ (k * error))
    force = k * (directions @ q + error)  # phasors of the mesh forces (N)
    times = np.arange(1, 2001) * 2e-5
    engine = Engine(gearset)
    got = engine.advance(times[-1], sample_times=times)
    healthy = Engine(lin_parker_gearset(4)).advance(times[-1], sample_times=times)
    phase = 2 * math.pi * f_mesh * times
    expected = (force[None, :] * np.exp(1j * phase)[:, None]).real
    dynamic = got.values[:, 2:2 + 2 * n] - healthy.values[:, 2:2 + 2 * n]
    assert rel_rms(dynamic, expected) < 2e-6  # measured 4e-7


def test_interpolated_speed_changes_match_exact_path(paper_gearset):
    # A speed that changes every 1 ms step (a ramp held per step) and a ramp within one call: the
    # interpolating path against a decomposition at every speed, to the 1e-6 of the signal's RMS the
    # multi-rate issue sets for healthy runs.
    gearset = with_errors(paper_gearset, **ALL)
    speed = gearset.operation.input_speed
    fast, exact = Engine(gearset), Engine(gearset, exact_speed=True)
    times = np.arange(1, 51) * 2e-5
    got, want = [], []
    for step in range(12):
        w = speed * (1 + 0.002 * step)
        got.append(fast.advance(1e-3, w, sample_times=times).values)
        want.append(exact.advance(1e-3, w, sample_times=times).values)
    got, want = np.concatenate(got), np.concatenate(want)
    for channel in range(got.shape[1]):
        assert rel_rms(got[:, channel], want[:, channel]) < 1e-6, channel
    knots = np.array([0.0, 0.01])
    fast_ramp = Engine(gearset).advance_profile(knots, [speed], slopes=[20.0], sample_times=np.arange(1, 501) * 2e-5)
    exact_ramp = Engine(gearset, exact_speed=True).advance_profile(knots, [speed], slopes=[20.0],
                                                                   sample_times=np.arange(1, 501) * 2e-5)
    for channel in range(got.shape[1]):
        assert rel_rms(fast_ramp.values[:, channel], exact_ramp.values[:, channel]) < 1e-6, channel


def test_a_ramp_within_one_call_follows_the_instantaneous_frequency(paper_gearset):
    # advance_profile takes a ramp in blocks of one speed's modal data; the exciters there turn at each
    # segment's own rate (planetfmu.dynamics.chirp).  Oracle: a staircase of 10 us steps held at the
    # ramp's mid speeds, each decomposed exactly (its error is second order in the step: 4e-7 against a
    # DOP853 solution, measured).  The errors' share of the signal (run minus the healthy run) agrees to
    # 2e-5 of itself (measured 5e-6; one block-wide exciter rate gave 1e-3).
    gearset = with_errors(paper_gearset, **ALL)
    speed, torque, slope, dt, steps = gearset.operation.input_speed, gearset.operation.input_torque, 67.0, 1e-5, 200
    times = np.arange(1, steps + 1) * dt

    def shares(make):
        return make(gearset) - make(paper_gearset)

    def ramp(g):
        return Engine(g, exact_speed=True).advance_profile([0.0, steps * dt], [speed], slopes=[slope],
                                                           sample_times=times).values

    def staircase(g):
        engine = Engine(g, exact_speed=True)
        return np.array([engine.step(dt, speed + slope * (k + 0.5) * dt, torque) for k in range(steps)])

    got, want = shares(ramp), shares(staircase)
    for channel in (0, 1, 2, 6, 10):
        assert rel_rms(got[:, channel], want[:, channel]) < 2e-5, channel


def test_steady_state_stays_locked_to_the_phase(paper_gearset):
    # After 0.5 s (about 500 mesh cycles and 20 sun turns) the run is where a fresh engine started on the
    # steady state at the same mesh phase is: the exciters did not drift from the phase, and the
    # quasi-periodic start (sun run-out) is the steady state.
    gearset = with_errors(paper_gearset, **ALL)
    long = Engine(gearset)
    long.advance(0.5)
    fresh = Engine(gearset, mesh_phase=long.phase)
    times = np.arange(1, 101) * 2e-5
    a = long.advance(times[-1], sample_times=times).values
    b = fresh.advance(times[-1], sample_times=times).values
    for channel in range(a.shape[1]):
        assert rel_rms(a[:, channel], b[:, channel]) < 1e-10, channel  # measured 2e-13


def test_steps_means_and_state_agree_with_one_call(paper_gearset):
    gearset = with_errors(paper_gearset, **ALL)
    op = gearset.operation
    h, count = 2e-5, 400
    bulk = Engine(gearset).advance(count * h, sample_times=np.arange(1, count + 1) * h).values
    stepper = Engine(gearset)
    steps = np.array([stepper.step(h, op.input_speed, op.input_torque) for _ in range(count)])
    assert np.max(np.abs(steps - bulk)) <= 1e-9 * np.max(np.abs(bulk))
    edges = np.arange(0, 21) * 5e-5
    means = Engine(gearset).advance(1e-3, mean_edges=edges).values
    step_means = Engine(gearset).step_means(1e-3, op.input_speed, op.input_torque, 20)
    assert np.max(np.abs(means - step_means)) <= 1e-9 * np.max(np.abs(means))
    # Saved mid-run and restored into a new engine: the rest bit for bit.
    first = Engine(gearset)
    first.advance(0.0123)
    saved = first.get_state()
    second = Engine(gearset)
    second.set_state(saved)
    np.testing.assert_array_equal(first.advance(2e-3, sample_times=[1e-3, 2e-3]).values,
                                  second.advance(2e-3, sample_times=[1e-3, 2e-3]).values)


def test_zero_errors_are_the_healthy_gear_set_bit_for_bit(paper_gearset):
    zero = with_errors(paper_gearset, sun_eccentricity=0.0, carrier_eccentricity=0.0,
                       sun_planet_transmission_error=0.0, ring_planet_transmission_error=[0.0] * 4)
    assert not zero.errors.displacement
    times = np.arange(1, 101) * 2e-5
    np.testing.assert_array_equal(Engine(zero).advance(2e-3, sample_times=times).values,
                                  Engine(paper_gearset).advance(2e-3, sample_times=times).values)


def test_errors_make_a_constant_stiffness_set_vibrate():
    # The point: with constant stiffness the healthy output is round-off; an error excites it.
    # (One planet's mesh: the same error on every sun mesh of this in-phase set (Zs/N whole) excites
    # only rotational modes, in which the ring does not translate; Parker 2000.)
    base = lin_parker_gearset(4)
    times = np.arange(1, 501) * 2e-5
    healthy = Engine(base).advance(times[-1], sample_times=times).values[:, 0]
    gearset = with_errors(base, sun_planet_transmission_error=[1e-6, 0.0, 0.0, 0.0])
    excited = Engine(gearset).advance(times[-1], sample_times=times).values[:, 0]
    assert np.std(healthy) < 1e-9 and np.std(excited) > 1.0  # m/s^2


def test_a_torque_too_low_for_the_errors_is_refused_and_changes_nothing(paper_gearset):
    gearset = with_errors(paper_gearset, sun_planet_transmission_error=1e-6)
    engine = Engine(gearset)
    need = engine.dynamics(gearset.operation.input_speed).separation_torque()[0]
    assert 0 < need < gearset.operation.input_torque
    before = engine.get_state(), list(engine._cache), list(engine._nodes)
    with pytest.raises(InputError, match=r"input_torque = 1 N\*m is too low .* teeth would separate"):
        engine.step(1e-3, gearset.operation.input_speed, 1.0)
    with pytest.raises(InputError, match="too low"):
        engine.step(1e-3, 1.01 * gearset.operation.input_speed, 1.0)  # a new speed too: judged on its nodes
    with pytest.raises(InputError, match="too low"):
        engine.advance_profile([0.0, 1e-3], [gearset.operation.input_speed], input_torque=0.0)
    assert (engine.get_state(), list(engine._cache), list(engine._nodes)) == before
    with pytest.raises(InputError, match="too low"):
        Engine(gearset, input_torque=0.5 * need)
    engine.step(1e-3, gearset.operation.input_speed, 1.05 * need)  # above it (and its 2 % margin): runs


def mesh_forces(gearset, torque, duration):
    """Sun and ring mesh forces (N) over ``duration`` (s) of the steady state at ``torque`` (N*m), 200 kHz."""
    n = gearset.geometry.planets
    times = np.arange(1, int(duration * 200e3) + 1) / 200e3
    return Engine(gearset, input_torque=torque).advance(times[-1], sample_times=times).values[:, 2:2 + 2 * n]


@pytest.mark.parametrize("errors", [{"carrier_eccentricity": 40e-6}, {"sun_eccentricity": 40e-6, "sun_eccentricity_angle_deg": 30},
                                    {"sun_planet_transmission_error": [6e-6, 0.0, 3e-6, 0.0]},
                                    {"sun_eccentricity": 20e-6, "fault": [{"member": "sun", "tooth": 1, "severity": 0.2}]}],
                         ids=["carrier", "sun", "transmission", "sun-with-a-cracked-sun-tooth"])
def test_the_torque_needed_keeps_every_mesh_loaded(paper_gearset, errors):
    # The engine's own time response is the oracle: just above the torque the check asks for, no mesh
    # force goes negative over many mesh cycles (and every phase of a sun run-out); the check sums the
    # errors' amplitudes, so it may ask for more than needed, but for one constant error (the carrier's)
    # it is tight: just below it, a mesh force goes negative.
    errors = dict(errors)
    faults = errors.pop("fault", None)
    gearset = with_errors(paper_gearset, **errors)
    if faults:  # a fault's period: coarse samples of every segment, the worst ones again finely
        data = gearset_to_dict(gearset)
        data["fault"] = faults
        gearset = gearset_from_dict(data)
    need = Engine(gearset, input_torque=1e4).dynamics(gearset.operation.input_speed).separation_torque()[0]
    duration = 0.05 if "sun_eccentricity" not in errors else 0.1  # 4 turns of the sun relative to the carrier
    assert mesh_forces(gearset, 1.03 * need, duration).min() > 0  # the engine asks for 1.02 * need
    if "carrier_eccentricity" in errors:
        # Below it the engine refuses; the model is linear, so that run is the healthy one at that torque
        # plus the errors' share (the difference of two accepted runs).
        share = mesh_forces(gearset, 1.03 * need, 0.01) - mesh_forces(paper_gearset, 1.03 * need, 0.01)
        assert (mesh_forces(paper_gearset, 0.98 * need, 0.01) + share).min() < 0


def test_a_gear_set_that_unloads_a_mesh_by_itself_is_refused_with_errors_whatever_the_torque(paper_gearset):
    # A 0.3 deg planet position error alone drives a ring mesh force negative at the paper's point (the
    # phasing model keeps the planets' static loads); with a displacement error on top no torque helps.
    data = gearset_to_dict(paper_gearset)
    data["errors"] = {"planet_position_deg": [0.0, 0.3, 0.0, 0.0], "sun_planet_transmission_error": 1e-6}
    with pytest.raises(InputError, match="the gear set itself unloads the ring mesh of planet .* whatever the torque"):
        Engine(gearset_from_dict(data))


def test_bad_errors_are_listed_at_once(paper_gearset):
    with pytest.raises(ConfigError) as caught:
        with_errors(paper_gearset, sun_eccentricity=-1e-6, carrier_eccentricity="5um",
                    sun_eccentricity_angle_deg=float("nan"), sun_planet_transmission_error=[1e-6, 1e-6],
                    ring_planet_transmission_error=[1e-6, -1e-6, 0.0, 0.0])
    text = str(caught.value)
    for rule in ("errors.sun_eccentricity must be >= 0", "errors.carrier_eccentricity must be a number (m)",
                 "errors.sun_eccentricity_angle_deg must be a finite number",
                 "errors.sun_planet_transmission_error must give one amplitude per planet (4), got 2",
                 "errors.ring_planet_transmission_error[2] must be >= 0"):
        assert rule in text
    with pytest.raises(ConfigError, match="must be >= 0"):
        GearSet(errors=Errors(carrier_eccentricity=-1.0))


def test_errors_round_trip_through_the_config_schema(paper_gearset):
    gearset = with_errors(paper_gearset, **ALL)
    again = gearset_from_dict(gearset_to_dict(gearset))
    assert again.errors == gearset.errors
    assert again.errors.ring_planet_transmission_error == (0.7e-6,) * 4
    assert dataclasses.replace(gearset, errors=Errors()).errors.displacement is False


def test_the_gearbox_fmu_runs_the_errors_and_exposes_them_as_parameters(tmp_path, paper_gearset):
    # The build's errors travel in the FMU's resources; errors_* parameters change them without a rebuild.
    pytest.importorskip("fmpy")
    from fmpy import read_model_description
    from fmpy.validation import validate_fmu

    from planetfmu.errors import FmuError
    from planetfmu.fmi.build import build_fmus
    from planetfmu.masters import cosimulate
    from planetfmu.runs.batch import simulate

    gearset = with_errors(paper_gearset, **ALL)
    built = build_fmus(gearset, tmp_path / "fmus")
    assert validate_fmu(str(built.gearbox)) == []
    names = {v.name for v in read_model_description(str(built.gearbox)).modelVariables}
    assert {"errors_sun_eccentricity", "errors_carrier_eccentricity_angle",
            "errors_ring_planet_transmission_error_4"} <= names
    options = dict(duration=0.01, antialias=True)
    fmi = cosimulate(gearset, fmu_dir=tmp_path / "fmus", **options)
    library = simulate(gearset, **options)
    for name in ("ring_acc_y", "signal"):
        assert rel_rms(fmi.columns()[name], library.columns()[name]) < 1e-9, name

    def run(parameters):
        return gearbox_ring_acc_y(built.gearbox, parameters)

    changed = with_errors(paper_gearset, sun_eccentricity=8e-6, sun_eccentricity_angle_deg=90.0)
    values = run({"errors_sun_eccentricity": 8e-6, "errors_sun_eccentricity_angle": math.pi / 2,
                  "errors_carrier_eccentricity": 0.0, **{f"errors_{mesh}_transmission_error_{k}": 0.0
                                                        for mesh in ("sun_planet", "ring_planet") for k in range(1, 5)}})
    expected = simulate(changed, duration=201 * 2e-5, antialias=False).ring_acc_y[1:]
    assert rel_rms(values, expected) < 1e-9
    with pytest.raises(FmuError, match="status 3") as refused:
        run({"errors_sun_eccentricity": -1e-6, "errors_ring_planet_transmission_error_2": -2e-6})
    assert "errors_sun_eccentricity must be >= 0" in str(refused.value)
    assert "errors_ring_planet_transmission_error_2 must be >= 0" in str(refused.value)
    with pytest.raises(FmuError, match="status 3") as refused:
        run({"errors_sun_eccentricity": 1e-3})  # 1 mm: the teeth would separate at the paper's torque
    assert "teeth would separate" in str(refused.value)


def test_the_libcosim_master_refuses_a_start_the_fmu_would_fail_before_libcosim_runs(tmp_path, paper_gearset):
    # libcosim 0.0.6 ends the process when an FMU fails to initialise (docs/fmu.md): the master judges the
    # start with the library first, so the user gets the engine's reason and the process lives.
    pytest.importorskip("libcosimpy")
    from planetfmu.masters import cosimulate

    gearset = with_errors(paper_gearset, carrier_eccentricity=200e-6)  # needs about 800 N*m
    with pytest.raises(InputError, match="too low for the gear set's displacement errors"):
        cosimulate(gearset, master="libcosim", fmu_dir=tmp_path, duration=0.002)
    assert not any(tmp_path.iterdir())  # refused before anything was built
