"""Floquet stability: the general multipliers against closed forms, the gearbox check, zones and chart.

References for the numbers checked here:

* Meissner's equation x'' + c x' + k(t) x = 0 with square-wave k (Meissner
  1918; Richards, Analysis of Periodically Time-Varying Systems, 1983): the
  monodromy matrix is the product of two 2x2 exponentials with elementary
  closed forms, and for c = 0 the solution is unstable iff |tr Phi| > 2.
* Liouville's formula: det Phi = exp(trace(A)*T) = exp(-c*T) for any k(t).
* Bolotin, The Dynamic Stability of Elastic Systems (1964): the first zone of
  parametric resonance is centred at twice the natural frequency.
* Rayleigh damping C = a*M + b*K: a mode of frequency w decays at (a + b*w^2)/2.
* Lin & Parker 2002 (J. Sound Vib. 249:129-145) and Parker & Lin 2004 (J.
  Mech. Des. 126:365-370): mesh phasing of equally spaced planets suppresses
  particular instabilities; here the cyclic-symmetry selection rule.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from planetfmu.config import RPM, Body, Damping, Mesh, Operation
from planetfmu.dynamics.engine import Engine
from planetfmu.dynamics.kinematics import kinematics
from planetfmu.dynamics.mesh_schedule import MeshSchedule
from planetfmu.dynamics.modal import ReducedModel, SpeedDynamics
from planetfmu.dynamics.stability import (
    UNSTABLE_MULTIPLIER,
    floquet_multipliers,
    monodromy_matrix,
    predicted_zones,
    stability_chart,
    stability_margin,
)
from planetfmu.errors import InputError

PAPER_RPM = 2183.6


# ----- the general function: Meissner's equation --------------------------------------
def meissner_exponential(k: float, c: float, t: float) -> np.ndarray:
    """exp(A t) for x'' + c x' + k x = 0 (underdamped, c^2 < 4k), written out with exp, cos and sin."""
    sigma = c / 2
    w = math.sqrt(k - sigma**2)
    e, cs, sn = math.exp(-sigma * t), math.cos(w * t), math.sin(w * t)
    return e * np.array([[cs + sigma / w * sn, sn / w], [-k / w * sn, cs - sigma / w * sn]])


def meissner_matrices(k1, k2, c):
    return [np.array([[0.0, 1.0], [-k, -c]]) for k in (k1, k2)]


@pytest.mark.parametrize(
    "k1, k2, d1, d2, c",
    [
        (1.3, 0.7, math.pi / 2, math.pi / 2, 0.0),  # centre of the first tongue, undamped
        (1.3, 0.7, math.pi / 2, math.pi / 2, 0.05),
        (4.0, 1.0, 0.3, 1.1, 0.4),  # unequal halves, strong variation, damped
        (2.0e8, 1.0e8, 1e-4, 3e-4, 300.0),  # gear-like scales (N/m per kg, s)
    ],
)
def test_meissner_monodromy_matches_the_closed_form(k1, k2, d1, d2, c):
    closed = meissner_exponential(k2, c, d2) @ meissner_exponential(k1, c, d1)
    phi = monodromy_matrix(meissner_matrices(k1, k2, c), [d1, d2])
    # expm (scaling and squaring) is accurate to a few eps*||A*t||; ||A t|| <= 2e4 here.
    assert phi == pytest.approx(closed, rel=1e-10, abs=1e-10 * np.abs(closed).max())
    mu = floquet_multipliers(meissner_matrices(k1, k2, c), [d1, d2])
    expected = np.linalg.eigvals(closed)
    assert sorted(np.abs(mu)) == pytest.approx(sorted(np.abs(expected)), rel=1e-9)
    assert np.abs(mu[0]) >= np.abs(mu[1])  # largest modulus first
    # Liouville: the product of the multipliers is exp(-c*T), whatever k(t) is.
    assert np.prod(mu).real == pytest.approx(math.exp(-c * (d1 + d2)), rel=1e-9)


def undamped_trace(k1, k2, d1, d2) -> float:
    """tr Phi of the undamped Meissner equation: 2 cos a cos b - (w1/w2 + w2/w1) sin a sin b."""
    w1, w2 = math.sqrt(k1), math.sqrt(k2)
    a, b = w1 * d1, w2 * d2
    return 2 * math.cos(a) * math.cos(b) - (w1 / w2 + w2 / w1) * math.sin(a) * math.sin(b)


