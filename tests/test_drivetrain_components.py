"""The drivetrain components (planetfmu.drivetrain) against closed forms and scipy, their FMUs, and OSP-IS ports.

docs/drivetrain.md has the models, the exact integration and the 1 ms coupling's stability reasoning.
"""

from __future__ import annotations

import math
import subprocess
import sys

import numpy as np
import pytest
from scipy.integrate import solve_ivp
from scipy.optimize import curve_fit

from planetfmu.drivetrain import (
    PAPER_CARRIER_SPEED, PAPER_CARRIER_TORQUE, PAPER_RATIO, TORQUE_LAWS, Load, Motor, RigidGearbox, Shaft,
    jacobi_drivetrain,
)
from planetfmu.drivetrain.load import PAPER_SUN_SPEED
from planetfmu.errors import ConfigError, FmuError, InputError


# -- shaft + load: free oscillation ---------------------------------------------------------------------------
def _free_oscillation(step, stiffness=2.0e4, damping=20.0, inertia=2.0, duration=0.25):
    """Load speeds of a shaft (flange a held still) and a load started with a twist, Jacobi-coupled at ``step``."""
    shaft, load = Shaft(stiffness, damping, initial_twist=1e-3), Load(inertia, TORQUE_LAWS["constant"], 0.0)
    torque, speed, speeds = shaft.outputs(0.0, 0.0).torque, 0.0, [0.0]
    for _ in range(int(round(duration / step))):
        torque, speed = shaft.step(step, 0.0, speed).torque, load.step(step, torque).speed
        speeds.append(speed)
    return np.arange(len(speeds)) * step, np.array(speeds)


def _fit_mode(t, x):
    """(omega_n, zeta) of x = A exp(-zeta w t) sin(w sqrt(1 - zeta^2) t + phi), least squares."""
    model = lambda t, a, wn, zeta, phi: a * np.exp(-zeta * wn * t) * np.sin(wn * np.sqrt(1 - zeta**2) * t + phi)  # noqa: E731
    guess = (np.abs(x).max(), 100.0, 0.05, 0.0)
    (a, wn, zeta, phi), _ = curve_fit(model, t, x, p0=guess, maxfev=20000)
    return wn, zeta


def test_shaft_and_load_oscillate_at_sqrt_k_over_j_and_converge_as_the_step_shrinks():
    # Single-degree-of-freedom torsional oscillator (e.g. Rao, Mechanical Vibrations, 6th ed., sec. 2.6):
    # J_L theta'' + d theta' + k theta = 0 has omega_n = sqrt(k/J_L), zeta = d/(2 sqrt(k J_L)).
    k, d, J = 2.0e4, 20.0, 2.0
    omega_n, zeta = math.sqrt(k / J), d / (2 * math.sqrt(k * J))
    errors = []
    for step in (1e-4, 5e-5, 2.5e-5):
        t, x = _free_oscillation(step, k, d, J)
        wn, z = _fit_mode(t[1:], x[1:])
        errors.append((wn / omega_n - 1, z / zeta - 1))
        # the one-step delays of the Jacobi coupling act as a negative damping of about k*h (docs/drivetrain.md)
        assert z / zeta - 1 == pytest.approx(-k * step / d, rel=0.02)
    assert abs(errors[-1][0]) < 3e-4 and abs(errors[-1][1]) < 0.03  # at h = 25 us
    for coarse, fine in zip(errors, errors[1:]):  # first order: halving the step halves both errors
        assert coarse[0] / fine[0] == pytest.approx(2.0, rel=0.05)
        assert coarse[1] / fine[1] == pytest.approx(2.0, rel=0.05)


