"""Exact integration: independent reference, refinement, symmetry, balance, transients."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from planetfmu.config import Mesh
from planetfmu.dynamics.engine import Engine
from planetfmu.errors import InputError
from planetfmu.dynamics.kinematics import kinematics
from reference_integrator import reference_outputs


def rel_rms(a, b):
    return float(np.sqrt(np.mean((np.asarray(a) - b) ** 2)) / np.sqrt(np.mean(np.asarray(b) ** 2)))


def engine_initial(engine):
    x = engine.physical_state()
    nr = x.size // 2
    return engine.basis @ x[:nr], engine.basis @ x[nr:]


@pytest.fixture(scope="module")
def reference_case(paper_gearset):
    engine = Engine(paper_gearset)
    q0, dq0 = engine_initial(engine)
    phase0 = engine.phase
    # 4 ms: 4 mesh cycles, 48 switching instants; samples off the switching grid.
    times = np.arange(1, 201) * 2e-5 + 3.3e-7
    samples = engine.advance(times[-1], sample_times=times)
    channels = slice(0, 2 + 2 * paper_gearset.geometry.planets)
    return engine, q0, dq0, phase0, times, samples.values[:, channels]


def test_matches_independent_expm_reference(paper_gearset, reference_case):
    engine, q0, dq0, phase0, times, values = reference_case
    reference = reference_outputs(paper_gearset, q0, dq0, phase0, times, basis=engine.basis)
    # Both are exact; what is left is roundoff amplified by the 1e15 N/m ring support.
    for channel in range(values.shape[1]):
        assert rel_rms(values[:, channel], reference[:, channel]) < 1e-8


def test_rigid_body_constraint_is_a_small_approximation(paper_gearset, reference_case):
    # The full model (with the free rigid rotation) differs only by the dropped
    # gyroscopic/centripetal coupling into that rotation, of relative order
    # Omega^2*m_p/k ~ 4e-6 on the loads; over these 4 ms it shows as ~4e-8.
    engine, q0, dq0, phase0, times, values = reference_case
    full = reference_outputs(paper_gearset, q0, dq0, phase0, times)
    for channel in range(values.shape[1]):
        assert rel_rms(values[:, channel], full[:, channel]) < 1e-6, channel


def test_refinement_50_vs_200_khz(paper_gearset):
    # Refinement: the same run point-sampled at 50 kHz and 200 kHz agrees at
    # common instants to 1e-6 relative RMS.  The engine is exact, so this guards
    # the sampling bookkeeping (what lands in which segment), not a truncation
    # error; the independent expm reference above checks the integration.
    duration = 0.02
    coarse = Engine(paper_gearset).advance(duration, sample_times=np.arange(1, 1001) / 50e3)
    fine = Engine(paper_gearset).advance(duration, sample_times=np.arange(1, 4001) / 200e3)
    for channel in range(coarse.values.shape[1]):
        assert rel_rms(coarse.values[:, channel], fine.values[3::4, channel]) < 1e-6


def test_step_by_step_equals_one_call(paper_gearset):
    h, n = 2e-5, 3000
    op = paper_gearset.operation
    bulk = Engine(paper_gearset).advance(n * h, sample_times=np.arange(1, n + 1) * h).values
    stepper = Engine(paper_gearset)
    steps = np.array([stepper.step(h, op.input_speed, op.input_torque) for _ in range(n)])
    assert rel_rms(steps, bulk) < 1e-9
    assert stepper.phase == pytest.approx(Engine(paper_gearset).dynamics(op.input_speed).mesh_frequency * n * h, rel=1e-14)


def test_periodic_start_has_no_transient(paper_gearset):
    kin = kinematics(paper_gearset)
    period = 1 / kin.mesh_frequency_hz
    t = np.linspace(0, period, 97, endpoint=False) + 1.1e-6
    times = np.concatenate([t + c * period for c in (0, 1, 7, 30)])
    values = Engine(paper_gearset).advance(times[-1], sample_times=times).values.reshape(4, t.size, -1)
    for cycle in (1, 2, 3):
        assert rel_rms(values[cycle], values[0]) < 1e-9


def test_planet_n_is_planet_1_shifted(paper_gearset):
    # docs/model.md, 'Mesh phasing': with (Zs+Zr)/N an integer, planet n's response is
    # planet 1's shifted by Zr*(n-1)/N mesh periods (mod 1), planet n leading.
    g = paper_gearset.geometry
    period = 1 / kinematics(paper_gearset).mesh_frequency_hz
    t = np.linspace(0.002, 0.003, 211)
    n = g.planets
    shifts = [((g.ring_teeth * p) % n) / n * period for p in range(n)]
    engine = Engine(paper_gearset)
    times = np.sort(np.concatenate([t + s for s in shifts]))
    values = engine.advance(times[-1], sample_times=times).values
    lookup = {round(x, 15): row for x, row in zip(times, values)}
    for p in range(1, n):
        ring_1 = np.array([lookup[round(x + shifts[p], 15)][2 + n] for x in t])
        ring_p = np.array([lookup[round(x, 15)][2 + n + p] for x in t])
        sun_1 = np.array([lookup[round(x + shifts[p], 15)][2] for x in t])
        sun_p = np.array([lookup[round(x, 15)][2 + p] for x in t])
        assert rel_rms(ring_p, ring_1) < 1e-9
        assert rel_rms(sun_p, sun_1) < 1e-9


def _mean_loads(gearset, input_speed):
    g = gearset.geometry
    engine = Engine(gearset, input_speed=input_speed)
    period = 1 / engine.dynamics(input_speed).mesh_frequency
    mean = engine.advance(20 * period, mean_edges=[0.0, 20 * period]).values[0]
    n = g.planets
    torque_error = mean[2 : 2 + n].sum() * g.base_radius(g.sun_pitch_radius) / gearset.operation.input_torque - 1
    planet_error = np.max(np.abs(mean[2 + n : 2 + 2 * n] / mean[2 : 2 + n] - 1))
    return torque_error, planet_error, mean


def test_mean_mesh_forces_balance_the_torque(paper_gearset):
    # Over whole mesh cycles of the periodic state the sun (no torsional support)
    # is in moment balance on average, sum(F_sn)*r_bs = T, and so is each planet,
    # mean F_sn = mean F_rn.  The rigid-body constraint leaves a defect of order
    # Omega^2*m_p/k (~1e-5 at the paper's speed), so it must shrink as Omega^2.
    speed = paper_gearset.operation.input_speed
    torque_error, planet_error, mean = _mean_loads(paper_gearset, speed)
    assert abs(torque_error) < 1e-5 and planet_error < 1e-5
    half_torque, half_planet, _ = _mean_loads(paper_gearset, speed / 2)
    assert torque_error / half_torque == pytest.approx(4.0, rel=0.05)
    assert planet_error / half_planet == pytest.approx(4.0, rel=0.05)
    assert mean[0:2] == pytest.approx([0, 0], abs=1e-6)  # no mean ring acceleration


def test_long_call_crosses_every_switch(paper_gearset):
    # One 1.3 ms call ends in the same state as 13 calls of 0.1 ms.
    one = Engine(paper_gearset)
    one.advance(1.3e-3)
    many = Engine(paper_gearset)
    for _ in range(13):
        many.advance(1e-4)
    assert one.physical_state() == pytest.approx(many.physical_state(), rel=1e-9, abs=1e-15)


def test_hundreds_of_cycles_in_one_call_equal_the_plain_recurrence(paper_gearset, monkeypatch):
    # 0.25 s crosses ~240 mesh cycles: the cycle starts advance 32 cycles per product
    # (SpeedDynamics.cycle_powers).  Against the plain recurrence (one product per cycle): every
    # sample, which each cycle start seeds, and the end state; and 250 calls of 1 ms, one or two cycles each.
    from planetfmu.dynamics import track

    times = np.arange(1, 12501) * 2e-5
    blocked_engine = Engine(paper_gearset)
    blocked = blocked_engine.advance(0.25, sample_times=times).values
    monkeypatch.setattr(track, "_FEW_CYCLES", 10**9)
    plain_engine = Engine(paper_gearset)
    plain = plain_engine.advance(0.25, sample_times=times).values
    assert rel_rms(blocked, plain) < 1e-13
    assert blocked_engine.physical_state() == pytest.approx(plain_engine.physical_state(), rel=1e-12, abs=1e-18)
    many = Engine(paper_gearset)
    for _ in range(250):
        many.advance(1e-3)
    assert blocked_engine.physical_state() == pytest.approx(many.physical_state(), rel=1e-10, abs=1e-16)


def test_constant_stiffness_at_rest_is_static_load_sharing(paper_gearset):
    # Analytical: equal stiffness, zero speed, static start: the state stays the
    # static equilibrium and each mesh carries T/(N*r_bs).
    constant = Mesh(stiffness_max=4e8, stiffness_min=4e8)
    gs = dataclasses.replace(paper_gearset, sun_planet=constant, ring_planet=constant)
    engine = Engine(gs, start="static", input_speed=0.0)
    values = engine.advance(0.05, sample_times=np.linspace(0, 0.05, 11)).values
    g = gs.geometry
    n = g.planets
    share = gs.operation.input_torque / (n * g.base_radius(g.sun_pitch_radius))
    assert values[:, 2 : 2 + 2 * n] == pytest.approx(share, rel=1e-9)
    assert np.abs(values[:, :2]).max() < 1e-6 * share / gs.ring.mass


def test_torque_step_settles_to_new_equilibrium(paper_gearset):
    constant = Mesh(stiffness_max=4e8, stiffness_min=4e8)
    gs = dataclasses.replace(paper_gearset, sun_planet=constant, ring_planet=constant)
    engine = Engine(gs, start="static", input_speed=0.0)
    g = gs.geometry
    share = 150.0 / (g.planets * g.base_radius(g.sun_pitch_radius))
    # At the step the mesh forces (set by displacements) have not moved yet ...
    first = engine.advance(1e-3, input_torque=300.0, sample_times=[0.0, 1e-3]).values
    assert first[0, 2] == pytest.approx(share, rel=1e-9)
    assert abs(first[1, 2] - share) > 1e-3 * share
    # ... and the damped response settles on twice the load (slowest pole ~ -24/s).
    late = engine.advance(1.5, sample_times=[1.5]).values[0]
    assert late[2 : 2 + 2 * g.planets] == pytest.approx(2 * share, rel=1e-6)


def test_state_is_continuous_across_input_changes(paper_gearset):
    engine = Engine(paper_gearset)
    engine.advance(1.3e-3)
    x = engine.physical_state()
    engine.advance(0.0, input_speed=200.0, input_torque=120.0)
    assert engine.physical_state() == pytest.approx(x, rel=1e-9, abs=1e-18)


def test_rest_start_decays_to_periodic_state(paper_gearset):
    # Transient check: from rest, the response converges to the periodic state
    # at the slowest decay rate (24 1/s): after 1.2 s within e^-29 of it.
    period = 1 / kinematics(paper_gearset).mesh_frequency_hz
    t = 1.2 + np.linspace(0, period, 50, endpoint=False)
    settled = Engine(paper_gearset).advance(t[-1], sample_times=t).values
    from_rest = Engine(paper_gearset, start="rest").advance(t[-1], sample_times=t).values
    early = Engine(paper_gearset, start="rest").advance(t[-1] - 1.2, sample_times=t - 1.2).values
    assert rel_rms(from_rest, settled) < 1e-6
    assert rel_rms(early, settled) > 1e-2  # a real transient was there


def test_speed_change_follows_mesh_phase(paper_gearset):
    engine = Engine(paper_gearset)
    start = engine.phase
    engine.advance(1e-3, input_speed=100.0)
    f_new = paper_gearset.geometry.ring_teeth * 100.0 * 39 / 132 / (2 * math.pi)
    assert engine.phase - start == pytest.approx(f_new * 1e-3, rel=1e-12)
    assert engine.input_speed == 100.0


@pytest.mark.parametrize(
    "kwargs, fragment",
    [
        (dict(duration=-1e-5), "duration must be >= 0"),
        (dict(duration=float("nan")), "duration must be a finite number"),
        (dict(duration=1e-5, input_speed=-1.0), "input_speed must be >= 0"),
        (dict(duration=1e-5, input_torque=float("nan")), "input_torque must be a finite number"),
        (dict(duration=1e-5, sample_times=[2e-5]), "sample_times must lie in"),
        (dict(duration=1e-5, mean_edges=[1e-6, 1e-6]), "mean_edges must be increasing"),
    ],
)
def test_bad_inputs_raise_input_error(paper_gearset, kwargs, fragment):
    engine = Engine(paper_gearset)
    with pytest.raises(InputError, match=fragment):
        engine.advance(**kwargs)


def test_free_translation_is_rejected(paper_gearset):
    from planetfmu.config import Body
    from planetfmu.errors import ConfigError

    free = dataclasses.replace(
        paper_gearset,
        sun=Body(mass=2.3, bearing_stiffness=0.0),
        ring=Body(mass=2.94, bearing_stiffness=0.0, torsional_stiffness=1e15),
        carrier=Body(mass=15.0, bearing_stiffness=0.0),
    )
    with pytest.raises(ConfigError, match="translate freely"):
        Engine(free)


def test_sample_on_a_switching_instant_takes_the_new_stiffness(paper_gearset):
    # Convention: segments are [start, end), so a sample exactly at a switching
    # instant sees the stiffness that starts there (mesh forces jump, state does not).
    engine = Engine(paper_gearset)
    f = engine.dynamics(paper_gearset.operation.input_speed).mesh_frequency
    switch = (1.0 + engine.schedule.boundaries[3]) / f  # a switching instant in cycle 1
    at, after, before = switch, switch + 1e-12, switch - 1e-12
    values = engine.advance(switch + 1e-6, sample_times=[before, at, after]).values
    jump = np.abs(values[2, 2:10] - values[0, 2:10]).max()
    assert jump > 1.0  # N: a stiffness switch moves at least one mesh force visibly
    assert values[1, 2:10] == pytest.approx(values[2, 2:10], abs=1e-6 * jump)


def test_long_calls_keep_memory_bounded(paper_gearset):
    import tracemalloc

    tracemalloc.start()
    Engine(paper_gearset).advance(10.0)
    peak = tracemalloc.get_traced_memory()[1]
    tracemalloc.stop()
    assert peak < 100e6  # bytes; unbounded, 10 s of events would take about 240 MB


@pytest.mark.parametrize("intervals", [0, -1, 2.5, True])
def test_step_means_rejects_bad_interval_counts(paper_gearset, intervals):
    with pytest.raises(InputError, match="intervals must be an integer >= 1"):
        Engine(paper_gearset).step_means(2e-5, 228.7, 150.0, intervals)


def test_free_ring_is_rejected(paper_gearset):
    from planetfmu.config import Body
    from planetfmu.errors import ConfigError

    free_ring = dataclasses.replace(paper_gearset, ring=Body(mass=2.94, torsional_stiffness=0.0))
    with pytest.raises(ConfigError, match="drives a free rotation"):
        Engine(free_ring)


def test_one_mean_interval_longer_than_a_block(paper_gearset):
    # 2 s hold 2000 mesh cycles, more than one block of 1024: the mean is
    # assembled from equal sub-intervals and equals their average.
    whole = Engine(paper_gearset).advance(2.0, mean_edges=[0.0, 2.0]).values[0]
    parts = Engine(paper_gearset).advance(2.0, mean_edges=np.linspace(0.0, 2.0, 9)).values.mean(axis=0)
    assert whole == pytest.approx(parts, rel=1e-12, abs=1e-9)


@pytest.mark.parametrize(
    "kwargs",
    [
        dict(input_speed=200.0, input_torque=120.0, sample_times=[2e-5]),  # beyond the step
        dict(input_speed=200.0, mean_edges=[1e-6, 1e-6]),  # not increasing
        dict(input_torque=120.0, sample_times=[float("nan")]),
        dict(input_speed=200.0, sample_times=[0.0], mean_edges=[0.0, 1e-5]),  # both
    ],
)
def test_refused_advance_changes_nothing(paper_gearset, kwargs):
    # advance() checks every argument before it applies new inputs: a refused
    # call leaves the state, the clock and the held inputs as they were.
    engine = Engine(paper_gearset)
    engine.advance(3.3e-4)
    before = engine.get_state()
    with pytest.raises(InputError):
        engine.advance(1e-5, **kwargs)
    assert engine.get_state() == before


def _replace_body(gearset, name, **fields):
    return dataclasses.replace(gearset, **{name: dataclasses.replace(getattr(gearset, name), **fields)})


def test_very_stiff_ring_support_is_not_a_free_translation(paper_gearset):
    # 1e20 N/m made the old eigenvalue threshold (relative to the largest) take
    # the 500 Hz modes for free motions.  The structural null space sees only the
    # allowed free rotation, and the run equals the 1e15 N/m one up to the
    # compliance the softer support adds, k_mesh/k_ring ~ 5e8/1e15 = 5e-7 of the
    # loads (measured 4e-7; 1e16 against 1e15 gives the same): 2e-6 of the peak.
    stiff = _replace_body(paper_gearset, "ring", torsional_stiffness=1e20)
    engine = Engine(stiff)
    assert engine.rigid_modes == 1
    times = np.linspace(1e-5, 1e-3, 50)
    values = engine.advance(times[-1], sample_times=times).values
    reference = Engine(paper_gearset).advance(times[-1], sample_times=times).values
    channels = slice(2, 2 + 2 * paper_gearset.geometry.planets)  # mesh forces, N
    peak = np.abs(reference[:, channels]).max()
    assert np.abs(values[:, channels] - reference[:, channels]).max() < 2e-6 * peak


def test_missing_planet_bearing_is_named(paper_gearset):
    from planetfmu.errors import ConfigError

    floating = _replace_body(paper_gearset, "planet", bearing_stiffness=0.0)
    with pytest.raises(ConfigError) as refused:
        Engine(floating)
    message = str(refused.value)
    assert "planet.bearing_stiffness" in message and "the planets on their bearings" in message
    assert "ring.torsional_stiffness" not in message  # the old diagnosis blamed the ring


def test_free_central_members_name_the_bearings(paper_gearset):
    from planetfmu.errors import ConfigError

    free = paper_gearset
    for name in ("sun", "ring", "carrier"):
        free = _replace_body(free, name, bearing_stiffness=0.0)
    with pytest.raises(ConfigError) as refused:
        Engine(free)
    message = str(refused.value)
    assert "translate freely" in message
    for name in ("sun", "ring", "carrier"):
        assert f"{name}.bearing_stiffness" in message and f"{name} x, y" in message
    # One free central member alone is fine: the meshes hold it.
    assert Engine(_replace_body(paper_gearset, "sun", bearing_stiffness=0.0)).rigid_modes == 1


def test_supported_sun_has_no_free_rotation(paper_gearset):
    # A torsional support on the sun removes the rigid rotation: nothing is constrained.
    held = _replace_body(paper_gearset, "sun", torsional_stiffness=1e9)
    engine = Engine(held)
    assert engine.rigid_modes == 0 and engine.basis.shape == (21, 21)


@pytest.mark.parametrize(
    "arguments, fragment",
    [
        (dict(input_speed=True), "input_speed must be a finite number"),
        (dict(input_speed="228.67"), "input_speed must be a finite number"),
        (dict(input_torque="abc"), "input_torque must be a finite number"),
        (dict(sample_times=["a", "b"]), "sample_times must be an array of numbers"),
    ],
)
def test_advance_refuses_values_that_are_not_numbers(paper_gearset, arguments, fragment):
    # A bool or a string is not a speed: refused as step() refuses it, not
    # converted by float(), and the engine is unchanged.
    engine = Engine(paper_gearset)
    before = engine.get_state()
    with pytest.raises(InputError, match=fragment):
        engine.advance(1e-4, **arguments)
    assert engine.get_state() == before


@pytest.mark.parametrize("kind", ["points", "means"])
@pytest.mark.parametrize(
    "speed_fraction, start, span",
    [(1.0, 0.0, 1e-3), (1.0, 3.3e-6, 1e-3), (1.0, 0.0, 12e-3), (0.1, 0.0, 2e-3), (0.0, 0.0, 1e-3)],
    ids=["1ms", "offset", "12ms", "slow", "standstill"],
)
def test_uniform_grid_outputs_equal_the_general_path(paper_gearset, monkeypatch, kind, speed_fraction, start, span):
    # planetfmu.dynamics.grid_outputs (tables of exp(lambda*n*dt)) against the
    # per-sample exponentials of the general path, on the same events.
    import planetfmu.dynamics.track as track_module

    speed = speed_fraction * paper_gearset.operation.input_speed
    rate = 400e3 if kind == "means" else 50e3
    grid = start + np.arange(round(span * rate) + 1) / rate
    arguments = {"mean_edges": grid} if kind == "means" else {"sample_times": grid[1:]}
    results = []
    for general in (False, True):
        if general:
            monkeypatch.setattr(track_module, "uniform_grid", lambda values: None)
        engine = Engine(paper_gearset, input_speed=speed)
        results.append(np.concatenate([engine.advance(span + start, **arguments).values for _ in range(3)]))
    scale = np.abs(results[1]).max(axis=0)
    assert np.max(np.abs(results[0] - results[1]) / scale) < 1e-12