@pytest.mark.parametrize(
    "excitation, inside",
    [
        (2.0, True),  # Bolotin's first zone is centred at twice the natural frequency (1 here)
        (1.2, False),  # between the first and second zones
        (3.0, False),  # above the first zone there is none
    ],
)
def test_undamped_meissner_tongue_points(excitation, inside):
    # k = 1 +- 0.3 in equal halves: natural frequency 1 rad/s at the mean stiffness.
    period = 2 * math.pi / excitation
    k1, k2, d = 1.3, 0.7, period / 2
    trace = undamped_trace(k1, k2, d, d)
    assert (abs(trace) > 2) == inside  # the literature's criterion at these points
    rho = np.abs(floquet_multipliers(meissner_matrices(k1, k2, 0.0), [d, d])).max()
    if inside:
        assert rho > 1.01
    else:
        # Undamped and stable: both multipliers on the unit circle (det = 1), to round-off.
        assert rho == pytest.approx(1.0, abs=1e-12)


def test_undamped_sweep_across_the_first_tongue_agrees_with_the_trace():
    k1, k2 = 1.3, 0.7
    for excitation in np.linspace(1.5, 2.6, 111):
        d = math.pi / excitation
        trace = undamped_trace(k1, k2, d, d)
        if abs(abs(trace) - 2) < 1e-6:
            continue  # on a boundary the two sides are not resolved
        rho = np.abs(floquet_multipliers(meissner_matrices(k1, k2, 0.0), [d, d])).max()
        # Undamped: stable means rho = 1 to round-off (~1e-15), unstable rho > 1 by
        # ~sqrt(|tr| - 2) >= 1e-3 away from the boundaries skipped above.
        assert (rho > 1 + 1e-9) == (abs(trace) > 2), excitation


def test_floquet_rejects_inconsistent_input():
    a = np.zeros((2, 2))
    with pytest.raises(InputError, match="one length per segment"):
        floquet_multipliers([a, a], [1.0])
    with pytest.raises(InputError, match="square matrices of one size"):
        floquet_multipliers([a, np.zeros((3, 3))], [1.0, 1.0])
    with pytest.raises(InputError, match="finite and >= 0"):
        floquet_multipliers([a], [-1.0])


# ----- the gearbox ---------------------------------------------------------------------
def with_damping(gearset, b, a=0.0):
    return dataclasses.replace(gearset, damping=Damping(mass_coefficient=a, stiffness_coefficient=b))


def test_gearbox_multiplier_equals_the_general_expm_product(paper_gearset):
    # Two independent routes to rho: the engine's product in modal coordinates and
    # plain expm of each segment's state matrix (the general function).  expm of
    # the stiff ring pole (|A*t| ~ 2e5) is accurate to ~eps*2e5 = 4e-11.
    gs = with_damping(paper_gearset, 1e-7)
    speed = PAPER_RPM * RPM
    reduced = ReducedModel(gs)
    schedule = MeshSchedule.from_gearset(gs)
    margin = stability_margin(gs, speed)
    mesh_frequency = kinematics(gs, speed).mesh_frequency_hz
    omega = margin.carrier_speed
    damping = reduced._damping + omega * reduced._gyro
    matrices = [reduced.state_matrix(k, omega, damping)[0] for k in schedule.segment_stiffness]
    mu = floquet_multipliers(matrices, schedule.segment_lengths / mesh_frequency)
    assert margin.multiplier == pytest.approx(np.abs(mu[0]), rel=1e-9)


def test_reference_multipliers(paper_gearset):
    # Regression values of this model (measured when the check was introduced),
    # to the digits that the two routes above agree on.
    assert stability_margin(paper_gearset).multiplier == pytest.approx(0.975697, abs=1e-6)
    assert stability_margin(with_damping(paper_gearset, 1e-7), PAPER_RPM * RPM).multiplier == pytest.approx(1.254512, abs=1e-6)
    assert stability_margin(with_damping(paper_gearset, 5e-7), 4861 * RPM).multiplier == pytest.approx(1.152483, abs=1e-6)


def test_away_from_resonance_the_decay_is_rayleigh_damping(paper_gearset):
    # Free vibration decays at the rate of the least damped mode, (a + b*w1^2)/2
    # for Rayleigh damping.  At 300 rpm the gyroscopic splitting of the lowest
    # (translational) pair is +-1.5 Hz of 500 Hz, 0.6 % in w^2: 1 % tolerance.
    from planetfmu.dynamics.modes import natural_modes

    gs = with_damping(paper_gearset, 5e-6, a=3.0)
    w1 = 2 * math.pi * next(m.frequency_hz for m in natural_modes(gs) if m.frequency_hz > 0)
    margin = stability_margin(gs, 300 * RPM)
    assert margin.stable
    assert margin.growth_rate == pytest.approx(-(3.0 + 5e-6 * w1**2) / 2, rel=0.01)