# -- motor: PI step response and saturation ---------------------------------------------------------------------
def test_unsaturated_pi_step_response_is_the_closed_form_of_j_s2_kp_s_ki():
    # Closed loop W/W_cmd = (kp s + ki)/(J s^2 + kp s + ki) (Astrom & Murray, Feedback Systems, 2nd ed., ch. 11):
    # with sigma = kp/(2J), omega_d = sqrt(ki/J - sigma^2), a unit step gives
    # w(t) = 1 - exp(-sigma t) (cos omega_d t - sigma/omega_d sin omega_d t).
    J, kp, ki, command = 0.2, 2.0, 40.0, 1.0  # underdamped, zeta = 0.354; |u| <= kp * 1 N m, far below the limit
    motor = Motor(J, kp, ki, torque_limit=300.0)
    sigma = kp / (2 * J)
    omega_d = math.sqrt(ki / J - sigma**2)
    for k in range(1, 1001):
        out = motor.step(1e-3, command, 0.0)
        t = k * 1e-3
        expected = command * (1 - math.exp(-sigma * t) * (math.cos(omega_d * t) - sigma / omega_d * math.sin(omega_d * t)))
        assert out.speed == pytest.approx(expected, rel=1e-11, abs=1e-13)
        assert not out.saturated


def test_at_the_limit_the_motor_accelerates_constantly_and_leaves_the_limit_at_the_closed_form_instant():
    # Newton: J dw/dt = T_max - T_L while saturated; with the conditioned integrator (Hanus et al. 1987) the
    # limit ends when the unsaturated law would turn inward, ki e = kp a (docs/drivetrain.md, 'Motor').
    J, kp, ki, limit, load, command = 0.2, 8.0, 40.0, 300.0, 100.0, 228.0
    a = (limit - load) / J
    leave = (command - kp * a / ki) / a  # e(t) = command - a t
    motor = Motor(J, kp, ki, limit)
    h = 1e-3
    for k in range(1, int(leave / h)):
        out = motor.step(h, command, load)
        assert out.torque == limit and out.saturated
        assert out.speed == pytest.approx(a * k * h, rel=1e-12)
        assert out.angle == pytest.approx(0.5 * a * (k * h) ** 2, rel=1e-12)
    for _ in range(3):
        out = motor.step(h, command, load)
    assert not out.saturated and out.torque < limit


def test_motor_steps_are_exact_however_the_interval_is_split():
    # Exact integration: the state after 0.8 s (saturated, leaving the limit, unsaturated, a load step that
    # saturates it again) does not depend on the step lengths.
    def run(steps):
        motor = Motor()
        for h in steps:
            t = motor.time
            out = motor.step(h, PAPER_SUN_SPEED, 150.0 if t < 0.4 - 1e-12 else 600.0)
        return out
    one = run([0.4, 0.4])
    many = run([1e-3] * 800)
    uneven = run([0.0137] * 29 + [0.4 - 0.0137 * 29] + [0.1, 0.3])
    for other in (many, uneven):
        assert other.speed == pytest.approx(one.speed, rel=1e-10)
        assert other.angle == pytest.approx(one.angle, rel=1e-10)
        assert other.torque == pytest.approx(one.torque, rel=1e-9, abs=1e-9)


def test_unsaturated_motor_matches_solve_ivp():
    J, kp, ki = 0.2, 8.0, 40.0
    motor = Motor(J, kp, ki, torque_limit=1e6, initial_speed=10.0)
    command, load = 12.0, 5.0

    def rhs(t, x):
        w, z, _ = x
        return [(kp * (command - w) + ki * z - load) / J, command - w, w]

    reference = solve_ivp(rhs, (0, 0.7), [10.0, 0.0, 0.0], rtol=1e-12, atol=1e-12, method="DOP853")
    out = motor.step(0.7, command, load)
    assert out.speed == pytest.approx(reference.y[0, -1], rel=1e-9)
    assert out.angle == pytest.approx(reference.y[2, -1], rel=1e-9)


