"""The slaves' vectorised Real access answers exactly as pythonfmu's own per-variable methods."""

from __future__ import annotations

import numpy as np
import pytest

pythonfmu = pytest.importorskip("pythonfmu")  # a test dependency through fmpy's FMUs; present in make test
from pythonfmu import Fmi2Causality, Fmi2Slave, Fmi2Variability, Integer, Real  # noqa: E402

from planetfmu.fmi.pythonfmu_access import vectorised_real_access  # noqa: E402


class Plain(Fmi2Slave):
    """Three Reals (one constant, without a setter) and an Integer, with pythonfmu's own access."""

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self.a, self.b, self.c, self.n = 1.5, -2.0, 3.0, 7
        self.register_variable(Real("a", causality=Fmi2Causality.input))
        self.register_variable(Real("b", causality=Fmi2Causality.output))
        self.register_variable(Real("c", causality=Fmi2Causality.local, variability=Fmi2Variability.constant))
        self.register_variable(Integer("n", causality=Fmi2Causality.parameter, variability=Fmi2Variability.fixed))

    def do_step(self, current_time, step_size):
        return True


@vectorised_real_access
class Fast(Plain):
    pass


def test_reads_and_writes_equal_pythonfmus():
    plain, fast = Plain(instance_name="plain"), Fast(instance_name="fast")
    assert fast.get_real([0, 1, 2, 1]) == plain.get_real([0, 1, 2, 1]) == [1.5, -2.0, 3.0, -2.0]
    plain.set_real([1, 0], [4.25, 5.0])
    fast.set_real([1, 0], [4.25, 5.0])
    assert (fast.a, fast.b) == (plain.a, plain.b) == (5.0, 4.25)
    assert fast.get_real([0, 1]) == plain.get_real([0, 1])


def test_what_the_fast_path_does_not_know_gets_pythonfmus_answer():
    plain, fast = Plain(instance_name="plain"), Fast(instance_name="fast")
    for slave in (plain, fast):
        with pytest.raises(TypeError, match="not of type Real"):
            slave.get_real([3])  # the Integer
    # A constant has no setter: pythonfmu's own method refuses it, and so does the fast one.
    for slave in (plain, fast):
        with pytest.raises(TypeError):
            slave.set_real([0, 2], [1.0, 9.0])
    assert fast.c == plain.c == 3.0


# Frame variables: registered by planetfmu.fmi.variables.register into one FrameBuffer, served by fancy index.

from planetfmu.fmi.variables import VariableSpec, register  # noqa: E402

K = 3


def _frame_specs():
    specs = [VariableSpec("gain", "Real", "parameter", "fixed", 2.0, "a scalar parameter", unit="1")]
    specs += [VariableSpec(f"u[{k}]", "Real", "input", "continuous", float(k), "an input frame", unit="1")
              for k in range(1, K + 1)]
    specs += [VariableSpec("level", "Real", "output", "continuous", 0.0, "a scalar output", "calculated", unit="1")]
    for name in ("y", "z"):
        specs += [VariableSpec(f"{name}[{k}]", "Real", "output", "continuous", 0.0, "an output frame", "calculated",
                               unit="1") for k in range(1, K + 1)]
    return specs


class FramesPlain(Fmi2Slave):
    """Frames as pythonfmu sees them: each sample a variable (here backed by the buffer's getters and setters)."""

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        register(self, _frame_specs(), pythonfmu)

    def do_step(self, current_time, step_size):
        block = self._frames.block(["y", "z"], K)
        block[0] = self._frames.block(["u"], K)[0] * self.gain
        block[1] = -block[0]
        self.level = float(block[0].sum())
        return True


@vectorised_real_access
class FramesFast(FramesPlain):
    pass


