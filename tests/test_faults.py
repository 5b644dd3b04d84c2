"""Local tooth faults: where and when they act, against the kinematics; their rules; the healthy limit.

Oracles: the instants a faulty tooth enters each mesh follow from the tooth
counts and the planet spacing alone (docs/faults.md, 'When a tooth is in
contact'), independently of the schedule code; a mesh force jumps exactly
where its stiffness does (the deflection is continuous), so the faulty-minus-
healthy mesh force jumps at those instants and nowhere else; the gear set's
cyclic symmetry maps a fault on planet 2 onto the same fault on planet 1; a
fault of severity 0 is no fault, bit for bit.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from planetfmu.config import Errors, GearSet, Geometry, ToothFault, gearset_from_dict, gearset_to_dict
from planetfmu.dynamics.kinematics import kinematics
from planetfmu.dynamics.mesh_schedule import MeshSchedule
from planetfmu.errors import ConfigError
from planetfmu.runs.batch import simulate
from fmu_cases import gearbox_ring_acc_y

PAPER = GearSet()
# A second gear set, with an odd planet count and (Zs + Zr)/N = 30: Zs = 21, Zp = 24, Zr = 69, N = 3.
SECOND = dataclasses.replace(PAPER, geometry=Geometry(planets=3, sun_teeth=21, planet_teeth=24, ring_teeth=69))


def constant_stiffness(gearset):
    """``gearset`` with both meshes at a constant stiffness: healthy, it does not vibrate at all."""
    sun, ring = gearset.sun_planet, gearset.ring_planet
    return dataclasses.replace(
        gearset,
        sun_planet=dataclasses.replace(sun, stiffness_max=sun.stiffness_min),
        ring_planet=dataclasses.replace(ring, stiffness_max=ring.stiffness_min),
    )
SAMPLES_PER_CYCLE = 200  # point samples per mesh cycle: a jump is located to 1/200 cycle, and the
# fastest ringing (about 7 kHz at a 1 kHz mesh) moves by a small part of its amplitude per sample


def _run(gearset, faults, cycles, **options):
    f_mesh = kinematics(gearset).mesh_frequency_hz
    faulty = dataclasses.replace(gearset, faults=tuple(faults))
    rate = SAMPLES_PER_CYCLE * f_mesh
    return simulate(faulty, duration=cycles / f_mesh, sample_rate=rate, antialias=False, **options), f_mesh


def _entries(gearset, fault, cycles):
    """Mesh phases (cycles) at which the faulty tooth enters each mesh, from the kinematics alone.

    Returns {mesh index (sun meshes 0..N-1, ring meshes N..2N-1): sorted phases in [0, cycles)}.
    """
    g = gearset.geometry
    n, zs, zp, zr = g.planets, g.sun_teeth, g.planet_teeth, g.ring_teeth
    turns = [2 * math.pi * p / n / (2 * math.pi) for p in range(n)]  # planet angles psi_p in revolutions
    if gearset.errors.planet_position:
        turns = [t + e / (2 * math.pi) for t, e in zip(turns, gearset.errors.planet_position)]
    j = fault.tooth - 1
    found = {}
    if fault.member == "sun":
        # The sun tooth at carrier angle 0 at t = 0 is tooth 1; tooth j meets a planet at angle psi_p
        # after the sun has turned j + Zs*psi_p/(2*pi) teeth relative to the carrier, and every Zs later.
        for p in range(n):
            first = j + zs * turns[p]
            if first < turns[0] * zs - 1e-9:  # planet 1 with an error: tooth 1 is the first to reach it
                first += zs
            found[p] = [first + zs * m for m in range(-2, int(cycles / zs) + 2)]
    elif fault.member == "ring":
        # The planets run over the fixed ring: planet p at psi_p reaches ring tooth j at carrier phase
        # j - Zr*psi_p/(2*pi) (mesh cycles), and every Zr later.
        for p in range(n):
            found[n + p] = [j - zr * turns[p] + zr * m for m in range(-2, int(cycles / zr) + 4)]
    else:
        # Planet p's mesh cycles start at phi = -fractional offset of its mesh (phasing); the tooth enters
        # the sun mesh at local cycle j and the ring mesh floor(Zp/2) cycles later.
        p = fault.planet - 1
        sun_offset = (-zs * turns[p]) % 1.0
        ring_offset = (zr * turns[p]) % 1.0
        # A crack or breakage loads both flanks; a spall only the one it is on (docs/faults.md).
        if fault.kind != "spall" or fault.flank == "sun":
            found[p] = [j - sun_offset + zp * m for m in range(-2, int(cycles / zp) + 2)]
        if fault.kind != "spall" or fault.flank == "ring":
            found[n + p] = [j + zp // 2 - ring_offset + zp * m for m in range(-2, int(cycles / zp) + 2)]
    return {mesh: sorted(x for x in phases if 0 < x < cycles) for mesh, phases in found.items()}


def _force_jumps(record, planets):
    """Sample steps where each mesh force jumps (mesh index -> step indices)."""
    forces = np.hstack([record.sun_mesh_force, record.ring_mesh_force])
    steps = np.abs(np.diff(forces, axis=0))
    jumps = {}
    for mesh in range(2 * planets):
        column = steps[:, mesh]
        scale = np.abs(forces[:, mesh]).mean()
        # A jump: one sample step far larger than its neighbours' (a smooth signal's steps change slowly).
        neighbours = np.maximum(np.roll(column, 1), np.roll(column, -1))
        found = np.nonzero((column > 0.01 * scale) & (column > 3 * neighbours))[0]
        jumps[mesh] = found[(found > 0) & (found < column.size - 1)]  # np.roll wraps at the ends
    return jumps


MISPLACED = dataclasses.replace(PAPER, errors=Errors(planet_position=(0.0, math.radians(0.3), 0.0, math.radians(-0.2))))


@pytest.mark.parametrize("gearset", [PAPER, SECOND, MISPLACED], ids=["paper", "N3", "position-errors"])
@pytest.mark.parametrize(
    "fault",
    [
        ToothFault("sun", 5, "crack", 0.3),
        ToothFault("ring", 11, "crack", 0.3),
        ToothFault("planet", 4, "crack", 0.3, planet=2),
        ToothFault("planet", 4, "spall", 0.4, planet=1, extent=0.5, flank="ring"),
        ToothFault("sun", 2, "breakage"),
    ],
    ids=lambda f: f"{f.member}-{f.kind}",
)
def test_the_faulty_tooth_acts_when_the_kinematics_put_it_in_contact(gearset, fault):
    # At constant mesh stiffness the healthy gear set does not vibrate, and a mesh force jumps only
    # where the fault changes that mesh's stiffness (the deflection is continuous): as the faulty
    # tooth enters and leaves (a spall: the spalled middle of its contact), and nowhere else.
    gearset = constant_stiffness(gearset)
    teeth = {"sun": gearset.geometry.sun_teeth, "ring": gearset.geometry.ring_teeth,
             "planet": gearset.geometry.planet_teeth}[fault.member]
    cycles = 2 * teeth + 3
    record, f_mesh = _run(gearset, [fault], cycles)
    healthy, _ = _run(gearset, [], cycles)
    assert np.ptp(healthy.ring_acc_y) < 1e-9 * np.abs(record.ring_acc_y).max()
    planets = gearset.geometry.planets
    jumps = _force_jumps(record, planets)
    entries = _entries(gearset, fault, cycles)
    for mesh in range(2 * planets):
        contact = gearset.contact_ratio("sun_planet" if mesh < planets else "ring_planet")
        begin, end = (contact * (1 - fault.extent) / 2, contact * (1 + fault.extent) / 2) if fault.kind == "spall" else (0.0, contact)
        edges = np.sort([start + edge for start in entries.get(mesh, []) for edge in (begin, end)])
        edges = edges[(edges > 0.05) & (edges < cycles - 0.05)]
        # Sample i is at mesh phase i/R (R samples per cycle) and a sample on an edge already has the new
        # stiffness, so an edge at x shows in the step from sample ceil(x*R) - 1 to ceil(x*R).
        expected = np.ceil(edges * SAMPLES_PER_CYCLE - 1e-9).astype(int) - 1
        assert np.array_equal(jumps[mesh], expected), (mesh, jumps[mesh][:8], expected[:8])
    # A sun tooth's impacts on the planets follow one another at 1/(N*(f_s - f_c)) when they are
    # equally spaced: the first jump of each planet's mesh, as simulated.
    if fault.member == "sun" and gearset.errors.symmetric:
        first = np.sort([jumps[mesh][0] for mesh in range(planets)]) / SAMPLES_PER_CYCLE
        assert np.diff(first) == pytest.approx(teeth / planets, abs=1.5 / SAMPLES_PER_CYCLE)


def test_sun_fault_contacts_are_one_sun_fault_period_apart():
    # Feng & Zuo 2012: a sun tooth meets the N planets in turn at N*(f_sun - f_c) = N*f_mesh/Zs.
    fault = ToothFault("sun", 1, "crack", 0.3)
    entries = _entries(PAPER, fault, 80)
    first = sorted(min(phases) for phases in entries.values())
    f_mesh = kinematics(PAPER).mesh_frequency_hz
    spacing = np.diff(first) / f_mesh
    k = kinematics(PAPER)
    assert spacing == pytest.approx(1 / (4 * (k.sun_frequency_hz - k.carrier_frequency_hz)), rel=1e-12)
    schedule = MeshSchedule.from_gearset(dataclasses.replace(PAPER, faults=(fault,)))
    assert schedule.period == 39


def test_a_fault_on_planet_2_is_the_fault_on_planet_1_shifted_by_the_planet_spacing():
    # (Zs + Zr)/N = 33: rotating the gear set by one planet spacing maps planet 2 onto planet 1, and
    # planet 2's meshes run 1/4 cycle ahead of planet 1's (offset (-Zs) mod N / N = 1/4).
    one = _run(PAPER, [ToothFault("planet", 3, "crack", 0.3, planet=1)], 30)[0]
    two = _run(PAPER, [ToothFault("planet", 3, "crack", 0.3, planet=2)], 30)[0]
    shift = SAMPLES_PER_CYCLE // 4
    assert np.max(np.abs(one.sun_mesh_force[:, 0] - simulate(PAPER, duration=one.time[-1] + one.time[1],
                  sample_rate=1 / one.time[1], antialias=False).sun_mesh_force[:, 0])) > 1.0  # the fault shows
    for name in ("sun_mesh_force", "ring_mesh_force"):
        a, b = getattr(one, name), getattr(two, name)
        for p in range(4):  # planet p+1 with the fault on 2 is planet p with the fault on 1, a quarter cycle earlier
            scale = np.abs(a[:, p]).max()
            assert np.max(np.abs(b[:-shift, (p + 1) % 4] - a[shift:, p])) < 1e-9 * scale, (name, p)


@pytest.mark.parametrize("antialias", [False, True])
def test_severity_zero_is_the_healthy_gear_set_bit_for_bit(antialias):
    healthy = simulate(PAPER, duration=0.02, antialias=antialias)
    for fault in (ToothFault("sun", 3, "crack", 0.0), ToothFault("planet", 2, "spall", 0.0, planet=3, extent=0.2, flank="sun")):
        record = simulate(dataclasses.replace(PAPER, faults=(fault,)), duration=0.02, antialias=antialias)
        assert np.array_equal(record.ring_acc_y, healthy.ring_acc_y) and np.array_equal(record.signal, healthy.signal)
    assert MeshSchedule.from_gearset(dataclasses.replace(PAPER, faults=(ToothFault("sun", 3, "crack", 0.0),))).period == 1


def test_breakage_removes_the_tooth_pair_and_a_crack_scales_the_mesh():
    # Single-pair contact of a broken tooth: no contact at all; two pairs: the other pair alone.
    schedule = MeshSchedule.from_gearset(dataclasses.replace(PAPER, faults=(ToothFault("sun", 1, "breakage"),)))
    sun = PAPER.sun_planet
    phases = np.array([0.1, 0.9, 1.3]) * 1.0  # planet 1's sun mesh: double, single, double contact of tooth 1
    eps = PAPER.contact_ratio("sun_planet")
    assert 0.1 < eps - 1 < 0.9 and 1.3 < eps
    assert schedule.stiffness(phases)[:, 0] == pytest.approx([sun.stiffness_max - sun.stiffness_min, 0.0,
                                                              sun.stiffness_max - sun.stiffness_min])
    healthy = MeshSchedule.from_gearset(PAPER)
    after = np.array([eps + 0.01, 5.0])  # the tooth is in no mesh (it meets planet p at 9.75*(p-1)): healthy
    assert np.array_equal(schedule.stiffness(after), healthy.stiffness(after))
    cracked = MeshSchedule.from_gearset(dataclasses.replace(PAPER, faults=(ToothFault("sun", 1, "crack", 0.25),)))
    assert cracked.stiffness(phases)[:, 0] == pytest.approx(0.75 * np.array([sun.stiffness_max, sun.stiffness_min,
                                                                             sun.stiffness_max]))


def test_the_fault_period_shares_modal_data_between_segments():
    # 39 mesh cycles of segments, but only a few distinct stiffness states to decompose.
    schedule = MeshSchedule.from_gearset(dataclasses.replace(PAPER, faults=(ToothFault("sun", 1, "crack", 0.3),)))
    assert schedule.segments == 39 * 12
    assert schedule.state_stiffness.shape[0] < schedule.segments / 5
    assert np.array_equal(schedule.state_stiffness[schedule.segment_state], schedule.segment_stiffness)
    assert schedule.segment_lengths.sum() == pytest.approx(39.0, rel=1e-14)


def test_bad_fault_specifications_are_all_reported_at_once():
    with pytest.raises(ConfigError) as error:
        gearset_from_dict({"fault": [
            {"member": "sun", "tooth": 40, "kind": "crack", "severity": 0.2},  # Zs = 39
            {"member": "planet", "planet": 5, "tooth": 3, "kind": "crack", "severity": 0.2},  # N = 4
            {"member": "ring", "tooth": 2, "kind": "crack", "severity": 1.0},  # >= 1 outside breakage
            {"member": "ring", "tooth": 2, "kind": "dent", "severity": 0.1},
            {"member": "ring", "tooth": 2, "kind": "crack", "severity": 0.1, "depth": 3},
            {"member": "moon", "tooth": 2, "kind": "crack", "severity": 0.1},
            {"member": "planet", "planet": 1, "tooth": 2, "kind": "spall", "severity": 0.1, "extent": 0.3},
        ]})
    text = str(error.value)
    for expected in (
        "fault[1].tooth must be between 1 and the sun's 39 teeth, got 40",
        "fault[2].planet must be between 1 and the 4 planets, got 5",
        "fault[3].severity must be < 1 for a crack",
        "fault[4].kind must be one of crack, spall, breakage, got 'dent'",
        "unknown key 'depth' in [[fault]] 5",
        "fault[6].member must be one of sun, planet, ring, got 'moon'",
        "fault[7].flank must be one of sun, ring for a planet spall",
    ):
        assert expected in text, text
    assert text.startswith("7 problems")


def test_faults_round_trip_through_the_toml_schema():
    faults = (ToothFault("planet", 7, "spall", 0.2, planet=3, extent=0.4, flank="sun"), ToothFault("ring", 1, "breakage"))
    gearset = dataclasses.replace(PAPER, faults=faults)
    assert gearset_from_dict(gearset_to_dict(gearset)).faults == faults
    assert "fault" not in gearset_to_dict(PAPER)


def test_a_fault_run_through_the_fmus_equals_the_library(tmp_path):
    # The gearbox FMU carries the build's gear set, faults included (its resources), and steps the same engine.
    pytest.importorskip("fmpy")
    from planetfmu.fmi.build import build_fmus
    from planetfmu.masters import cosimulate

    faulty = dataclasses.replace(PAPER, faults=(ToothFault("ring", 2, "spall", 0.4, extent=0.6),))
    build_fmus(faulty, tmp_path / "fmus")
    options = dict(duration=0.01, antialias=True)
    fmi = cosimulate(faulty, fmu_dir=tmp_path / "fmus", **options)
    library = simulate(faulty, **options)
    healthy = simulate(PAPER, **options)
    assert np.array_equal(fmi.time, library.time)
    for name in ("ring_acc_y", "signal"):
        column = library.columns()[name]
        error = np.sqrt(np.mean((fmi.columns()[name] - column) ** 2) / np.mean(column**2))
        assert error < 1e-9, (name, error)
    assert not np.allclose(library.ring_acc_y, healthy.ring_acc_y)  # the fault is in there


@pytest.fixture(scope="module")
def one_second_records():
    """Ring accelerations (m/s2) of 1 s at 50 kHz: healthy and with a 20 % crack on each member."""
    faults = {"healthy": None, "sun": ToothFault("sun", 1, "crack", 0.2), "ring": ToothFault("ring", 1, "crack", 0.2),
              "planet": ToothFault("planet", 1, "crack", 0.2, planet=1)}
    return {name: simulate(dataclasses.replace(PAPER, faults=() if fault is None else (fault,)), duration=1.0)
            for name, fault in faults.items()}


@pytest.mark.parametrize("member", ["sun", "ring", "planet"])
def test_the_envelope_spectrum_peaks_at_the_fault_frequency(one_second_records, member):
    # Below half the mesh frequency, the strongest envelope line of the 2-8 kHz band (the resonances
    # between mesh harmonics 2 and 8) is a harmonic of the fault's frequency (short impacts: a flat
    # series): N*(f_s - f_c) for the sun, N*f_c for the ring, 2*f_mesh/Zp for a planet crack, which
    # loads both flanks (Feng & Zuo 2012).
    from planetfmu.signals.envelope import envelope_spectrum

    k = kinematics(PAPER)
    expected = {"sun": k.sun_fault_frequency_hz, "ring": k.ring_fault_frequency_hz,
                "planet": 2 * k.planet_fault_frequency_hz}[member]
    spectrum = envelope_spectrum(one_second_records[member].ring_acc_y, 50e3, (2000.0, 8000.0))
    low = (spectrum.frequency > 5.0) & (spectrum.frequency < k.mesh_frequency_hz / 2)
    peak = spectrum.frequency[low][np.argmax(spectrum.amplitude[low])]
    harmonic = round(peak / expected)
    assert 1 <= harmonic <= 3 and abs(peak - harmonic * expected) <= spectrum.resolution, (peak, expected)
    if member != "ring":  # N*f_c is also the healthy set's planet-pass line; the others are the fault's own
        healthy = envelope_spectrum(one_second_records["healthy"].ring_acc_y, 50e3, (2000.0, 8000.0))
        assert spectrum.amplitude_at(expected) > 10 * healthy.amplitude_at(expected)


def test_simulate_and_analyze_find_a_sun_fault_from_the_command_line(tmp_path, capsys):
    import json

    from planetfmu.cli import main

    config = tmp_path / "sun.toml"
    config.write_text('[[fault]]\nmember = "sun"\ntooth = 1\nkind = "crack"\nseverity = 0.2\n')
    lines = {}
    for name, options in (("faulty", ["--config", str(config)]), ("healthy", [])):
        out = tmp_path / f"{name}.npz"
        assert main(["simulate", *options, "--duration", "0.5", "--out", str(out)]) == 0
        capsys.readouterr()
        assert main(["analyze", str(out), "--envelope", "2000", "8000", "--column", "ring_acc_y", "--json"]) == 0
        report = json.loads(capsys.readouterr().out)
        lines[name] = {(line["member"], line["harmonic"]): line["amplitude"] for line in report["envelope"]["fault_lines"]}
    assert lines["faulty"][("sun", 1)] > 10 * lines["healthy"][("sun", 1)]


def test_the_remembered_cycle_start_gives_the_segment_by_segment_result(monkeypatch):
    # A call that starts within a fault's period takes the period's remaining segments from its
    # remembered start by one product; crossing them one by one must agree to round-off.
    import planetfmu.dynamics.track as track

    faulty = dataclasses.replace(PAPER, faults=(ToothFault("ring", 7, "crack", 0.3),))
    batched = simulate(faulty, duration=0.5, antialias=False, chunk_samples=3001)
    monkeypatch.setattr(track, "_SERIAL_CROSSINGS", 10**9)
    serial = simulate(faulty, duration=0.5, antialias=False, chunk_samples=3001)
    error = np.sqrt(np.mean((batched.ring_acc_y - serial.ring_acc_y) ** 2) / np.mean(serial.ring_acc_y**2))
    assert 0 < error < 1e-12


def test_a_faulty_engine_restored_from_its_state_continues_bit_for_bit():
    from planetfmu.dynamics.engine import Engine

    faulty = dataclasses.replace(PAPER, faults=(ToothFault("sun", 7, "breakage"),))
    times = np.arange(1, 5001) * 2e-5
    first = Engine(faulty)
    first.advance(0.0613, sample_times=np.array([0.0613]))  # past a period start (39 mesh cycles, 39 ms)
    second = Engine(faulty)
    second.set_state(first.get_state())
    assert "period_start_real" in first.get_state()["tracks"][0]
    a = first.advance(0.1, sample_times=times)
    b = second.advance(0.1, sample_times=times)
    assert np.array_equal(a.values, b.values)


def test_the_gearbox_fmu_exposes_each_faults_tooth_severity_and_extent(tmp_path):
    # A harness varies the damage of a build's fault without rebuilding: fault_<k>_tooth, _severity, _extent.
    pytest.importorskip("fmpy")
    from fmpy import read_model_description
    from fmpy.validation import validate_fmu

    from planetfmu.errors import FmuError
    from planetfmu.fmi.build import build_fmus
    
    faulty = dataclasses.replace(PAPER, faults=(ToothFault("sun", 4, "crack", 0.3),
                                                ToothFault("planet", 2, "spall", 0.2, planet=3, extent=0.5, flank="ring")))
    built = build_fmus(faulty, tmp_path / "fmus")
    assert validate_fmu(str(built.gearbox)) == []
    names = {v.name for v in read_model_description(str(built.gearbox)).modelVariables}
    assert {"fault_1_tooth", "fault_1_severity", "fault_2_tooth", "fault_2_severity", "fault_2_extent"} <= names
    assert "fault_1_extent" not in names

    def run(parameters):
        return gearbox_ring_acc_y(built.gearbox, parameters)

    # Severity 0 on both: the healthy gear set, as the library runs it.
    healthy = simulate(PAPER, duration=201 * 2e-5, antialias=False).ring_acc_y[1:]
    values = run({"fault_1_severity": 0.0, "fault_2_severity": 0.0})
    assert np.sqrt(np.mean((values - healthy) ** 2) / np.mean(healthy**2)) < 1e-9
    # Another tooth and severity: the library's run of that gear set.
    changed = dataclasses.replace(faulty, faults=(ToothFault("sun", 9, "crack", 0.5), faulty.faults[1]))
    library = simulate(changed, duration=201 * 2e-5, antialias=False).ring_acc_y[1:]
    values = run({"fault_1_tooth": 9, "fault_1_severity": 0.5})
    assert np.sqrt(np.mean((values - library) ** 2) / np.mean(library**2)) < 1e-9
    # Bad values fail the initialisation with fmi2Error, naming the FMU's parameters.
    with pytest.raises(FmuError, match="status 3") as refused:
        run({"fault_1_tooth": 40, "fault_2_extent": 1.5})
    assert "fault_1_tooth must be between 1 and the sun's 39 teeth, got 40" in str(refused.value)
    assert "fault_2_extent must be <= 1" in str(refused.value)


def test_faults_together_never_make_a_mesh_negative():
    # Sun tooth 1 and planet 1's tooth 1 are one pair when they meet (every lcm(Zs, Zp) = 351 cycles):
    # broken both, the pair is gone once.  Two broken neighbours on a ring leave no contact, not less.
    sun = PAPER.sun_planet
    for faults in (
        (ToothFault("sun", 1, "breakage"), ToothFault("planet", 1, "breakage", planet=1)),
        (ToothFault("ring", 1, "breakage"), ToothFault("ring", 2, "breakage")),
        (ToothFault("sun", 1, "breakage"), ToothFault("sun", 2, "crack", 0.5)),
    ):
        schedule = MeshSchedule.from_gearset(dataclasses.replace(PAPER, faults=faults))
        assert schedule.state_stiffness.min() >= 0.0, faults
    both = MeshSchedule.from_gearset(dataclasses.replace(
        PAPER, faults=(ToothFault("sun", 1, "breakage"), ToothFault("planet", 1, "breakage", planet=1))))
    # At phi = 0 both teeth enter planet 1's sun mesh together: two pairs in contact, one of them broken.
    assert both.stiffness(np.array([0.1]))[0, 0] == pytest.approx(sun.stiffness_max - sun.stiffness_min)
    assert both.stiffness(np.array([0.9]))[0, 0] == 0.0  # that pair alone: no contact


def test_faults_that_the_engine_cannot_hold_or_that_repeat_a_tooth_are_refused():
    with pytest.raises(ConfigError) as error:
        GearSet(faults=(ToothFault("sun", 1, "crack", 0.2), ToothFault("ring", 1, "crack", 0.2),
                        ToothFault("planet", 1, "crack", 0.2, planet=1)))
    assert "the faults repeat only after 10881 mesh cycles" in str(error.value)
    assert "put the faults on fewer gears" in str(error.value)
    with pytest.raises(ConfigError, match=r"fault\[2\] damages the same tooth as fault\[1\]"):
        GearSet(faults=(ToothFault("sun", 1, "crack", 0.5), ToothFault("sun", 1, "breakage")))


def test_a_long_fault_period_keeps_fewer_speeds_in_memory():
    from planetfmu.dynamics.engine import Engine

    healthy, ring = Engine(PAPER), Engine(dataclasses.replace(PAPER, faults=(ToothFault("ring", 1, "crack", 0.3),)))
    assert healthy._cache_size == 16
    # 1116 segments of 40x40 complex maps: 28.6 MB a speed, 9 of them within the 256 MiB budget.
    assert ring._cache_size == 9
    dyn = ring.dynamics(PAPER.operation.input_speed)
    big = [value.nbytes for value in vars(dyn).values() if isinstance(value, np.ndarray)]
    assert sum(big) < 20e6  # per-segment copies of the eigenvectors, transfers and outputs are not kept


@pytest.mark.parametrize("master", ["libcosim", "fmi3"])
def test_faults_and_errors_reach_every_master(tmp_path, master):
    # The build's gear set (faults, position and displacement errors) travels in the FMUs' resources to any master.
    pytest.importorskip("libcosimpy" if master == "libcosim" else "pythonfmu3")
    from planetfmu.runs.record import Record

    # Mild enough that every mesh stays loaded (0.2 deg with a 0.3 crack unloads one: refused with run-outs).
    errors = Errors(planet_position=(0.0, math.radians(0.05), 0.0, 0.0), sun_eccentricity=3e-6,
                    carrier_eccentricity=2e-6, ring_planet_transmission_error=(1e-6,) * 4)
    gearset = dataclasses.replace(PAPER, faults=(ToothFault("sun", 3, "crack", 0.2),), errors=errors)
    options = dict(duration=0.006, antialias=False)
    if master == "fmi3":
        from planetfmu.masters.fmi3_master import iter_run

        record = Record.concatenate(list(iter_run(gearset, fmu_dir=tmp_path, **options)))
    else:
        from planetfmu.masters import cosimulate

        record = cosimulate(gearset, master="libcosim", fmu_dir=tmp_path, **options)
    library = simulate(gearset, **options)
    n = min(record.signal.size, library.signal.size)
    error = np.sqrt(np.mean((record.signal[:n] - library.signal[:n]) ** 2) / np.mean(library.signal[:n] ** 2))
    assert n > 250 and error < 1e-9, (n, error)
