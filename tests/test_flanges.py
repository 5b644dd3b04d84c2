"""The gearbox's flanges: sun and ring torques, the load torque input, J_eq.

Oracles: the model's own mass matrix and rigid-rotation null space (an
independent route to the rigid inertia), the lossless steady-state power and
torque balance of a planetary set with a fixed ring (T_c = T_s (Zs + Zr)/Zs,
T_r = T_c - T_s; e.g. Müller, "Epicyclic Drive Trains", 1982, ch. 2), and the
energy balance of a speed ramp.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from planetfmu.config import Body, GearSet, Geometry, gearset_from_dict
from planetfmu.dynamics.flanges import FlangeMap, load_torque_of, rigid_inertia, sun_side_torque
from planetfmu.dynamics.kinematics import carrier_speed
from planetfmu.dynamics.model import StructuralModel
from planetfmu.errors import ConfigError, InputError
from planetfmu.runs.stream import GearboxStream

GS = GearSet()
W_SUN = GS.operation.input_speed
LOAD = load_torque_of(GS, 150.0)  # 507.7 N*m on the carrier


def test_rigid_inertia_equals_the_kinetic_energy_of_the_models_rigid_rotation():
    # The model's free motion (null space of its stiffness terms, ring held by
    # its torsional support) scaled to a sun rotation of 1 rad: its kinetic
    # energy with the model's mass matrix is J_eq/2 per (rad/s)^2.  The null
    # space comes from the mesh geometry, not from the tooth-count kinematics
    # that rigid_inertia uses.
    cases = ((Geometry(), 1e15), (Geometry(planets=3), 1e15),
             (Geometry(planets=5, sun_teeth=40, planet_teeth=25, ring_teeth=90), 1e12))
    for geometry, ring_support in cases:
        gs = GearSet(geometry=geometry, ring=Body(mass=2.94, torsional_stiffness=ring_support))
        model = StructuralModel.from_gearset(gs)
        free = model.free_motions()
        assert free.shape[1] == 1
        mode = free[:, 0]
        g = gs.geometry
        mode = mode / (mode[model.index("sun", 2)] / g.base_radius(g.sun_pitch_radius))  # theta_s = 1 rad
        energy_inertia = float(mode @ model.mass @ mode)
        assert rigid_inertia(gs).total == pytest.approx(energy_inertia, rel=1e-12)


def test_rigid_inertia_of_the_paper_set():
    # Table 1 masses with the documented default shapes (docs/model.md): 6.62e-3 kg*m^2.
    j = rigid_inertia(GS)
    assert j.total == pytest.approx(6.62e-3, rel=2e-3)
    assert j.sun == pytest.approx(2.3 / 2 * 0.039**2, rel=1e-12)  # solid disc at its pitch radius


def test_sun_side_torque_rules():
    assert sun_side_torque(GS, 150.0, 0.0) == 150.0
    assert sun_side_torque(GS, 0.0, LOAD) == pytest.approx(150.0, rel=1e-15)
    assert sun_side_torque(GS, 0.0, 0.0) == 0.0
    with pytest.raises(InputError, match="input_torque .* and load_torque"):
        sun_side_torque(GS, 150.0, LOAD)
    with pytest.raises(InputError, match="load_torque must be a finite number"):
        sun_side_torque(GS, 0.0, math.nan)


def test_config_gives_the_torque_on_one_flange():
    from_load = gearset_from_dict({"operation": {"load_torque": LOAD}})
    assert from_load.operation.input_torque == pytest.approx(150.0, rel=1e-15)
    with pytest.raises(ConfigError, match="operation.load_torque must not be given with input_torque"):
        gearset_from_dict({"operation": {"load_torque": LOAD, "input_torque": 150.0}})
    with pytest.raises(ConfigError) as caught:
        gearset_from_dict({"operation": {"load_torque": "heavy", "speed": 1}})
    assert len(caught.value.problems) == 2


@pytest.mark.parametrize("antialias, frame_size", [(False, 1), (True, 1), (False, 50), (True, 50)])
def test_steady_state_power_and_torque_balance(antialias, frame_size):
    # Lossless set, ring fixed: mean(sun_torque)*w_s = load*w_c and
    # sun + ring = load.  The model's constrained rigid rotation leaves a
    # documented 4e-6 in the mean moment balance (docs/model.md; measured
    # 4.3e-6 and 6.1e-6 here): bound 1e-5, tighter than the 1e-4.
    stream = GearboxStream(GS, antialias=antialias, frame_size=frame_size)
    torque = sun_side_torque(GS, 0.0, LOAD)
    h = 1e-3
    sun, ring = [], []
    for _ in range(1000):  # 1 s: 10.75 carrier revolutions
        out = stream.step(h, W_SUN, torque)
        sun.append(out.sun_torque)
        ring.append(out.ring_torque)
    power_in = np.mean(sun) * W_SUN
    power_out = LOAD * carrier_speed(GS, W_SUN)
    assert abs(power_in / power_out - 1) < 1e-5
    assert abs((np.mean(sun) + np.mean(ring)) / LOAD - 1) < 1e-5


def test_torques_are_step_means_not_aliased_samples():
    # At a 1 ms step the 1 kHz mesh ripple sampled once per step would sit at
    # a fixed phase; the step mean of the sun teeth torque over 1 ms (one mesh
    # period to 1e-5) is flat.  Against it: the ripple seen at 20 us.
    fine = GearboxStream(GS)
    samples = [fine.step(2e-5, W_SUN, 150.0).sun_torque for _ in range(500)]
    coarse = GearboxStream(GS)
    means = [coarse.step(1e-3, W_SUN, 150.0).sun_torque for _ in range(50)]
    assert np.std(samples) > 1.0  # N*m: the ripple is real
    assert np.std(means) < 1e-4 * 150
    assert np.mean(samples) == pytest.approx(np.mean(means), rel=1e-4)


def test_the_energy_of_a_speed_ramp_is_the_rigid_kinetic_energy():
    # Work in at the sun minus work out at the carrier over a run-up equals
    # the gear train's rigid kinetic energy gained, with J_eq from the model's
    # mass matrix (first test).  The J_eq term is in sun_torque by
    # construction; what this checks is that the meshes pass the static work
    # through and carry no inertial share of their own.  The speed is held over each step (a
    # staircase): the scheme's own work is J*sum(dw*w_k) = J/2*(w1^2 - w0^2)
    # + J/2*sum(dw^2), the second term kept in the expectation.
    h, steps, torque = 2e-4, 1000, 15.0
    w = np.linspace(0.5 * W_SUN, W_SUN, steps + 1)
    stream = GearboxStream(GS, input_speed=w[0], input_torque=torque)
    work = 0.0
    for k in range(1, steps + 1):
        out = stream.step(h, w[k], torque)
        work += (out.sun_torque * w[k] - load_torque_of(GS, torque) * carrier_speed(GS, w[k])) * h
    j = rigid_inertia(GS).total
    gained = 0.5 * j * (w[-1] ** 2 - w[0] ** 2) + 0.5 * j * np.sum(np.diff(w) ** 2)
    # The static load's work (514 J, four times the energy gained) passes
    # through with the model's 4e-6 moment balance; the mesh ripple (8 % of
    # the torque at this step) averages out over whole mesh periods, within
    # about its amplitude times one period: 1e-4 of the energy gained here
    # (1e-3 at 150 N*m, measured).
    assert work == pytest.approx(gained, rel=3e-4)


def test_flange_map_reads_the_mesh_force_channels():
    flanges = FlangeMap(GS)
    values = np.zeros(2 + 3 * 4)
    values[2:6] = 1000.0  # sun mesh forces, N
    values[6:10] = 1000.0  # ring mesh forces, N
    sums = flanges.sums(values)
    assert sums.tolist() == [4000.0, 4000.0]
    sun, ring = flanges.torques(sums, 10.0)
    g = GS.geometry
    assert sun == pytest.approx(4000 * g.base_radius(g.sun_pitch_radius) + 10.0 * rigid_inertia(GS).total)
    assert ring == pytest.approx(4000 * g.base_radius(g.ring_pitch_radius))


def _cases():
    from planetfmu.config import Errors, ToothFault

    run_out = dataclasses.replace(GS, errors=Errors(carrier_eccentricity=2e-6, sun_eccentricity=1e-6))
    cracked = dataclasses.replace(GS, faults=(ToothFault("sun", 1, "crack", 0.3),))
    return {
        "healthy": (GS, [W_SUN] * 6),
        "speed changing every step": (GS, list(np.linspace(W_SUN, 0.97 * W_SUN, 6))),
        "run-outs at rest (exciters with lam = 0)": (run_out, [0.0] * 6),
        "run-outs turning": (run_out, [W_SUN] * 6),
        # retimed modal data: the exciters' rows and rates follow the speed (a stale cache once did not)
        "run-outs, speed changing every step": (run_out, list(np.linspace(W_SUN, 0.92 * W_SUN, 12))),
        "cracked sun tooth": (cracked, [W_SUN] * 6),
    }


@pytest.mark.parametrize("case", list(_cases()))
@pytest.mark.parametrize("h", [2e-5, 1e-3])
def test_force_sums_are_the_means_of_the_mesh_force_channels(case, h):
    # The flanges' fast paths integrate only the two force sums; the engine's
    # general interval means (an independent code path, docs/time.md) of
    # every channel give the same, and the outputs stay step()'s bit for bit.
    from planetfmu.dynamics.engine import Engine

    gearset, speeds = _cases()[case]
    fast, plain, means, frames = (Engine(gearset, input_speed=speeds[0]) for _ in range(4))
    flanges = FlangeMap(gearset)
    times = np.arange(1, 6) * (h / 5)
    for w in speeds:
        values, sums = fast.step_with_sums(h, w, 150.0)
        assert np.array_equal(values, plain.step(h, w, 150.0))
        expected = flanges.sums(means.step_means(h, w, 150.0, 1)[0])
        np.testing.assert_allclose(sums, expected, rtol=1e-10)
        samples, frame_sums = frames.advance(h, w, 150.0, sample_times=times, force_sums=True)
        np.testing.assert_allclose(frame_sums, expected, rtol=1e-10)
        assert samples.values.shape == (5, values.size)


@pytest.mark.parametrize("antialias, frame_size", [(False, 1), (True, 1), (False, 50), (True, 50)])
def test_the_first_step_carries_the_inertial_torque_in_every_mode(antialias, frame_size):
    # A speed change on the very first step (the acquisition builds a fresh
    # engine settled at the new speed) still costs J_eq*dw/h at the sun.
    h, w0, w1 = 1e-3, 100.0, 110.0
    first = []
    for speeds in ((w1, w1 + 10.0), (w0, w1)):  # from rest at w1 vs a change w0 -> w1
        stream = GearboxStream(GS, antialias=antialias, frame_size=frame_size, input_speed=speeds[0], input_torque=0.0)
        first.append(stream.step(h, speeds[1], 0.0).sun_torque)
    assert first[0] == pytest.approx(first[1], rel=1e-9)
    assert first[1] == pytest.approx(rigid_inertia(GS).total * (w1 - w0) / h, rel=1e-9)
