"""Benchmark baseline: the RingSensor variables with no model behind them."""

import importlib

import pythonfmu
from pythonfmu import Fmi2Slave

LIBRARY = "planetfmu"  # the build replaces this with the bundled copy's unique name
fmi = importlib.import_module(LIBRARY + ".fmi.variables")


class RingSensor(Fmi2Slave):
    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        fmi.register(self, fmi.sensor_variables(fmi.gearset_from_resources(self.resources)), pythonfmu)

    def do_step(self, current_time, step_size):
        self.signal = self.v_1  # pass the input through, nothing more
        return True