# -- load: laws ---------------------------------------------------------------------------------------------------
def test_fan_law_reaches_sqrt_t_over_c_along_the_tanh_closed_form():
    # J dw/dt = T - c w^2 from rest: w = w_inf tanh(sqrt(T c) t / J), w_inf = sqrt(T/c) (separation of variables).
    load = Load()  # the fan law taking the paper's carrier torque at the paper's carrier speed
    J, c, T = load.inertia, load.fan_coefficient, PAPER_CARRIER_TORQUE
    w_inf, rate = math.sqrt(T / c), math.sqrt(T * c) / J
    assert w_inf == pytest.approx(PAPER_CARRIER_SPEED, rel=1e-14)
    for k in range(1, 2001):
        out = load.step(1e-3, T)
        t = k * 1e-3
        assert out.speed == pytest.approx(w_inf * math.tanh(rate * t), rel=1e-12)
        assert out.angle == pytest.approx(J / c * math.log(math.cosh(rate * t)), rel=1e-11)
    for _ in range(200):
        out = load.step(0.1, T)
    assert out.speed == pytest.approx(w_inf, rel=1e-14)
    assert out.load_torque == pytest.approx(T, rel=1e-13)


@pytest.mark.parametrize("case", ["fan_above", "fan_reversal", "fan_coast", "constant", "table_split"])
def test_load_step_matches_solve_ivp(case):
    # Every law's step against a tight-tolerance numerical integration of J dw/dt = T - T_load(w, t).
    fan = Load(torque_law=TORQUE_LAWS["fan"], fan_coefficient=0.2)
    settings = {
        "fan_above": (fan, 90.0, 400.0, 0.6),
        "fan_reversal": (Load(torque_law=TORQUE_LAWS["fan"], fan_coefficient=0.2, initial_speed=20.0), 0.0, -300.0, 0.6),
        "fan_coast": (fan, 50.0, 0.0, 0.6),
        "constant": (Load(torque_law=TORQUE_LAWS["constant"], constant_torque=120.0), 3.0, 80.0, 0.6),
        "table_split": (Load(torque_law=TORQUE_LAWS["table"], table_times=(0.0, 0.13, 0.41, 0.5),
                             table_torques=(10.0, 200.0, -50.0, 70.0)), 3.0, 80.0, 0.6),
    }
    load, w0, drive, duration = settings[case]
    if case == "fan_above" or case == "fan_coast":
        load = Load(torque_law=TORQUE_LAWS["fan"], fan_coefficient=0.2, initial_speed=w0)
    w_start = load.outputs().speed

    def rhs(t, x):
        return [(drive - load.resisting_torque(x[0], t)) / load.inertia, x[0]]

    breaks = [0.0] + [t for t in load.table_times if 0 < t < duration and case == "table_split"] + [duration]
    x = [w_start, 0.0]
    for left, right in zip(breaks, breaks[1:]):
        x = solve_ivp(rhs, (left, right), x, rtol=1e-12, atol=1e-12, method="DOP853").y[:, -1]
    out = load.step(duration, drive)
    assert out.speed == pytest.approx(x[0], rel=1e-9, abs=1e-9)
    assert out.angle == pytest.approx(x[1], rel=1e-9, abs=1e-9)


def test_shaft_twist_and_torque_are_exact_for_held_speeds():
    shaft = Shaft(1e4, 50.0, initial_twist=0.01)
    out = shaft.step(0.3, 5.0, 4.5)
    assert out.twist == pytest.approx(0.01 + 0.3 * 0.5, rel=1e-15)
    assert out.torque == pytest.approx(1e4 * out.twist + 50.0 * 0.5, rel=1e-15)


# -- validation -----------------------------------------------------------------------------------------------------
def test_bad_parameters_are_listed_in_one_error_each_named_with_its_rule():
    with pytest.raises(ConfigError) as caught:
        Motor(rotor_inertia=-1.0, speed_gain=-2.0, integral_gain=float("nan"), torque_limit=0.0)
    assert len(caught.value.problems) == 4
    text = str(caught.value)
    for part in ("rotor_inertia must be > 0", "speed_gain must be >= 0", "integral_gain must be a finite number",
                 "torque_limit must be > 0"):
        assert part in text
    with pytest.raises(ConfigError) as caught:
        Load(inertia=0.0, torque_law=5, fan_coefficient=-1.0, table_times=(0.0, 2.0, 1.0), table_torques=(1.0, 2.0, 3.0))
    assert [p.field for p in caught.value.problems] == ["inertia", "fan_coefficient", "torque_law", "table_time_3"]
    with pytest.raises(ConfigError, match="stiffness must be >= 0.*damping must be a finite"):
        Shaft(stiffness=-1.0, damping=float("inf"))