def test_default_config_is_stable(paper_gearset):
    margin = stability_margin(paper_gearset)
    assert margin.stable and margin.cause == "stable" and margin.multiplier < 1


def test_low_damping_at_the_paper_speed_is_refused(paper_gearset):
    gs = with_damping(paper_gearset, 1e-7)
    with pytest.raises(InputError) as refused:
        Engine(gs)
    message = str(refused.value)
    assert "unstable" in message and "parametric" in message
    assert "228.666 rad/s" in message and "2183.6 rpm" in message and "1.25451" in message
    for remedy in ("damping.stiffness_coefficient", "damping.mass_coefficient", "mesh.sun_planet.stiffness_max/mesh.sun_planet.stiffness_min"):
        assert remedy in message


def test_unstable_speed_is_refused_by_the_speed_path(paper_gearset):
    gs = with_damping(paper_gearset, 5e-7)
    reduced, schedule = ReducedModel(gs), MeshSchedule.from_gearset(gs)
    with pytest.raises(InputError, match=r"4861 rpm\) is unstable.*1\.15248"):
        SpeedDynamics(reduced, schedule, 4861 * RPM)


@pytest.mark.parametrize("rpm", [0.0, PAPER_RPM])
def test_zero_damping_gets_the_damping_message(paper_gearset, rpm):
    gs = with_damping(paper_gearset, 0.0)
    with pytest.raises(InputError) as refused:
        Engine(gs, input_speed=rpm * RPM)
    message = str(refused.value)
    assert "undamped" in message and "give damping.stiffness_coefficient or damping.mass_coefficient > 0" in message
    assert "centripetal" not in message
    assert stability_margin(gs, rpm * RPM).cause == "undamped"


def test_centripetal_softening_is_told_apart(paper_gearset):
    # The first segment's effective stiffness turns indefinite at 10,637 rad/s
    # (the limit stated in the README); rho itself reaches 1 only at ~10,670 rad/s,
    # and both kinds of speed are refused as softening.
    assert stability_margin(paper_gearset, 10_600.0).stable
    for speed in (10_650.0, 10_700.0, 20_000.0):
        margin = stability_margin(paper_gearset, speed)
        assert margin.cause == "softening", speed
    with pytest.raises(InputError, match="centripetal softening"):
        Engine(paper_gearset, input_speed=10_700.0)


@pytest.fixture
def engine_pair(paper_gearset):
    """Two engines at a stable speed (b = 5e-7 s, 2183.6 rpm: rho 0.9974) advanced alike."""
    gs = with_damping(paper_gearset, 5e-7)
    engines = [Engine(gs) for _ in range(2)]
    for engine in engines:
        engine.step(3.3e-4, PAPER_RPM * RPM, 150.0)
        engine.dynamics(2000 * RPM)  # a second cached speed, so the cache order is tested
    return engines


@pytest.mark.parametrize(
    "call",
    [
        lambda e, s: e.advance(1e-4, input_speed=s),
        lambda e, s: e.advance(1e-4, input_speed=s, sample_times=[5e-5]),
        lambda e, s: e.step(2e-5, s, 150.0),
        lambda e, s: e.step_means(2e-5, s, 150.0, 4),
        lambda e, s: e.set_state({**e.get_state(), "tracks": [{**e.get_state()["tracks"][0], "input_speed": s}]}),
    ],
    ids=["advance", "advance-samples", "step", "step_means", "set_state"],
)
def test_a_refused_speed_changes_nothing(engine_pair, call):
    engine, undisturbed = engine_pair
    before = engine.get_state()
    cache = list(engine._cache), list(engine._nodes)
    with pytest.raises(InputError, match="unstable"):
        call(engine, 4861 * RPM)  # rho 1.15 with this damping
    assert engine.get_state() == before
    assert (list(engine._cache), list(engine._nodes)) == cache
    # Bit-identical afterwards: the next step equals the undisturbed engine's.
    assert np.array_equal(engine.step(2e-5, 2100 * RPM, 140.0), undisturbed.step(2e-5, 2100 * RPM, 140.0))
    assert engine.get_state() == undisturbed.get_state()