def test_frame_samples_live_in_the_buffer_and_read_as_pythonfmus_own_access():
    plain, fast = FramesPlain(instance_name="plain"), FramesFast(instance_name="fast")
    names = {var.name: vr for vr, var in fast.vars.items()}
    assert "u[2]" not in fast.__dict__  # a buffer slot, not an attribute
    request = [names[n] for n in ("z[3]", "gain", "u[1]", "level", "y[2]", "u[1]")]
    inputs = [names[f"u[{k}]"] for k in range(1, K + 1)]
    for step, values in enumerate(([0.5, -1.0, 4.0], [1.0, 2.0, 3.0])):
        for slave in (plain, fast):
            slave.set_real(inputs, values)
            slave.do_step(float(step), 1.0)
        # The same request twice (the kept plan), then a different one (a new plan).
        assert fast.get_real(request) == fast.get_real(request) == plain.get_real(request)
        assert fast.get_real(request[:2]) == plain.get_real(request[:2])
    assert fast.get_real(request) == [-6.0, 2.0, 1.0, 12.0, 4.0, 1.0]
    # A mixed write: a scalar attribute and frame slots in one call.
    for slave in (plain, fast):
        slave.set_real([names["gain"], names["u[3]"]], [10.0, 0.25])
    assert fast.gain == 10.0 and fast._frames.values[fast._frames.slot["u[3]"]] == 0.25
    assert fast.get_real(inputs) == plain.get_real(inputs) == [1.0, 2.0, 0.25]


def test_fmu_state_saves_and_restores_frame_samples():
    fast = FramesFast(instance_name="fast")
    names = {var.name: vr for vr, var in fast.vars.items()}
    inputs = [names[f"u[{k}]"] for k in range(1, K + 1)]
    outputs = [names[f"{n}[{k}]"] for n in ("y", "z") for k in range(1, K + 1)]
    fast.set_real(inputs, [1.0, 2.0, 3.0])
    fast.do_step(0.0, 1.0)
    saved, before = fast._get_fmu_state(), fast.get_real(inputs + outputs)
    fast.set_real(inputs, [7.0, 8.0, 9.0])
    fast.do_step(1.0, 1.0)
    assert fast.get_real(inputs + outputs) != before
    fast._set_fmu_state(saved)
    assert fast.get_real(inputs + outputs) == before


def test_a_block_must_be_contiguous():
    fast = FramesFast(instance_name="fast")
    assert fast._frames.block(["y", "z"], K).shape == (2, K)
    with pytest.raises(ValueError, match="not contiguous"):
        fast._frames.block(["u", "z"], K)  # y's frame sits between them


def test_one_variable_at_a_time_and_alternating_requests_read_right():
    # fmpy's SSP runner asks for one variable per call; other masters alternate a few requests.
    plain, fast = FramesPlain(instance_name="plain"), FramesFast(instance_name="fast")
    names = {var.name: vr for vr, var in fast.vars.items()}
    for slave in (plain, fast):
        for k in range(1, K + 1):
            slave.set_real([names[f"u[{k}]"]], [float(10 * k)])
        slave.do_step(0.0, 1.0)
    every = sorted(vr for vr, var in fast.vars.items() if type(var).__name__ == "Real")
    halves = (every, every[: len(every) // 2], every[::-1])
    for _ in range(3):  # the kept plans, each used again after the others
        for request in halves:
            assert fast.get_real(request) == plain.get_real(request)
    for vr in every:
        assert fast.get_real([vr]) == plain.get_real([vr])
    assert fast.get_real(np.array(every)) == plain.get_real(every)  # a Python caller's array of references


def test_a_write_needs_one_value_per_reference():
    fast = FramesFast(instance_name="fast")
    names = {var.name: vr for vr, var in fast.vars.items()}
    inputs = [names[f"u[{k}]"] for k in range(1, K + 1)]
    before = fast.get_real(inputs)
    for request in (inputs[:1], inputs * 4):  # the short path and a planned one
        with pytest.raises(ValueError, match="value references but"):
            fast.set_real(request, [1.0] * (len(request) + 1))
    assert fast.get_real(inputs) == before


def test_a_slave_registers_its_variables_once():
    fast = FramesFast(instance_name="fast")
    with pytest.raises(RuntimeError, match="once per slave"):
        register(fast, _frame_specs(), pythonfmu)