def test_refused_steps_change_nothing():
    motor = Motor()
    motor.step(1e-3, 100.0, 0.0)
    before = motor.get_state()
    for bad in (dict(step_size=0.0, speed_command=1.0, load_torque=0.0),
                dict(step_size=1e-3, speed_command=float("nan"), load_torque=0.0),
                dict(step_size=1e-3, speed_command=1.0, load_torque=0.0, at=0.5)):
        with pytest.raises(InputError):
            motor.step(**bad)
        assert motor.get_state() == before


# -- the 1 ms Jacobi drivetrain ---------------------------------------------------------------------------------------
def test_the_1ms_jacobi_drivetrain_runs_up_and_settles_on_the_papers_operating_point():
    record = jacobi_drivetrain(4.0, 1e-3)
    error = np.abs(record.motor_speed / PAPER_SUN_SPEED - 1)
    settled = record.time[np.nonzero(error > 0.01)[0][-1] + 1]
    assert settled < 1.5  # s to within 1 % of the paper's speed from rest (0.83 s measured)
    assert error[-1] < 1e-6
    assert record.load_speed[-1] == pytest.approx(PAPER_CARRIER_SPEED, rel=1e-6)
    assert record.shaft_torque[-1] == pytest.approx(PAPER_CARRIER_TORQUE, rel=1e-6)
    assert record.shaft_torque[-1] / record.sun_torque[-1] == pytest.approx(1 / PAPER_RATIO, rel=1e-9)
    assert record.sun_torque[-1] == pytest.approx(150.0, rel=1e-6)
    tail = record.shaft_torque[record.time >= 3.0]
    assert np.ptp(tail) < 1e-3  # no sustained oscillation


def test_the_jacobi_drivetrain_takes_a_mesh_ripple_and_has_a_step_margin():
    # A 5 N m ripple at the paper's mesh frequency (999.99 Hz) seen at 1 kHz communication is a 0.01 Hz beat:
    # it stays bounded; the coupling is stable up to about 2.7 ms (docs/drivetrain.md) and unstable at 3.5 ms.
    record = jacobi_drivetrain(3.0, 1e-3, gearbox=RigidGearbox(ripple_amplitude=5.0, ripple_frequency=999.99))
    assert np.abs(record.motor_speed[-500:] / PAPER_SUN_SPEED - 1).max() < 1e-3
    stable = jacobi_drivetrain(6.0, 2.5e-3)
    assert np.ptp(stable.shaft_torque[stable.time >= 5.0]) < 1e-2
    unstable = jacobi_drivetrain(6.0, 3.5e-3)
    assert not np.ptp(unstable.shaft_torque[unstable.time >= 5.0]) < 1.0


# -- FMUs ---------------------------------------------------------------------------------------------------------------
@pytest.fixture(scope="module")
def drivetrain_fmus(tmp_path_factory):
    from planetfmu.fmi.build_drivetrain import build_drivetrain_fmus

    out = tmp_path_factory.mktemp("drivetrain_fmus")
    built = build_drivetrain_fmus(out)
    return {name: path for name, (path, _) in built.items()}


def _instance(path, name="x"):
    from planetfmu.masters.fmu_instance import FmuInstance

    return FmuInstance(path, name)


@pytest.mark.parametrize("name", ["Motor", "Shaft", "Load"])
def test_the_fmus_validate_and_declare_units(drivetrain_fmus, name):
    from fmpy import read_model_description
    from fmpy.validation import validate_fmu

    assert validate_fmu(str(drivetrain_fmus[name])) == []
    description = read_model_description(str(drivetrain_fmus[name]))
    assert all(v.unit for v in description.modelVariables if v.type == "Real")
    assert float(description.defaultExperiment.stepSize) == 1e-3


