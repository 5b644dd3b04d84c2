"""What the FMUs declare in modelDescription.xml is true: units, bounds, start values, experiment, capabilities.

The declarations are data in planetfmu.fmi.variables; the build writes them
into the FMU.  These tests read them back as any FMI host does (fmpy) and
hold them against the library: every Real has a unit with the right SI base
units, every bound is one the library's validation enforces (and the FMU
refuses a value beyond it), every start value lies within its bounds, the
outputs are computed at initialisation, and the capabilities hold for every
parameter value.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

fmpy = pytest.importorskip("fmpy")
from fmpy import read_model_description  # noqa: E402

from planetfmu.config import GearSet, Operation, ToothFault  # noqa: E402
from planetfmu.dynamics.kinematics import kinematics  # noqa: E402
from planetfmu.dynamics.flanges import sun_side_torque  # noqa: E402
from planetfmu.errors import ConfigError, FmuError, InputError  # noqa: E402
from planetfmu.fmi.build import build_fmus  # noqa: E402
from planetfmu.fmi.variables import (  # noqa: E402
    gearbox_variables,
    gearset_from_parameters,
    sensor_from_parameters,
    sensor_variables,
)
from planetfmu.masters.fmu_instance import FmuInstance  # noqa: E402
from planetfmu.runs.stream import GearboxStream  # noqa: E402
from planetfmu.signals.sensor import transducer_sample  # noqa: E402

GEARSET = GearSet()
SPECS = {"PlanetaryGearbox": gearbox_variables(GEARSET), "RingSensor": sensor_variables(GEARSET)}

# SI base-unit exponents (kg, m, s, rad), written out here independently of
# the library's table: N = kg*m/s^2, N/m = kg/s^2, N.m = kg*m^2/s^2, Hz = 1/s.
EXPECTED_UNITS = {
    "1": {},
    "kg": {"kg": 1},
    "m": {"m": 1},
    "s": {"s": 1},
    "1/s": {"s": -1},
    "Hz": {"s": -1},
    "1/m": {"m": -1},
    "rad": {"rad": 1},
    "rad/s": {"rad": 1, "s": -1},
    "N": {"kg": 1, "m": 1, "s": -2},
    "N/m": {"kg": 1, "s": -2},
    "N.m": {"kg": 1, "m": 2, "s": -2},
    "m/s2": {"m": 1, "s": -2},
}
# The unit of every variable, by what it is.
EXPECTED_UNIT_OF = {
    "module": "m", "pressure_angle": "rad", "input_speed": "rad/s", "input_torque": "N.m",
    "load_torque": "N.m", "sun_torque": "N.m", "ring_torque": "N.m",
    "carrier_angle": "rad", "carrier_speed": "rad/s", "mesh_frequency": "Hz", "ring_acc_x": "m/s2",
    "ring_acc_y": "m/s2", "ring_acc_fixed_x": "m/s2", "ring_acc_fixed_y": "m/s2", "damping_mass_coefficient": "1/s",
    "damping_stiffness_coefficient": "s",
    "ring_radius": "m", "carrier_radius": "m", "sensor_angle": "rad", "hann_alpha": "1", "hann_beta": "1",
    "signal": "m/s2",
}
for _body in ("sun", "planet", "ring", "carrier"):
    EXPECTED_UNIT_OF.update({f"{_body}_mass": "kg", f"{_body}_equivalent_mass": "kg",
                             f"{_body}_bearing_stiffness": "N/m", f"{_body}_torsional_stiffness": "N/m"})
for _mesh in ("sun_planet", "ring_planet"):
    EXPECTED_UNIT_OF.update({f"mesh_{_mesh}_stiffness_max": "N/m", f"mesh_{_mesh}_stiffness_min": "N/m",
                             f"mesh_{_mesh}_contact_ratio": "1"})
for _member in ("sun", "carrier"):
    EXPECTED_UNIT_OF.update({f"errors_{_member}_eccentricity": "m", f"errors_{_member}_eccentricity_angle": "rad"})
for _i in range(1, 5):
    EXPECTED_UNIT_OF.update({f"errors_sun_planet_transmission_error_{_i}": "m",
                             f"errors_ring_planet_transmission_error_{_i}": "m"})
    EXPECTED_UNIT_OF.update({f"v_{_i}": "m/s2", f"sun_mesh_force_{_i}": "N", f"ring_mesh_force_{_i}": "N",
                             f"mf_{_i}": "1/m"})


@pytest.fixture(scope="module")
def fmus(tmp_path_factory):
    folder = tmp_path_factory.mktemp("fmus")
    built = build_fmus(GEARSET, folder)
    return {"PlanetaryGearbox": built.gearbox, "RingSensor": built.sensor}


@pytest.fixture(scope="module")
def descriptions(fmus):
    return {name: read_model_description(str(path)) for name, path in fmus.items()}


@pytest.mark.parametrize("name", sorted(SPECS))
def test_every_real_has_a_unit_with_the_right_base_units(descriptions, name):
    md = descriptions[name]
    definitions = {unit.name: unit for unit in md.unitDefinitions}
    reals = [v for v in md.modelVariables if v.type == "Real"]
    assert {v.name: v.unit for v in reals} == {v.name: EXPECTED_UNIT_OF[v.name] for v in reals}
    assert {v.unit for v in reals} == set(definitions)  # every unit used is defined, none unused
    for unit in definitions.values():
        base = unit.baseUnit
        exponents = {key: getattr(base, key) for key in ("kg", "m", "s", "A", "K", "mol", "cd", "rad") if getattr(base, key)}
        assert exponents == EXPECTED_UNITS[unit.name], unit.name
        assert (base.factor, base.offset) == (1.0, 0.0), unit.name  # all SI
    # FMI 2.0 gives Integer and Boolean no unit.
    assert all(v.unit is None for v in md.modelVariables if v.type != "Real")


def test_display_units_are_the_configs(descriptions):
    md = descriptions["PlanetaryGearbox"]
    units = {unit.name: unit for unit in md.unitDefinitions}
    assert [(d.name, d.factor) for d in units["rad"].displayUnits] == [("deg", 180 / math.pi)]
    assert [(d.name, d.factor) for d in units["rad/s"].displayUnits] == [("rpm", 60 / (2 * math.pi))]
    variables = {v.name: v for v in md.modelVariables}
    assert variables["pressure_angle"].displayUnit == "deg" and variables["input_speed"].displayUnit == "rpm"


@pytest.mark.parametrize("name", sorted(SPECS))
def test_bounds_are_the_specs_and_every_start_lies_within(descriptions, name):
    specs = {spec.name: spec for spec in SPECS[name]}
    bounded = 0
    for variable in descriptions[name].modelVariables:
        spec = specs[variable.name]
        number = float if spec.type == "Real" else int
        declared = (None if variable.min is None else number(variable.min), None if variable.max is None else number(variable.max))
        assert declared == (spec.min, spec.max), variable.name
        if variable.start is None:
            continue
        start = number(variable.start) if spec.type != "Boolean" else variable.start
        if spec.min is not None:
            bounded += 1
            assert start > spec.min if spec.min_exclusive else start >= spec.min, variable.name
        if spec.max is not None:
            assert start < spec.max if spec.max_exclusive else start <= spec.max, variable.name
    assert bounded >= (29 if name == "PlanetaryGearbox" else 6)


@pytest.mark.parametrize("name", sorted(SPECS))
def test_start_values_are_the_configs_exactly(descriptions, name):
    # pythonfmu writes 16 significant digits; the build writes every Real start
    # so that it reads back to the very double the library uses.
    specs = {spec.name: spec for spec in SPECS[name]}
    for variable in descriptions[name].modelVariables:
        spec = specs[variable.name]
        if spec.type == "Real" and variable.start is not None:
            assert float(variable.start) == spec.start, variable.name


def _outside(spec):
    """(value, reason) pairs just beyond each declared bound, and at an excluded bound."""
    cases = []
    step = 1 if spec.type == "Integer" else 1e-6 * max(1.0, abs(spec.min or 0.0), abs(spec.max or 0.0))
    if spec.min is not None:
        cases.append((spec.min - step, "below min"))
        if spec.min_exclusive:
            cases.append((spec.min, "at the excluded min"))
    if spec.max is not None:
        cases.append((spec.max + step, "above max"))
        if spec.max_exclusive:
            cases.append((spec.max, "at the excluded max"))
    return cases


def _library_refuses(fmu, spec, value):
    """The library's error for ``spec`` = ``value`` (others at their start), or None if it accepts."""
    specs = SPECS[fmu]
    values = {s.name: s.start for s in specs if s.causality == "parameter"}
    try:
        if spec.causality == "input" and fmu == "RingSensor":
            inputs = {"carrier_angle": 0.3, "v_1": 1.0, "v_2": 1.0, "v_3": 1.0, "v_4": 1.0, spec.name: value}
            signal, mf = transducer_sample(inputs["carrier_angle"], [inputs[f"v_{i}"] for i in range(1, 5)], GEARSET.sensor)
            assert np.all(np.isfinite([signal, *mf]))
        elif spec.name == "load_torque":
            GearboxStream(GEARSET, input_torque=sun_side_torque(GEARSET, 0.0, value))
        elif spec.causality == "input":
            GearboxStream(GEARSET, **{spec.name: value})
        elif fmu == "RingSensor":
            sensor_from_parameters({**values, spec.name: value})
        else:
            gearset_from_parameters({**values, spec.name: value}, GEARSET)
    except (ConfigError, InputError) as error:
        return str(error)
    return None


