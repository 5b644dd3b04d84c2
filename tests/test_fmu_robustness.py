"""Bad input never takes the host down; instances stay independent; long runs keep their memory.

pythonfmu 0.7 turns every Python exception into fmi2Fatal (its C++ wrapper
throws cppfmu::FatalError), so invalid parameters end exitInitializationMode
with fmi2Fatal and a logged message; invalid inputs and step sizes end doStep
with fmi2Discard (do_step returns False) and a logged message.  In both cases
the instance can be freed and the host carries on.
"""

from __future__ import annotations

import math
import re

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

fmpy = pytest.importorskip("fmpy")
from fmpy import extract  # noqa: E402

from planetfmu.config import GearSet  # noqa: E402
from planetfmu.errors import FmuError
from planetfmu.masters import cosimulate
from planetfmu.masters.fmu_instance import FmuInstance  # noqa: E402
from planetfmu.fmi.build import build_fmus  # noqa: E402
from planetfmu.runs.batch import simulate  # noqa: E402


@pytest.fixture(scope="module")
def fmus(tmp_path_factory):
    folder = tmp_path_factory.mktemp("fmus")
    built = build_fmus(GearSet(), folder)
    return {
        "gearbox": (built.gearbox, extract(str(built.gearbox), str(folder / "gearbox_unzipped"))),
        "sensor": (built.sensor, extract(str(built.sensor), str(folder / "sensor_unzipped"))),
    }


def start(fmus, kind, name, parameters=None, inputs=None):
    path, unzipped = fmus[kind]
    instance = FmuInstance(path, name, unzipped=unzipped)
    instance.call(instance.fmu.setupExperiment, None, 0.0)
    instance.call(instance.fmu.enterInitializationMode)
    if parameters:
        instance.set(parameters)
    if inputs:
        instance.set(inputs)
    instance.call(instance.fmu.exitInitializationMode)
    return instance


GEARBOX_OUTPUTS = ["ring_acc_y", "carrier_angle", "v_1", "ring_mesh_force_2", "mesh_frequency"]

finite_or_bad = st.one_of(
    st.floats(min_value=-1e3, max_value=1e3, allow_nan=False),
    st.sampled_from([float("nan"), float("inf"), -float("inf"), 0.0, -1.0, 1e5]),
)


