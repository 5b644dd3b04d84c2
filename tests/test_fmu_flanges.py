"""The gearbox FMU's flanges through fmpy: load_torque in, sun_torque and ring_torque out.

Oracle: the library's GearboxStream with the same inputs (the FMU is a thin
adapter), and the lossless balance of a fixed-ring planetary set.
"""

from __future__ import annotations

import numpy as np
import pytest

from planetfmu.config import GearSet
from planetfmu.dynamics.flanges import load_torque_of
from planetfmu.dynamics.kinematics import carrier_speed
from planetfmu.fmi.build import build_fmus
from planetfmu.masters.fmu_instance import FmuError, FmuInstance
from planetfmu.runs.stream import GearboxStream

GS = GearSet()
W = GS.operation.input_speed
LOAD = load_torque_of(GS, 150.0)
H = 1e-3


@pytest.fixture(scope="module")
def gearbox_fmu(tmp_path_factory):
    return build_fmus(GS, tmp_path_factory.mktemp("flange_fmus")).gearbox


def run(fmu, inputs: list[tuple[float, float, float]], start=(W, 0.0, LOAD)):
    """(sun_torque, ring_torque, carrier_speed) after each step of the (speed, input_torque, load_torque) inputs."""
    instance = FmuInstance(fmu, "gearbox")
    try:
        instance.initialise(dict(zip(("input_speed", "input_torque", "load_torque"), start)))
        inp = instance.refs(["input_speed", "input_torque", "load_torque"])
        out = instance.refs(["sun_torque", "ring_torque", "carrier_speed"])
        rows = []
        for k, values in enumerate(inputs):
            instance.fmu.setReal(inp, list(values))
            instance.call(instance.fmu.doStep, k * H, H)
            rows.append(instance.fmu.getReal(out))
        return np.array(rows)
    finally:
        instance.close()


def test_load_torque_drives_the_fmu_like_the_library(gearbox_fmu):
    speeds = np.linspace(0.9 * W, W, 40)
    loads = np.linspace(LOAD, 1.2 * LOAD, 40)
    rows = run(gearbox_fmu, [(w, 0.0, t) for w, t in zip(speeds, loads)])
    stream = GearboxStream(GS, input_speed=W, input_torque=150.0)
    expected = []
    for w, t in zip(speeds, loads):
        out = stream.step(H, w, t * 39 / 132)
        expected.append((out.sun_torque, out.ring_torque, out.carrier_speed))
    np.testing.assert_allclose(rows, np.array(expected), rtol=1e-12, atol=1e-9)


def test_steady_power_balance_through_the_fmu(gearbox_fmu):
    rows = run(gearbox_fmu, [(W, 0.0, LOAD)] * 500)
    power_in = rows[:, 0].mean() * W
    assert power_in / (LOAD * carrier_speed(GS, W)) == pytest.approx(1.0, abs=1e-4)
    assert rows[:, 2] == pytest.approx(carrier_speed(GS, W), rel=1e-15)


def test_both_torques_given_is_a_discarded_step_with_a_message(gearbox_fmu):
    instance = FmuInstance(gearbox_fmu, "gearbox")
    try:
        instance.initialise({"input_speed": W, "input_torque": 0.0, "load_torque": LOAD})
        outputs = [v.name for v in instance.description.modelVariables if v.causality == "output" and v.type == "Real"]
        torque, out = instance.refs(["input_torque"]), instance.refs(outputs)
        instance.call(instance.fmu.doStep, 0.0, H)
        state = instance.fmu.getFMUstate()
        before = instance.fmu.getReal(out)
        instance.fmu.setReal(torque, [150.0])
        with pytest.raises(FmuError, match="give the torque on one flange only"):
            instance.call(instance.fmu.doStep, H, H)
        assert any("load_torque" in line for line in instance.log)
        assert instance.fmu.getReal(out) == before  # refused: every output as it was
        instance.fmu.setReal(torque, [0.0])  # and the state: the retried step equals one from the saved state
        instance.call(instance.fmu.doStep, H, H)
        retried = instance.fmu.getReal(out)
        instance.fmu.setFMUstate(state)
        instance.call(instance.fmu.doStep, H, H)
        assert instance.fmu.getReal(out) == retried
    finally:
        instance.close()


def test_both_torques_at_initialisation_fail_with_a_message(gearbox_fmu):
    instance = FmuInstance(gearbox_fmu, "gearbox")
    try:
        with pytest.raises(FmuError, match="give the torque on one flange only"):
            instance.initialise({"input_speed": W, "input_torque": 150.0, "load_torque": LOAD})
    finally:
        instance.close()