BOUNDED = [(fmu, spec) for fmu, specs in SPECS.items() for spec in specs
           if spec.causality in ("parameter", "input") and (spec.min is not None or spec.max is not None)]


@pytest.mark.parametrize("fmu, spec", BOUNDED, ids=[f"{fmu}.{spec.name}" for fmu, spec in BOUNDED])
def test_the_library_refuses_what_the_bounds_exclude_and_accepts_their_inclusive_ends(fmu, spec):
    for value, reason in _outside(spec):
        message = _library_refuses(fmu, spec, value)
        assert message is not None, f"{spec.name} = {value!r} ({reason}) is accepted"
        assert spec.name in message and "must" in message, message
    for bound, excluded in ((spec.min, spec.min_exclusive), (spec.max, spec.max_exclusive)):
        if bound is not None and not excluded and spec.type == "Real":
            assert _library_refuses(fmu, spec, bound) is None, f"{spec.name} = {bound!r}"


UNBOUNDED = [(fmu, spec) for fmu, specs in SPECS.items() for spec in specs
             if spec.causality in ("parameter", "input") and spec.type == "Real" and spec.min is None and spec.max is None]


@pytest.mark.parametrize("fmu, spec", UNBOUNDED, ids=[f"{fmu}.{spec.name}" for fmu, spec in UNBOUNDED])
def test_no_bound_is_missing(fmu, spec):
    # A variable declared without bounds takes any finite value, also a negative one.
    assert _library_refuses(fmu, spec, -0.25) is None
    assert _library_refuses(fmu, spec, 1e3) is None


