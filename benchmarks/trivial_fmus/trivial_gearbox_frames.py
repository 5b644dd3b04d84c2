"""Benchmark baseline: the PlanetaryGearbox frame variables (K > 1) with no model behind them.

Its variables live in the same frame buffer, behind the same vectorised
fmi2GetReal/fmi2SetReal, as the real slave's, so a chain of this and
trivial_sensor_frames.py costs what the FMI plumbing of a frame step costs.
"""

import importlib

import pythonfmu
from pythonfmu import Fmi2Slave

LIBRARY = "planetfmu"  # the build replaces this with the bundled copy's unique name
fmi = importlib.import_module(LIBRARY + ".fmi.variables")
access = importlib.import_module(LIBRARY + ".fmi.pythonfmu_access")


@access.vectorised_real_access
class PlanetaryGearbox(Fmi2Slave):
    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        K = fmi.frame_size_from_resources(self.resources)
        fmi.register(self, fmi.gearbox_variables(fmi.gearset_from_resources(self.resources), K), pythonfmu)

    def do_step(self, current_time, step_size):
        self.carrier_angle = self.input_speed * current_time  # pass inputs through, nothing more
        self._frames.values[:] = self.input_torque  # one write of every frame sample, as the real slave's
        return True