@settings(max_examples=30, deadline=None, derandomize=True, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(
    sun_teeth=st.integers(min_value=-2, max_value=60),
    planet_teeth=st.integers(min_value=10, max_value=40),
    sun_mass=st.one_of(st.floats(min_value=0.1, max_value=10), st.sampled_from([0.0, -2.0, float("nan")])),
    stiffness_min=st.one_of(st.floats(min_value=1e7, max_value=1e9), st.sampled_from([0.0, float("inf")])),
)
def test_any_parameters_run_or_fail_cleanly(fmus, sun_teeth, planet_teeth, sun_mass, stiffness_min):
    ring_teeth = sun_teeth + 2 * planet_teeth  # consistent unless sun_teeth is bad
    parameters = {
        "sun_teeth": sun_teeth,
        "planet_teeth": planet_teeth,
        "ring_teeth": ring_teeth,
        "sun_mass": sun_mass,
        "mesh_sun_planet_stiffness_min": stiffness_min,
    }
    try:
        instance = start(fmus, "gearbox", "property", parameters)
    except FmuError as error:
        message = str(error)
        assert "exitInitializationMode" in message and "status 4" in message
        # The logged message names an FMU variable and the rule it breaks.
        assert re.search(r"(sun_teeth|planet_teeth|ring_teeth|sun_mass|mesh_sun_planet_stiffness_min|contact_ratio|planets)", message)
        assert "must" in message
        return
    try:
        refs = instance.refs(GEARBOX_OUTPUTS)
        for k in range(20):
            instance.call(instance.fmu.doStep, k * 2e-5, 2e-5)
        assert all(math.isfinite(v) for v in instance.fmu.getReal(refs))
    finally:
        instance.close()


@settings(max_examples=40, deadline=None, derandomize=True, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(speed=finite_or_bad, torque=finite_or_bad, step=st.sampled_from([2e-5, 1e-6, 0.0, -2e-5, float("nan")]))
def test_any_inputs_step_or_are_discarded(fmus, speed, torque, step):
    instance = start(fmus, "gearbox", "inputs")
    try:
        refs = instance.refs(GEARBOX_OUTPUTS)
        instance.fmu.doStep(0.0, 2e-5)
        before = instance.fmu.getReal(refs)
        instance.set({"input_speed": speed, "input_torque": torque})
        try:
            instance.call(instance.fmu.doStep, 2e-5, step)
        except FmuError as error:
            message = str(error)
            assert "status 2" in message  # fmi2Discard
            assert re.search(r"(input_speed|input_torque|step size)", message) and "must" in message
            assert instance.fmu.getReal(refs) == before  # nothing half-done
            # The instance is still usable with valid inputs.
            instance.set({"input_speed": 228.7, "input_torque": 150.0})
            instance.call(instance.fmu.doStep, 2e-5, 2e-5)
        assert all(math.isfinite(v) for v in instance.fmu.getReal(refs))
    finally:
        instance.close()


@pytest.mark.parametrize(
    "parameters, fragment",
    [
        ({"ring_radius": 0.1}, "ring_radius must be > carrier_radius"),
        ({"window": 7}, "window must be one of"),
        ({"carrier_radius": float("nan")}, "carrier_radius must be a finite number"),
    ],
)
def test_sensor_parameters_fail_cleanly(fmus, parameters, fragment):
    with pytest.raises(FmuError, match=fragment):
        start(fmus, "sensor", "sensor", parameters)


def test_sensor_discards_non_finite_inputs(fmus):
    instance = start(fmus, "sensor", "sensor")
    try:
        instance.set({"carrier_angle": float("nan")})
        with pytest.raises(FmuError, match="carrier_angle must be finite"):
            instance.call(instance.fmu.doStep, 0.0, 2e-5)
        instance.set({"carrier_angle": 0.3})
        instance.call(instance.fmu.doStep, 0.0, 2e-5)
    finally:
        instance.close()


def test_instances_are_independent(fmus):
    # Two gearboxes with different torques, stepped interleaved in one process,
    # each equal to its own library run.
    a = start(fmus, "gearbox", "a", inputs={"input_torque": 150.0})
    b = start(fmus, "gearbox", "b", inputs={"input_torque": 300.0})
    try:
        refs = a.refs(["ring_mesh_force_1"])
        rows_a, rows_b = [], []
        for k in range(100):
            a.fmu.doStep(k * 2e-5, 2e-5)
            b.fmu.doStep(k * 2e-5, 2e-5)
            rows_a.append(a.fmu.getReal(refs)[0])
            rows_b.append(b.fmu.getReal(refs)[0])
    finally:
        a.close()
        b.close()
    from dataclasses import replace

    from planetfmu.config import Operation

    lib_a = simulate(GearSet(), duration=101 * 2e-5, antialias=False).ring_mesh_force[1:, 0]
    lib_b = simulate(replace(GearSet(), operation=Operation(input_torque=300.0)), duration=101 * 2e-5, antialias=False)
    assert np.allclose(rows_a, lib_a, rtol=1e-10) and np.allclose(rows_b, lib_b.ring_mesh_force[1:, 0], rtol=1e-10)


def test_sensor_instances_are_independent(fmus):
    # Two transducers at different angles fed the same inputs, stepped interleaved.
    import math as m

    from planetfmu.config import Sensor
    from planetfmu.signals.sensor import transducer_sample

    a = start(fmus, "sensor", "a", parameters={"sensor_angle": 0.3})
    b = start(fmus, "sensor", "b", parameters={"sensor_angle": 2.0})
    try:
        refs = a.refs(["signal"])
        for k in range(20):
            inputs = {"carrier_angle": 0.1 * k, "v_1": 1.0, "v_2": -2.0, "v_3": 0.5, "v_4": 3.0}
            a.set(inputs)
            b.set(inputs)
            a.fmu.doStep(k * 2e-5, 2e-5)
            b.fmu.doStep(k * 2e-5, 2e-5)
            for instance, angle in ((a, 0.3), (b, 2.0)):
                expected, _ = transducer_sample(0.1 * k, [1.0, -2.0, 0.5, 3.0], Sensor(angle=angle))
                assert m.isclose(instance.fmu.getReal(refs)[0], expected, rel_tol=1e-12)
    finally:
        a.close()
        b.close()


def _rss_bytes() -> int:
    with open("/proc/self/status") as status:
        for line in status:
            if line.startswith("VmRSS:"):
                return int(line.split()[1]) * 1024
    return 0


def test_instantiate_free_cycles_do_not_grow_memory(fmus):
    def cycle():
        instance = start(fmus, "gearbox", "cycle")
        instance.fmu.doStep(0.0, 2e-5)
        instance.close()

    for _ in range(20):  # warm up: caches, imports, allocator pools
        cycle()
    before = _rss_bytes()
    for _ in range(200):
        cycle()
    growth = _rss_bytes() - before
    print(f"MEMCHECK cycles growth {growth / 1e6:.1f} MB")
    # One engine's data is about 1 MB: a leak of one per cycle would show 200 MB.
    assert growth < 20e6, f"RSS grew by {growth / 1e6:.1f} MB over 200 cycles"


def test_sixty_second_run_keeps_constant_memory(fmus):
    # 60 s simulated at a 1 ms communication step (memory does not depend on the step).
    instance = start(fmus, "gearbox", "long", parameters={"antialias": True})
    try:
        refs = instance.refs(["ring_acc_y"])
        h = 1e-3
        rss = {}
        for k in range(60000):
            instance.fmu.doStep(k * h, h)
            if k in (10000, 59999):
                rss[k] = _rss_bytes()
        assert math.isfinite(instance.fmu.getReal(refs)[0])
    finally:
        instance.close()
    print(f"MEMCHECK long-run growth {(rss[59999] - rss[10000]) / 1e6:.1f} MB")
    assert rss[59999] - rss[10000] < 10e6


def test_repeated_runs_are_bit_identical(fmus, tmp_path):
    folder = fmus["gearbox"][0].parent
    first = cosimulate(GearSet(), fmu_dir=folder, duration=0.004, coupling="per-planet")
    second = cosimulate(GearSet(), fmu_dir=folder, duration=0.004, coupling="per-planet")
    for name, column in first.columns().items():
        assert np.array_equal(column, second.columns()[name]), name
