"""PlanetaryGearbox: FMI 2.0 co-simulation slave over planetfmu's GearboxStream.

Inputs input_speed (rad/s) and input_torque (N*m) on the sun or load_torque
(N*m) on the carrier (one of them, the other 0) are held over each
communication step; outputs are the state at its end (or, with the parameter
antialias, the DAQ-like acquisition delayed by acquisition_delay_steps).
Built with a frame size K > 1 (fixed at build, in the resources), each step
publishes K samples into the frame variables name[k] (delayed by
acquisition_delay_samples with antialias) and the undelayed end-of-step
carrier_angle, carrier_speed and mesh_frequency.
The stream keeps the instance's time (from setupExperiment's startTime) and
refuses, unchanged, every step it cannot take.  The logic is the library's
GearboxSlave (shared with planetary_gearbox_fmi3.py); this class registers
the variables and writes the outputs.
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

NOT_INITIALISED = slaves.not_initialised("PlanetaryGearbox", "fmi2")


@guard.survive_hook_errors  # pythonfmu 0.7 double-releases a slave whose hook raised
@access.vectorised_real_access  # one pass per fmi2GetReal/fmi2SetReal, not a closure per variable
class PlanetaryGearbox(slaves.GearboxSlave, Fmi2Slave):
    author = "planetfmu"
    description = "Planetary gear set vibration: Lin & Parker model, square-wave mesh stiffness, exact integration"
    FMI = "fmi2"
    ERROR = Fmi2Status.error

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self._base = fmi.gearset_from_resources(self.resources)
        self._frame_size = fmi.frame_size_from_resources(self.resources)
        self._specs = fmi.gearbox_variables(self._base, self._frame_size)
        fmi.register(self, self._specs, pythonfmu)
        self._channels = fmi.output_names(self._base.geometry.planets)  # the engine's channels, in its order
        if self._frame_size > 1:  # the (channels + carrier_angle_frame, K) and (fixed frame, K) views of the frame buffer
            self._frame_block = self._frames.block(self._channels + list(fmi.FRAME_CHANNELS), self._frame_size)
            self._fixed_block = self._frames.block(list(fmi.FIXED_FRAME), self._frame_size)
        self._stream = None
        self._start_time = 0.0

    def setup_experiment(self, start_time, stop_time=None, tolerance=None):
        self._start_time = start_time  # the stream starts there at fmi2ExitInitializationMode

    def exit_initialization_mode(self):
        self._stream = self._new_stream(fmi.parameter_values(self, self._specs), self.input_speed, self.input_torque, self.load_torque)
        out = self._stream.outputs()
        self._publish_scalars(out)
        self._publish_fixed(out)
        if self._frame_size == 1:
            self.acquisition_delay_steps = self._stream.delay_steps
            self._publish(out)
        else:
            self.acquisition_delay_samples = self._stream.delay_samples
            fmi.write_initial_frame(self._frame_block, out)

    def _get_fmu_state(self):
        state = super()._get_fmu_state()
        state["_start_time"] = self._start_time  # restored as an attribute
        return state

    def _publish(self, out):
        if self._frame_size == 1:
            self.__dict__.update(zip(self._channels, out.values.tolist()))
        else:
            fmi.write_frame(self._frame_block, out)
