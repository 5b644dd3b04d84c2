"""PlanetaryGearbox: FMI 2.0 co-simulation slave over planetfmu's GearboxStream.

Inputs input_speed (rad/s) and input_torque (N*m) are held over each
communication step; outputs are the state at its end (or, with the parameter
antialias, the DAQ-like acquisition delayed by acquisition_delay_steps).
"""

import importlib
import math

import pythonfmu
from pythonfmu import Fmi2Slave
from pythonfmu.enums import Fmi2Status

LIBRARY = "planetfmu"  # the build replaces this with the bundled copy's unique name
fmi = importlib.import_module(LIBRARY + ".fmi.variables")
streaming = importlib.import_module(LIBRARY + ".runs.stream")
errors = importlib.import_module(LIBRARY + ".errors")


class PlanetaryGearbox(Fmi2Slave):
    author = "planetfmu"
    description = "Planetary gear set vibration: Lin & Parker model, square-wave mesh stiffness, exact integration"

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self._base = fmi.gearset_from_resources(self.resources)
        self._specs = fmi.gearbox_variables(self._base)
        fmi.register(self, self._specs, pythonfmu)
        outputs = [s.name for s in self._specs if s.causality == "output" and s.type == "Real"]
        self._channels = outputs[3:]  # after carrier_angle, carrier_speed, mesh_frequency
        self._stream = None

    def exit_initialization_mode(self):
        self._stream = self._new_stream()
        self.acquisition_delay_steps = self._stream.delay_steps
        self._publish(self._stream.outputs())

    def _new_stream(self, input_speed=None, input_torque=None):
        try:
            gearset = fmi.gearset_from_parameters(fmi.parameter_values(self, self._specs), self._base)
            return streaming.GearboxStream(
                gearset,
                antialias=self.antialias,
                input_speed=self.input_speed if input_speed is None else input_speed,
                input_torque=self.input_torque if input_torque is None else input_torque,
            )
        except (errors.ConfigError, errors.InputError) as error:
            self.log(f"PlanetaryGearbox: {error}", Fmi2Status.error)
            raise

    def terminate(self):
        # pythonfmu 0.7 does not release a freed instance; let go of the engine here.
        self._stream = None

    def _get_fmu_state(self):
        state = super()._get_fmu_state()
        state["_stream"] = None if self._stream is None else self._stream.get_state()
        return state

    def _set_fmu_state(self, state):
        state = dict(state)
        stream = state.pop("_stream", None)
        super()._set_fmu_state(state)
        self._stream = None
        if stream is not None:
            # Start from the saved engine's inputs: the input variables may hold a
            # value the engine refused (a rejected step leaves them set).
            engine = stream["engine"]
            self._stream = self._new_stream(engine["input_speed"], engine["input_torque"])
            self._stream.set_state(stream)

    def do_step(self, current_time, step_size):
        try:
            if not step_size > 0:
                raise errors.InputError(f"the communication step size must be > 0 s, got {step_size!r}")
            out = self._stream.step(step_size, self.input_speed, self.input_torque)
        except errors.InputError as error:
            self.log(f"PlanetaryGearbox at t = {current_time!r} s: {error}", Fmi2Status.error)
            return False
        self._publish(out)
        return True

    def _publish(self, out):
        self.carrier_angle = out.carrier_angle
        self.carrier_speed = out.carrier_speed
        self.mesh_frequency = self._stream.gearset.geometry.ring_teeth * out.carrier_speed / math.tau
        self.__dict__.update(zip(self._channels, out.values.tolist()))
