"""PlanetaryGearbox: FMI 2.0 co-simulation slave over planetfmu's GearboxStream.

Inputs input_speed (rad/s) and input_torque (N*m) are held over each
communication step; outputs are the state at its end (or, with the parameter
antialias, the DAQ-like acquisition delayed by acquisition_delay_steps).
Built with a frame size K > 1 (fixed at build, in the resources), each step
publishes K samples into the frame variables name[k] (delayed by
acquisition_delay_samples with antialias) and the undelayed end-of-step
carrier_angle, carrier_speed and mesh_frequency.
The stream keeps the instance's time (from setupExperiment's startTime) and
refuses, unchanged, every step it cannot take; this class only translates.
"""

import importlib

import pythonfmu
from pythonfmu import Fmi2Slave
from pythonfmu.enums import Fmi2Status

LIBRARY = "planetfmu"  # the build replaces this with the bundled copy's unique name
fmi = importlib.import_module(LIBRARY + ".fmi.variables")
guard = importlib.import_module(LIBRARY + ".fmi.pythonfmu_guard")
access = importlib.import_module(LIBRARY + ".fmi.pythonfmu_access")
streaming = importlib.import_module(LIBRARY + ".runs.stream")
errors = importlib.import_module(LIBRARY + ".errors")
kinematics = importlib.import_module(LIBRARY + ".dynamics.kinematics")

NOT_INITIALISED = (
    "the instance has no initialised state to step from (it was not initialised, was terminated, "
    "or a state saved before fmi2ExitInitializationMode or after fmi2Terminate was restored); "
    "restore a state saved in step mode"
)


@guard.survive_hook_errors  # pythonfmu 0.7 double-releases a slave whose hook raised
@access.vectorised_real_access  # one pass per fmi2GetReal/fmi2SetReal, not a closure per variable
class PlanetaryGearbox(Fmi2Slave):
    author = "planetfmu"
    description = "Planetary gear set vibration: Lin & Parker model, square-wave mesh stiffness, exact integration"

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self._base = fmi.gearset_from_resources(self.resources)
        self._frame_size = fmi.frame_size_from_resources(self.resources)
        self._specs = fmi.gearbox_variables(self._base, self._frame_size)
        fmi.register(self, self._specs, pythonfmu)
        self._channels = fmi.output_names(self._base.geometry.planets)  # the engine's channels, in its order
        # K > 1: the frame variables in the order fmi.frame_outputs gives their values
        self._frame_names = fmi.frame_names(self._channels + list(fmi.FRAME_CHANNELS), self._frame_size)
        self._stream = None
        self._start_time = 0.0

    def setup_experiment(self, start_time, stop_time=None, tolerance=None):
        self._start_time = start_time  # the stream starts there at fmi2ExitInitializationMode

    def exit_initialization_mode(self):
        self._stream = self._new_stream(fmi.parameter_values(self, self._specs), self.input_speed, self.input_torque)
        if self._frame_size == 1:
            self.acquisition_delay_steps = self._stream.delay_steps
            self._publish(self._stream.outputs())
        else:
            self.acquisition_delay_samples = self._stream.delay_samples
            out = self._stream.outputs()
            self._publish_scalars(out)
            self.__dict__.update(zip(self._frame_names, fmi.initial_frame_outputs(out, self._frame_size)))

    def _new_stream(self, parameters, input_speed, input_torque):
        try:
            gearset = fmi.gearset_from_parameters(parameters, self._base)
            return streaming.GearboxStream(
                gearset,
                antialias=parameters["antialias"],
                exact_speed=parameters["exact_speed"],
                input_speed=input_speed,
                input_torque=input_torque,
                start_time=self._start_time,
                frame_size=self._frame_size,
            )
        except (errors.ConfigError, errors.InputError) as error:
            self.log(f"PlanetaryGearbox: {fmi.fmu_message(error)}", Fmi2Status.error)
            raise

    def terminate(self):
        # pythonfmu 0.7 does not release a freed instance; let go of the engine here.
        self._stream = None

    def _get_fmu_state(self):
        state = super()._get_fmu_state()
        state["_start_time"] = self._start_time
        state["_stream"] = None if self._stream is None else self._stream.get_state()
        return state

    def _set_fmu_state(self, state):
        state = dict(state)
        saved = state.pop("_stream", None)
        stream = None
        if saved is not None:
            # Rebuild from the saved parameters and engine inputs (the input
            # variables may hold a value a refused step did not take) before
            # anything changes.
            parameters = {s.name: state[s.name] for s in self._specs if s.causality == "parameter"}
            try:
                stream = self._new_stream(parameters, *streaming.GearboxStream.saved_inputs(saved))
                stream.set_state(saved)
            except errors.InputError as error:
                self.log(f"PlanetaryGearbox: cannot restore the FMU state: {error}", Fmi2Status.error)
                raise
        super()._set_fmu_state(state)
        self._stream = stream

    def do_step(self, current_time, step_size):
        if self._stream is None:
            self.log(f"PlanetaryGearbox at t = {current_time!r} s: {NOT_INITIALISED}", Fmi2Status.error)
            return False
        try:
            out = self._stream.step(step_size, self.input_speed, self.input_torque, at=current_time)
        except errors.InputError as error:
            self.log(f"PlanetaryGearbox at t = {current_time!r} s: {fmi.fmu_message(error)}", Fmi2Status.error)
            return False
        if self._frame_size == 1:
            self._publish(out)
        else:
            self._publish_scalars(out)
            self.__dict__.update(zip(self._frame_names, fmi.frame_outputs(out)))
        return True

    def _publish_scalars(self, out):
        self.carrier_angle = out.carrier_angle
        self.carrier_speed = out.carrier_speed
        self.mesh_frequency = kinematics.mesh_frequency(self._stream.gearset, out.carrier_speed)

    def _publish(self, out):
        self._publish_scalars(out)
        self.__dict__.update(zip(self._channels, out.values.tolist()))