_RUNS = {
    # name: (parameters and inputs at initialisation, inputs per step, library component, library step)
    "Motor": ({"torque_limit": 250.0, "speed_command": 200.0, "load_torque": 20.0},
              lambda k: {"speed_command": 200.0, "load_torque": 20.0 + 0.1 * k},
              lambda: Motor(torque_limit=250.0),
              lambda c, h, k: c.step(h, 200.0, 20.0 + 0.1 * k), ("speed", "angle", "torque")),
    "Shaft": ({"stiffness": 1e4, "speed_a": 3.0, "speed_b": 1.0},
              lambda k: {"speed_a": 3.0 + 0.01 * k, "speed_b": 1.0},
              lambda: Shaft(stiffness=1e4),
              lambda c, h, k: c.step(h, 3.0 + 0.01 * k, 1.0), ("torque",)),
    "Load": ({"torque_law": 1, "table_time_2": 0.0105, "shaft_torque": 400.0},
             lambda k: {"shaft_torque": 400.0 - k, "external_torque": 10.0},
             lambda: Load(torque_law=1, table_times=(0.0, 0.0105, 4.0, 6.0)),
             lambda c, h, k: c.step(h, 400.0 - k, 10.0), ("speed", "angle", "load_torque")),
}


@pytest.mark.parametrize("name", ["Motor", "Shaft", "Load"])
def test_fmu_steps_are_the_library_steps(drivetrain_fmus, name):
    initial, inputs, component, library_step, outputs = _RUNS[name]
    fmu = _instance(drivetrain_fmus[name])
    try:
        fmu.initialise(initial)
        library = component()
        refs = fmu.refs(list(outputs))
        h = 1e-3
        saved = None
        for k in range(40):
            fmu.set(inputs(k))
            fmu.call(fmu.fmu.doStep, k * h, h)
            expected = library_step(library, h, k)
            got = fmu.call(fmu.fmu.getReal, refs)
            assert got == [getattr(expected, o) for o in outputs]  # bit for bit
            if k == 19:
                saved, library_saved = fmu.call(fmu.fmu.getFMUstate), library.get_state()
        # restoring a saved state repeats the same steps
        fmu.call(fmu.fmu.setFMUstate, saved)
        library.set_state(library_saved)
        for k in range(20, 25):
            fmu.set(inputs(k))
            fmu.call(fmu.fmu.doStep, k * h, h)
            expected = library_step(library, h, k)
            assert fmu.call(fmu.fmu.getReal, refs) == [getattr(expected, o) for o in outputs]
    finally:
        fmu.close()


@pytest.mark.parametrize("name, bad, message", [
    ("Motor", {"rotor_inertia": -1.0, "torque_limit": 0.0}, "rotor_inertia must be > 0, got -1.0; torque_limit must be > 0"),
    ("Shaft", {"damping": -3.0}, "damping must be >= 0, got -3.0"),
    ("Load", {"torque_law": 7}, "torque_law must be 0 (constant), 1 (table) or 2 (fan), got 7"),
])
def test_a_bad_parameter_is_logged_and_fails_initialisation(drivetrain_fmus, name, bad, message):
    fmu = _instance(drivetrain_fmus[name])
    try:
        with pytest.raises(FmuError, match="status 3|fmi2ExitInitializationMode") as caught:
            fmu.initialise(bad)
        assert message in str(caught.value)
    finally:
        fmu.close()


def test_a_bad_input_discards_the_step_unchanged(drivetrain_fmus):
    fmu = _instance(drivetrain_fmus["Motor"])
    try:
        fmu.initialise({})
        refs = fmu.refs(["speed", "angle", "torque"])
        fmu.call(fmu.fmu.doStep, 0.0, 1e-3)
        before = fmu.call(fmu.fmu.getReal, refs)
        fmu.set({"load_torque": float("nan")})
        with pytest.raises(FmuError, match="load_torque must be a finite number"):
            fmu.call(fmu.fmu.doStep, 1e-3, 1e-3)
        fmu.set({"load_torque": 0.0})
        with pytest.raises(FmuError, match="a step must start at the state's time"):
            fmu.call(fmu.fmu.doStep, 5e-3, 1e-3)
        assert fmu.call(fmu.fmu.getReal, refs) == before
        fmu.call(fmu.fmu.doStep, 1e-3, 1e-3)
    finally:
        fmu.close()


