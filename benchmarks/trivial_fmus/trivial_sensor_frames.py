"""Benchmark baseline: the RingSensor frame variables (K > 1) with no model behind them (see trivial_gearbox_frames.py)."""

import importlib

import pythonfmu
from pythonfmu import Fmi2Slave

LIBRARY = "planetfmu"  # the build replaces this with the bundled copy's unique name
fmi = importlib.import_module(LIBRARY + ".fmi.variables")
access = importlib.import_module(LIBRARY + ".fmi.pythonfmu_access")


@access.vectorised_real_access
class RingSensor(Fmi2Slave):
    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self._frame_size = fmi.frame_size_from_resources(self.resources)
        fmi.register(self, fmi.sensor_variables(fmi.gearset_from_resources(self.resources), self._frame_size), pythonfmu)

    def do_step(self, current_time, step_size):
        K = self._frame_size
        self._frames.block(["signal"], K)[0] = self._frames.block(["v_1"], K)[0]  # pass the input through
        return True
