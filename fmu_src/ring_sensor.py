"""RingSensor: FMI 2.0 co-simulation slave applying the paper's modulation (eq. 2-3).

Inputs carrier_angle (rad) and v_1..v_N (m/s2); outputs signal (m/s2) and
mf_1..mf_N (1/m), computed from the inputs of the same instant.  The sensor
has no dynamic state: any step size and communication point will do.
Built with a frame size K > 1, the inputs carrier_angle[k], v_i[k] and the
outputs signal[k], mf_i[k] are frames of K samples, computed with the
library's vectorised modulation_functions and sensor_signal.  The logic is
the library's RingSensorSlave (shared with ring_sensor_fmi3.py); this class
registers the variables and reads and writes the frames.
"""

import importlib

import pythonfmu
from pythonfmu import Fmi2Slave
from pythonfmu.enums import Fmi2Status

LIBRARY = "planetfmu"  # the build replaces this with the bundled copy's unique name
fmi = importlib.import_module(LIBRARY + ".fmi.variables")
slaves = importlib.import_module(LIBRARY + ".fmi.slaves")  # the logic both FMI versions share
guard = importlib.import_module(LIBRARY + ".fmi.pythonfmu_guard")
access = importlib.import_module(LIBRARY + ".fmi.pythonfmu_access")

NOT_INITIALISED = slaves.not_initialised("RingSensor", "fmi2")


@guard.survive_hook_errors  # pythonfmu 0.7 double-releases a slave whose hook raised
@access.vectorised_real_access  # one pass per fmi2GetReal/fmi2SetReal, not a closure per variable
class RingSensor(slaves.RingSensorSlave, Fmi2Slave):
    author = "planetfmu"
    description = "Ring-mounted transducer: distance-based modulation of each planet's vibration (Graja et al.)"
    FMI = "fmi2"
    ERROR = Fmi2Status.error

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self._frame_size = K = fmi.frame_size_from_resources(self.resources)
        base = fmi.gearset_from_resources(self.resources)
        self._specs = fmi.sensor_variables(base, K)
        self._planet_angles, self._pressure_angle = fmi.sensor_geometry(base)
        fmi.register(self, self._specs, pythonfmu)
        self._inputs = [f"v_{i}" for i in range(1, self.planets + 1)]
        self._mf_names = [f"mf_{i}" for i in range(1, self.planets + 1)]
        if K > 1:  # views of the frame buffer, each name's K samples a row
            self._angle_frame = self._frames.block(["carrier_angle"], K)[0]
            self._input_frame = self._frames.block(self._inputs, K)
            self._output_frame = self._frames.block(["signal"] + self._mf_names, K)
        self._sensor = None

    def _frame_inputs(self):
        return self._angle_frame.copy(), self._input_frame.T.copy()

    def _publish_frame(self, signal, mf):
        self._output_frame[0] = signal
        self._output_frame[1:] = mf.T