# -- OSP Interface Specification ----------------------------------------------------------------------------------------
def test_osp_descriptions_declare_the_ports_and_are_written_beside_the_fmus(drivetrain_fmus):
    from xml.etree import ElementTree as ET

    from planetfmu.fmi.osp import OSP_MD_NAMESPACE, PORTS

    ns = {"o": OSP_MD_NAMESPACE}
    for name, path in drivetrain_fmus.items():
        root = ET.parse(path.parent / f"{name}_OspModelDescription.xml").getroot()
        ports = root.findall("o:VariableGroups/o:AngularMechanicalPort", ns)
        assert [p.get("name") for p in ports] == [p.name for p in PORTS[name]]
        for element, port in zip(ports, PORTS[name]):
            kinds = [child.tag.split("}")[1] for child in element]
            assert kinds == ["Torque", "AngularVelocity"]  # libcosim pairs nested groups by position
            refs = [v.get("ref") for v in element.iter(f"{{{OSP_MD_NAMESPACE}}}Variable")]
            assert refs == [port.torque, port.speed]
        units = {u.get("name") for u in root.findall("o:UnitDefinitions/o:Unit", ns)}
        assert units == {"N.m", "rad/s"}


def test_the_gearbox_description_names_its_flanges_and_only_variables_it_has():
    from xml.etree import ElementTree as ET

    from planetfmu.fmi.osp import OSP_MD_NAMESPACE, model_ports, model_specs, osp_model_description

    specs = model_specs("PlanetaryGearbox")
    root = ET.fromstring(osp_model_description("PlanetaryGearbox", specs, model_ports("PlanetaryGearbox", specs)))
    q = lambda tag: f"{{{OSP_MD_NAMESPACE}}}{tag}"  # noqa: E731
    groups = root.find(q("VariableGroups"))
    assert [(g.tag.split("}")[1], g.get("name")) for g in groups] == [
        ("Generic", "planet_vibration"), ("Torque", "housing"),
        ("AngularMechanicalPort", "sun_flange"), ("AngularMechanicalPort", "carrier_flange")]
    refs = {g.get("name"): [v.get("ref") for v in g.iter(q("Variable"))] for g in groups}
    assert refs["sun_flange"] == ["sun_torque", "input_speed"]
    assert refs["carrier_flange"] == ["load_torque", "carrier_speed"]
    assert refs["housing"] == ["ring_torque"]
    assert refs["planet_vibration"] == ["carrier_angle", "v_1", "v_2", "v_3", "v_4"]  # Table 1: four planets
    without = [s for s in specs if s.name != "ring_torque"]
    with pytest.raises(InputError, match="no variable.*housing.ring_torque"):
        osp_model_description("PlanetaryGearbox", without, model_ports("PlanetaryGearbox", without))
    frames = model_specs("PlanetaryGearbox", frame_size=50)  # v_i[k]: no vibration group, the same flanges
    assert [p.name for p in model_ports("PlanetaryGearbox", frames)] == ["sun_flange", "carrier_flange", "housing"]


def test_group_connections_check_kinds_and_causality():
    from planetfmu.fmi.osp import Port, group_connections, model_specs

    specs = {name: model_specs(name) for name in ("Motor", "Shaft", "Load")}
    assert group_connections(("Shaft", "flange_b"), ("Load", "flange"), specs) == [
        (("Shaft", "torque"), ("Load", "shaft_torque")), (("Load", "speed"), ("Shaft", "speed_b"))]
    with pytest.raises(InputError, match="one output and one input"):
        group_connections(("Motor", "shaft_flange"), ("Load", "flange"), specs)
    torque_only = {"Motor": (Port("t", "Torque", torque="load_torque"),), "Load": (Port("w", "AngularVelocity", speed="speed"),)}
    with pytest.raises(InputError, match="cannot be connected"):
        group_connections(("Motor", "t"), ("Load", "w"), specs, torque_only)