def _initialise(path, name, values, start_time=0.0):
    instance = FmuInstance(path, name)
    try:
        instance.call(instance.fmu.setupExperiment, None, start_time)
        instance.call(instance.fmu.enterInitializationMode)
        instance.set(values)
        instance.call(instance.fmu.exitInitializationMode)
    except BaseException:
        instance.close()
        raise
    return instance


@pytest.mark.parametrize("fmu, spec", BOUNDED, ids=[f"{fmu}.{spec.name}" for fmu, spec in BOUNDED])
def test_the_fmu_refuses_at_init_what_the_bounds_exclude(fmus, fmu, spec):
    for value, reason in _outside(spec):
        with pytest.raises(FmuError, match=rf"ExitInitializationMode failed with status 3.*{spec.name}.* must") as caught:
            _initialise(fmus[fmu], "bounds", {spec.name: value})
        assert reason and caught.value is not None


def test_default_experiment_is_the_papers_run(descriptions):
    f_carrier = kinematics(GEARSET).carrier_frequency_hz
    for md in descriptions.values():
        experiment = md.defaultExperiment
        assert float(experiment.startTime) == 0.0
        assert float(experiment.stopTime) == 16 / f_carrier == pytest.approx(1.488, abs=1e-3)
        assert float(experiment.stepSize) == 2e-5


def test_default_experiment_follows_the_config(tmp_path):
    slow = dataclasses.replace(GEARSET, operation=Operation(input_speed=GEARSET.operation.input_speed / 2))
    md = read_model_description(str(build_fmus(slow, tmp_path).gearbox))
    assert float(md.defaultExperiment.stopTime) == 16 / kinematics(slow).carrier_frequency_hz


@pytest.mark.parametrize("name", sorted(SPECS))
def test_outputs_are_calculated_initial_unknowns(descriptions, name):
    md = descriptions[name]
    outputs = [v for v in md.modelVariables if v.causality == "output"]
    assert all(v.initial == "calculated" and v.start is None for v in outputs)
    assert [u.variable.name for u in md.initialUnknowns] == [v.name for v in outputs]
    assert [u.variable.name for u in md.outputs] == [v.name for v in outputs]