# ----- predicted zones and the chart --------------------------------------------------
def test_zone_centres_follow_the_gear_train_kinematics(paper_gearset):
    # Each zone's sun speed, through the kinematics module (f_mesh = Zr*f_c,
    # f_c = f_sun*Zs/(Zs+Zr)), puts h*f_mesh on 2*f_i or on f_i + f_j (Bolotin).
    zones = predicted_zones(paper_gearset, (200 * RPM, 7000 * RPM))
    assert zones and all(a.input_speed <= b.input_speed for a, b in zip(zones, zones[1:]))
    for zone in zones:
        f_mesh = kinematics(paper_gearset, zone.input_speed).mesh_frequency_hz
        target = 2 * zone.modes[0].frequency_hz if zone.kind == "primary" else sum(m.frequency_hz for m in zone.modes)
        assert zone.harmonic * f_mesh == pytest.approx(target, rel=1e-12)
        assert 200 * RPM <= zone.input_speed <= 7000 * RPM and zone.half_width > 0


def test_mesh_phasing_selection_rule_for_primary_zones(paper_gearset):
    # Cyclic symmetry (N = 4 planets; Lin & Parker 1999, Parker & Lin 2004): harmonic
    # h of the mesh stiffness has wavenumber p = -h*Zs = h*Zr (mod 4), = h (mod 4)
    # for Zs = 39, Zr = 93.  Rotational modes carry wavenumber 0, translational
    # +-1, the planet mode 2; a primary zone needs p to be a difference of two of
    # a mode's wavenumbers: p = 0 for every type, p = 2 for translational only,
    # and odd p never.  The zones come from the modal projection, not this rule.
    zones = predicted_zones(paper_gearset, min_width=0.0)
    primaries = [z for z in zones if z.kind == "primary"]
    assert {z.harmonic % 4 for z in primaries} <= {0, 2}
    assert all(z.modes[0].type == "translational" for z in primaries if z.harmonic % 4 == 2)
    types_at_p0 = {z.modes[0].type for z in primaries if z.harmonic % 4 == 0}
    assert types_at_p0 == {"rotational", "translational", "planet"}


@pytest.fixture(scope="module")
def small_variation_chart(paper_gearset):
    # First-order (Bolotin) zones assume a small stiffness variation: max/min =
    # 1.2 (+-9 % about the mean) and b = 1e-7 s, light enough for many to open.
    mesh = Mesh(stiffness_max=5.6e8, stiffness_min=4.67e8)
    gs = dataclasses.replace(with_damping(paper_gearset, 1e-7), sun_planet=mesh, ring_planet=mesh)
    speeds = np.linspace(3000, 6500, 251) * RPM  # 14 rpm steps; the narrowest strong zone is +-7 rpm
    zones = predicted_zones(gs, (2900 * RPM, 6600 * RPM), min_width=2e-3)
    return gs, stability_chart(gs, speeds, harmonics=1), zones


def _tolerance(zone, step: float) -> float:
    """How far (rad/s) the exact zone may lie from the first-order one.

    Half-width, plus 0.3 % of the speed for the second-order shift of the centre
    (the stiffness variation is +-9 %, and eps^2 ~ 0.8 %, partly cancelling),
    plus half a grid step.  The gyroscopic split of translational pairs
    (2/(h*Zr) relative) is not added: zones of h >= 4 dominate here, where it
    stays below 0.5 % and is covered by the same allowance.
    """
    return zone.half_width + 3e-3 * zone.input_speed + step / 2


def test_strong_instabilities_lie_in_predicted_zones(small_variation_chart):
    gs, chart, zones = small_variation_chart
    step = chart.input_speeds[1] - chart.input_speeds[0]
    strong = []
    for low, high in chart.unstable_intervals():
        inside = (chart.input_speeds >= low) & (chart.input_speeds <= high)
        if chart.multipliers[inside].max() >= 1.01:  # grows by 1 % per mesh cycle or more
            strong.append((low, high))
    assert len(strong) >= 6  # the light damping opens many zones
    for low, high in strong:
        centre = (low + high) / 2
        distance = min(abs(centre - z.input_speed) - _tolerance(z, step) for z in zones)
        assert distance <= (high - low) / 2, (low / RPM, high / RPM)
    # The test means something only if the zones do not cover the range: the
    # chance that all intervals fall in them at random is coverage**count.
    grid = np.linspace(chart.input_speeds[0], chart.input_speeds[-1], 20001)
    covered = np.zeros(grid.size, bool)
    for z in zones:
        covered |= np.abs(grid - z.input_speed) <= _tolerance(z, step)
    assert covered.mean() < 0.35
    assert covered.mean() ** len(strong) < 1e-3