_LIBCOSIM_RUN = r"""
import json, sys
from libcosimpy.CosimLogging import CosimLogLevel, log_output_level
from libcosimpy.CosimExecution import CosimExecution
from libcosimpy.CosimObserver import CosimObserver
log_output_level(CosimLogLevel.ERROR)
try:
    execution = CosimExecution.from_osp_config_file(sys.argv[1])
except AssertionError as error:
    print(json.dumps({"error": str(error)})); sys.exit(0)
observer = CosimObserver.create_last_value()
execution.add_observer(observer)
slaves = {i.name.decode(): i.index for i in execution.slave_infos()}
refs = {s: {v.name.decode(): v.reference for v in execution.slave_variables(i)} for s, i in slaves.items()}
assert execution.step(int(sys.argv[2]))
values = {s: dict(zip(names, observer.last_real_values(slaves[s], [refs[s][n] for n in names])))
          for s, names in json.loads(sys.argv[3]).items()}
print(json.dumps(values))
"""


def _libcosim(tmp_path, fmus, connections, steps=200):
    import json
    import shutil

    from planetfmu.fmi.osp import osp_group_structure

    for name in ("Motor", "Shaft", "Load"):
        for path in (fmus[name], fmus[name].parent / f"{name}_OspModelDescription.xml"):
            shutil.copy(path, tmp_path / path.name)
    structure = tmp_path / "OspSystemStructure.xml"
    structure.write_bytes(osp_group_structure({"motor": "Motor.fmu", "shaft": "Shaft.fmu", "load": "Load.fmu"},
                                              connections, 1e-3))
    # a child process: libcosim may end the process on errors in initialisation (docs/fmu.md)
    reals = json.dumps({"motor": ["speed", "load_torque"], "shaft": ["torque"], "load": ["speed", "shaft_torque"]})
    result = subprocess.run([sys.executable, "-c", _LIBCOSIM_RUN, str(structure), str(steps), reals],
                            capture_output=True, text=True, timeout=300, env={"OPENBLAS_NUM_THREADS": "1", **__import__("os").environ})
    assert result.returncode == 0, result.stderr[-2000:]
    return json.loads(result.stdout.strip().splitlines()[-1])


def test_libcosim_connects_and_runs_the_ports(drivetrain_fmus, tmp_path):
    values = _libcosim(tmp_path, drivetrain_fmus, [(("motor", "shaft_flange"), ("shaft", "flange_a")),
                                                    (("shaft", "flange_b"), ("load", "flange"))])
    # the same Jacobi loop in the library: motor -> shaft (flange a), shaft (flange b) <-> load
    motor, shaft, load = Motor(), Shaft(), Load()
    m, l_out = motor.outputs(PAPER_SUN_SPEED), load.outputs()
    s_out = shaft.outputs(m.speed, l_out.speed)
    for _ in range(200):
        inputs = (m.speed, s_out.torque, l_out.speed)
        m = motor.step(1e-3, PAPER_SUN_SPEED, inputs[1])
        s_out = shaft.step(1e-3, inputs[0], inputs[2])
        l_out = load.step(1e-3, inputs[1])
    assert values["motor"]["speed"] == pytest.approx(m.speed, rel=1e-12)
    assert values["load"]["speed"] == pytest.approx(l_out.speed, rel=1e-12)
    assert values["shaft"]["torque"] == pytest.approx(s_out.torque, rel=1e-12)
    assert values["load"]["shaft_torque"] == pytest.approx(values["shaft"]["torque"], rel=1e-3)  # one step apart


def test_libcosim_refuses_a_connection_of_two_outputs(drivetrain_fmus, tmp_path):
    values = _libcosim(tmp_path, drivetrain_fmus, [(("motor", "shaft_flange"), ("load", "flange"))], steps=1)
    assert "error" in values
    assert "Only variables with causality 'output'" in values["error"]