@pytest.mark.parametrize("antialias", [False, True])
def test_gearbox_outputs_after_init_are_what_initialisation_computes(fmus, descriptions, antialias):
    # Not the build's values: the parameters and inputs set in initialisation.
    values = {"antialias": antialias, "input_torque": 275.0, "input_speed": 180.0, "sun_mass": 2.0}
    instance = _initialise(fmus["PlanetaryGearbox"], "init", values)
    try:
        names = [v.name for v in descriptions["PlanetaryGearbox"].modelVariables if v.causality == "output" and v.type == "Real"]
        got = dict(zip(names, instance.fmu.getReal(instance.refs(names))))
        delay = instance.fmu.getInteger(instance.refs(["acquisition_delay_steps"]))[0]
    finally:
        instance.close()
    parameters = {spec.name: spec.start for spec in SPECS["PlanetaryGearbox"] if spec.causality == "parameter"}
    gearset = gearset_from_parameters({**parameters, "sun_mass": 2.0}, GEARSET)
    stream = GearboxStream(gearset, antialias=antialias, input_speed=180.0, input_torque=275.0)
    out = stream.outputs()
    expected = [out.carrier_angle, out.carrier_speed, 93 * out.carrier_speed / (2 * math.pi), out.sun_torque,
                out.ring_torque] + out.values.tolist()
    expected += out.fixed.tolist()  # ring_acc_fixed_x, _y, declared last
    assert list(got.values()) == expected
    assert delay == stream.delay_steps == (17 if antialias else 0)
    assert got["ring_mesh_force_1"] != 0.0 and got["carrier_speed"] > 0


def test_sensor_outputs_after_init_are_what_initialisation_computes(fmus):
    inputs = {"carrier_angle": 0.7, "v_1": 1.0, "v_2": -2.0, "v_3": 0.5, "v_4": 3.0}
    instance = _initialise(fmus["RingSensor"], "init", {**inputs, "sensor_angle": 1.1})
    try:
        got = instance.fmu.getReal(instance.refs(["signal", "mf_1", "mf_2", "mf_3", "mf_4"]))
    finally:
        instance.close()
    signal, mf = transducer_sample(0.7, [1.0, -2.0, 0.5, 3.0], dataclasses.replace(GEARSET.sensor, angle=1.1))
    assert got == [signal] + list(mf)


def test_capabilities_hold_for_every_parameter_value(fmus, descriptions):
    gearbox, sensor = descriptions["PlanetaryGearbox"].coSimulation, descriptions["RingSensor"].coSimulation
    # The gearbox with antialias refuses a changed step, so it cannot declare variable steps.
    assert gearbox.canHandleVariableCommunicationStepSize is False
    assert sensor.canHandleVariableCommunicationStepSize is True
    for cs in (gearbox, sensor):
        assert cs.canGetAndSetFMUstate and cs.canSerializeFMUstate and not cs.canInterpolateInputs
    instance = _initialise(fmus["PlanetaryGearbox"], "steps", {"antialias": True})
    try:
        instance.call(instance.fmu.doStep, 0.0, 2e-5)
        with pytest.raises(FmuError, match="status 2.*step size must stay 2e-05 s"):
            instance.call(instance.fmu.doStep, 2e-5, 1e-5)
    finally:
        instance.close()
    instance = _initialise(fmus["RingSensor"], "steps", {})
    try:
        t = 0.0
        for h in (1e-5, 3e-5, 2e-4, 1e-6):
            instance.call(instance.fmu.doStep, t, h)
            t += h
    finally:
        instance.close()


def test_declarations_follow_the_planet_count(tmp_path):
    from planetfmu.config import Geometry

    three = GearSet(geometry=Geometry(planets=3, sun_teeth=30, planet_teeth=30, ring_teeth=90))
    built = build_fmus(three, tmp_path)
    md = read_model_description(str(built.gearbox))
    variables = {v.name: v for v in md.modelVariables}
    assert variables["ring_mesh_force_3"].unit == "N" and "ring_mesh_force_4" not in variables
    assert variables["planets"].start == "3" and variables["planets"].min == "1"
    sensor = read_model_description(str(built.sensor))
    assert [u.variable.name for u in sensor.initialUnknowns] == ["signal", "mf_1", "mf_2", "mf_3"]
    assert np.isclose(float(md.defaultExperiment.stopTime), 16 / kinematics(three).carrier_frequency_hz)


