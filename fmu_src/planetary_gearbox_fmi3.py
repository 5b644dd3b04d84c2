"""PlanetaryGearbox: FMI 3.0 co-simulation slave over planetfmu's GearboxStream (pythonfmu3).

The FMI 3 twin of planetary_gearbox.py, with the same variables, physics and
refusals: inputs input_speed (rad/s) and input_torque (N*m) are held over each
communication step; outputs are the state at its end (or, with the parameter
antialias, the DAQ-like acquisition delayed by acquisition_delay_steps).
Built with a frame size K > 1, each vibration channel and carrier_angle_frame
is one Float64 array of K samples (delayed by acquisition_delay_samples with
antialias) beside the undelayed carrier_angle, carrier_speed, mesh_frequency.
pythonfmu3 0.3.4 never hands the slave fmi3EnterInitializationMode's
startTime, so the stream takes its clock from the first fmi3DoStep.  The
logic is the library's GearboxSlave (shared with planetary_gearbox.py); this
class registers the variables, keeps the clock and writes the arrays.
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

NOT_INITIALISED = slaves.not_initialised("PlanetaryGearbox", "fmi3")


@fmi3.survive_hook_errors  # pythonfmu3 0.3.4 double-releases a slave whose hook raised
class PlanetaryGearbox(slaves.GearboxSlave, Fmi3Slave):
    FMI = "fmi3"
    ERROR = Fmi3Status.error

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self.author = "planetfmu"
        self.description = "Planetary gear set vibration: Lin & Parker model, square-wave mesh stiffness, exact integration"
        self._base = fmi.gearset_from_resources(self.resources)
        self._frame_size = fmi.frame_size_from_resources(self.resources)
        self._specs, variables = fmi3.slave_variables("PlanetaryGearbox", self._base, self._frame_size)
        fmi3.register(self, variables, pythonfmu3)  # `time` included
        self._channels = fmi.output_names(self._base.geometry.planets)  # the engine's channels, in its order
        self._stream = None
        self._start_time = 0.0  # relabelled at the first step (pythonfmu3 drops startTime)
        self._clock_set = False  # the stream's clock taken from the first step

    def exit_initialization_mode(self):
        self._stream = self._new_stream(fmi.parameter_values(self, self._specs), self.input_speed, self.input_torque, self.load_torque)
        self._clock_set = False
        out = self._stream.outputs()
        self._publish_scalars(out)
        if self._frame_size == 1:
            self.acquisition_delay_steps = self._stream.delay_steps
            self.__dict__.update(zip(self._channels, out.values.tolist()))
        else:
            self.acquisition_delay_samples = self._stream.delay_samples
            K = self._frame_size
            for name, value in zip(self._channels, out.values.tolist()):
                self.__dict__[name] = np.full(K, value)
            self.carrier_angle_frame = np.full(K, out.carrier_angle)
        self._publish_fixed(out)

    def _get_fmu_state(self):
        state = super()._get_fmu_state()
        state["_clock_set"] = self._clock_set
        return state

    def _set_fmu_state(self, state):
        state = dict(state)
        clock_set = bool(state.pop("_clock_set", True))
        super()._set_fmu_state(state)
        self._clock_set = clock_set

    def _before_step(self, current_time):
        """The first step puts the stream's initial state at ``current_time`` (a finite number): only relabels time."""
        if not self._clock_set and current_time == current_time and abs(current_time) != float("inf"):
            state = self._stream.get_state()
            state["time"] = float(current_time)
            self._stream.set_state(state)

    def _publish(self, out):
        self._clock_set = True
        self.time = self._stream.time
        if self._frame_size == 1:
            self.__dict__.update(zip(self._channels, out.values.tolist()))
        else:
            values = out.values.T  # (channels, K)
            for c, name in enumerate(self._channels):
                self.__dict__[name] = values[c].copy()
            self.carrier_angle_frame = np.array(out.carrier_angle_frame, dtype=float)

    def _publish_fixed(self, out):
        """The fixed-frame ring acceleration: scalars, or one Float64 array of K samples each (K > 1)."""
        fixed = np.atleast_2d(np.asarray(out.fixed, dtype=float))
        for j, name in enumerate(fmi.FIXED_FRAME):
            self.__dict__[name] = float(fixed[0, j]) if self._frame_size == 1 else np.broadcast_to(
                fixed[:, j], (self._frame_size,)).copy()
