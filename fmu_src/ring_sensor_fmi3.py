"""RingSensor: FMI 3.0 co-simulation slave applying the paper's modulation (eq. 2-3) (pythonfmu3).

The FMI 3 twin of ring_sensor.py, with the same variables and refusals:
inputs carrier_angle (rad) and v_1..v_N (m/s2); outputs signal (m/s2) and
mf_1..mf_N (1/m), computed from the inputs of the same instant.  Built with a
frame size K > 1, each of them is one Float64 array of K samples, computed
with the library's vectorised modulation_functions and sensor_signal.  The
logic is the library's RingSensorSlave (shared with ring_sensor.py); this
class registers the variables and reads and writes the arrays.
"""

import importlib

import pythonfmu3
from pythonfmu3 import Fmi3Slave
from pythonfmu3.enums import Fmi3Status

LIBRARY = "planetfmu"  # the build replaces this with the bundled copy's unique name
fmi = importlib.import_module(LIBRARY + ".fmi.variables")
fmi3 = importlib.import_module(LIBRARY + ".fmi.fmi3")
slaves = importlib.import_module(LIBRARY + ".fmi.slaves")  # the logic both FMI versions share
np = importlib.import_module("numpy")

NOT_INITIALISED = slaves.not_initialised("RingSensor", "fmi3")


@fmi3.survive_hook_errors  # pythonfmu3 0.3.4 double-releases a slave whose hook raised
class RingSensor(slaves.RingSensorSlave, Fmi3Slave):
    FMI = "fmi3"
    ERROR = Fmi3Status.error

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self.author = "planetfmu"
        self.description = "Ring-mounted transducer: distance-based modulation of each planet's vibration (Graja et al.)"
        self._frame_size = K = fmi.frame_size_from_resources(self.resources)
        base = fmi.gearset_from_resources(self.resources)
        self._specs, variables = fmi3.slave_variables("RingSensor", base, K)
        self._planet_angles, self._pressure_angle = fmi.sensor_geometry(base)
        fmi3.register(self, variables, pythonfmu3)  # `time` included
        self._inputs = [f"v_{i}" for i in range(1, self.planets + 1)]
        self._mf_names = [f"mf_{i}" for i in range(1, self.planets + 1)]
        self._sensor = None

    def _stepped(self, current_time, step_size):
        self.time = current_time + step_size

    def _frame_inputs(self):
        values = self.__dict__
        angles = values["carrier_angle"]
        vibrations = np.column_stack([values[name] for name in self._inputs])  # (K, N)
        return angles, vibrations

    def _publish_frame(self, signal, mf):
        self.signal = np.asarray(signal, dtype=float)  # (K,)
        for i, name in enumerate(self._mf_names):
            self.__dict__[name] = np.array(mf[:, i], dtype=float)