def _documented_rows(section: str) -> dict[str, tuple[str, str, str, str]]:
    """Rows of docs/fmu.md's variable table under ``section``: name -> (type, causality, unit, bounds)."""
    from pathlib import Path

    text = (Path(__file__).resolve().parent.parent / "docs" / "fmu.md").read_text(encoding="utf-8")
    body = text.split(f"## {section}\n", 1)[1].split("\n## ", 1)[0]
    rows = {}
    expand = {"<body>": ("sun", "planet", "ring", "carrier"), "<mesh>": ("sun_planet", "ring_planet"), "<k>": ("1",)}
    for line in body.splitlines():
        cells = [cell.strip() for cell in line.strip().strip("|").split("|")]
        if len(cells) != 7 or not cells[0].startswith("`"):
            continue
        for pattern in (name.strip().strip("`") for name in cells[0].split(",")):
            names = [pattern]
            for key, values in expand.items():
                if key in pattern:
                    names = [name.replace(key, value) for name in names for value in values]
            for name in names:
                rows[name[:-2] + "_1" if name.endswith("_i") else name] = tuple(cells[1:5])
    return rows


@pytest.mark.parametrize("section, fmu", [("PlanetaryGearbox", "PlanetaryGearbox"), ("RingSensor", "RingSensor")])
def test_the_documented_variables_are_the_declared_ones(section, fmu):
    documented = _documented_rows(section)
    # A build with a spall has every fault parameter (fault_1_tooth, _severity, _extent).
    spalled = dataclasses.replace(GEARSET, faults=(ToothFault("sun", 1, "spall", 0.1, extent=0.5),))
    specs = {"PlanetaryGearbox": gearbox_variables(spalled), "RingSensor": SPECS["RingSensor"]}[fmu]
    declared = {
        spec.name: (spec.type, spec.causality, spec.unit or "-", spec.rule() or "-")
        for spec in specs
        if spec.name[-2:] not in ("_2", "_3", "_4")
    }
    assert documented == declared


def test_input_derivatives_are_not_declared_because_pythonfmu_refuses_them(fmus, descriptions):
    # pythonfmu 0.7's C wrapper answers fmi2SetRealInputDerivatives with
    # "FMI function not supported" (fmi2Error), so the gearbox cannot take a
    # speed ramp within a step from an FMI 2 master; it declares as much.
    assert descriptions["PlanetaryGearbox"].coSimulation.canInterpolateInputs is False
    instance = _initialise(fmus["PlanetaryGearbox"], "derivatives", {})
    try:
        with pytest.raises(FmuError, match="fmi2SetRealInputDerivatives"):
            instance.call(instance.fmu.setRealInputDerivatives, instance.refs(["input_speed"]), [1], [10.0])
    finally:
        instance.close()


@pytest.mark.parametrize("exact_speed", [False, True])
def test_the_exact_speed_parameter_reaches_the_engine(fmus, exact_speed):
    # Speed changes at every step: the FMU equals the library stream of the same
    # exact_speed bit for bit, and the two paths differ by the interpolation only.
    from planetfmu.runs.stream import GearboxStream

    speed, torque = GEARSET.operation.input_speed, GEARSET.operation.input_torque
    instance = _initialise(fmus["PlanetaryGearbox"], "exact", {"exact_speed": exact_speed})
    stream = GearboxStream(GEARSET, exact_speed=exact_speed)
    other = GearboxStream(GEARSET, exact_speed=not exact_speed)
    refs = instance.refs(["ring_acc_y", "input_speed"])
    got, library, alternative = [], [], []
    try:
        for k in range(25):
            s = speed * (1 - 0.004 * k)
            instance.fmu.setReal([refs[1]], [s])
            instance.call(instance.fmu.doStep, k * 1e-3, 1e-3)
            got.append(instance.fmu.getReal([refs[0]])[0])
            library.append(stream.step(1e-3, s, torque).values[1])
            alternative.append(other.step(1e-3, s, torque).values[1])
    finally:
        instance.close()
    assert got == library
    difference = np.abs(np.array(got) - np.array(alternative)).max() / np.abs(library).max()
    assert 0 < difference < 1e-6