def test_zones_predicted_to_open_are_unstable(small_variation_chart):
    gs, chart, zones = small_variation_chart
    step = chart.input_speeds[1] - chart.input_speeds[0]
    # Zones at least one grid step wide (first order) cannot fall between grid points.
    inside = [z for z in zones if chart.input_speeds[0] < z.input_speed < chart.input_speeds[-1]]
    opening = [z for z in inside if z.opens and z.half_width >= step]
    assert len(opening) >= 5
    for zone in opening:
        window = np.abs(chart.input_speeds - zone.input_speed) <= _tolerance(zone, step)
        assert chart.multipliers[window].max() >= UNSTABLE_MULTIPLIER, zone


def test_chart_matches_the_single_speed_check(paper_gearset):
    speeds = np.array([1500.0, PAPER_RPM, 4861.0]) * RPM
    gs = with_damping(paper_gearset, 5e-7)
    chart = stability_chart(gs, speeds)
    for speed, rho, cause in zip(speeds, chart.multipliers, chart.causes):
        margin = stability_margin(gs, speed)
        assert rho == margin.multiplier and cause == margin.cause
    assert chart.stable.tolist() == [True, True, False]
    assert chart.unstable_intervals() == [(speeds[2], speeds[2])]
    data = chart.as_dict()
    assert data["speeds_rpm"] == pytest.approx([1500.0, PAPER_RPM, 4861.0]) and data["stable"] == [True, True, False]


@pytest.mark.parametrize("speeds", [[], [0.0, 1.0], [2.0, 1.0], [1.0, float("nan")]])
def test_chart_rejects_bad_speeds(paper_gearset, speeds):
    with pytest.raises(InputError, match="input_speeds must be finite"):
        stability_chart(paper_gearset, speeds)


def test_plotted_data_equals_the_chart(paper_gearset, tmp_path):
    from planetfmu.reports.stability_chart import draw_stability_chart

    gs = with_damping(paper_gearset, 1e-7)
    chart = stability_chart(gs, np.linspace(2000, 2400, 21) * RPM)
    drawn = draw_stability_chart(chart, operating_rpm=PAPER_RPM)
    curve = drawn.figure.axes[0].lines[0].get_xydata()
    assert np.array_equal(curve[:, 0], chart.rpm) and np.array_equal(curve[:, 1], chart.multipliers)
    assert np.array_equal(drawn.speeds_rpm, chart.rpm) and np.array_equal(drawn.multipliers, chart.multipliers)
    limit = drawn.figure.axes[0].lines[1].get_ydata()
    assert np.all(np.asarray(limit) == 1.0)  # the rho = 1 line
    unstable = drawn.figure.axes[0].lines[2].get_xydata()
    assert np.array_equal(unstable[:, 0], chart.rpm[~chart.stable])
    bands = np.array([[z.input_speed - z.half_width, z.input_speed + z.half_width] for z in chart.zones]) / RPM
    assert np.array_equal(drawn.zone_bands_rpm, bands.reshape(-1, 2))
    path = drawn.save(tmp_path / "chart.png")
    assert path.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_ring_support_of_1e20_runs(paper_gearset):
    # A stiffer ring support is no free motion: the modal check judges the
    # structure, not the stiffness scale, and the free vibration is stable.
    gs = dataclasses.replace(paper_gearset, ring=Body(mass=2.94, torsional_stiffness=1e20))
    assert stability_margin(gs).stable


def test_a_refused_speed_is_refused_again_without_a_new_decomposition(paper_gearset, monkeypatch):
    # A master may retry an unstable speed every step: the verdict is kept.
    import planetfmu.dynamics.engine as engine_module

    gs = dataclasses.replace(
        paper_gearset, damping=Damping(stiffness_coefficient=1e-7), operation=Operation(input_speed=100.0)
    )
    engine = Engine(gs)
    with pytest.raises(InputError, match="unstable") as first:
        engine.step(2e-5, 228.666, 150.0)
    built = []
    monkeypatch.setattr(engine_module, "SpeedDynamics", lambda *args: built.append(args))
    with pytest.raises(InputError, match="unstable") as again:
        engine.step(2e-5, 228.666, 150.0)
    assert built == [] and str(again.value) == str(first.value)
