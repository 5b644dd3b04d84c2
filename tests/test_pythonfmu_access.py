"""The slaves' vectorised Real access answers exactly as pythonfmu's own per-variable methods."""

from __future__ import annotations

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
