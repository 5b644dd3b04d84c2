"""Benchmark baseline: the PlanetaryGearbox variables with no model behind them."""

import importlib

import pythonfmu
from pythonfmu import Fmi2Slave

LIBRARY = "planetfmu"  # the build replaces this with the bundled copy's unique name
fmi = importlib.import_module(LIBRARY + ".fmi.variables")


class PlanetaryGearbox(Fmi2Slave):
    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        fmi.register(self, fmi.gearbox_variables(fmi.gearset_from_resources(self.resources)), pythonfmu)

    def do_step(self, current_time, step_size):
        self.carrier_angle = self.input_speed * current_time  # pass inputs through, nothing more
        self.ring_acc_y = self.input_torque
        return True
