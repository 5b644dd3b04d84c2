"""Load: FMI 2.0 co-simulation slave over planetfmu's drivetrain Load (docs/drivetrain.md).

Inputs are held over each communication step and integrated exactly; the
outputs are the state at the step's end.  The logic is the library's
LoadSlave; this class only registers the variables.
"""

import importlib

import pythonfmu
from pythonfmu import Fmi2Slave
from pythonfmu.enums import Fmi2Status

LIBRARY = "planetfmu"  # the build replaces this with the bundled copy's unique name
slaves = importlib.import_module(LIBRARY + ".fmi.drivetrain_slaves")
guard = importlib.import_module(LIBRARY + ".fmi.pythonfmu_guard")


@guard.survive_hook_errors  # pythonfmu 0.7 double-releases a slave whose hook raised
class Load(slaves.LoadSlave, Fmi2Slave):
    author = "planetfmu"
    description = "Load inertia with a constant, tabulated or fan-law resisting torque, exact integration"
    ERROR = Fmi2Status.error

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self._register(pythonfmu)  # the variables, as data in the library
