"""The logic of the drivetrain slaves in ``fmu_src/`` (motor.py, shaft.py, load.py) over the library components.

A slave script subclasses one class here before pythonfmu's ``Fmi2Slave``
and calls :meth:`DrivetrainSlave._register` in ``__init__``, which registers
:func:`.drivetrain_variables.drivetrain_variables` and nothing more.  The
component is built at fmi2ExitInitializationMode from the parameters (a bad
one is logged, all at once, and initialisation fails); each step takes the
inputs' values, held, and writes the outputs at the step's end; a refused
step (bad input, step or start time) is logged, returns False
(fmi2Discard) and leaves the instance as it was.  FMU state carries the
component's whole state.  Like the rest of the bundled library this module
imports no FMI tool.
"""

from __future__ import annotations

from ..errors import ConfigError, InputError
from . import drivetrain_variables as variables
from .variables import parameter_values

__all__ = ["DrivetrainSlave", "MotorSlave", "ShaftSlave", "LoadSlave"]


class DrivetrainSlave:
    """What the three drivetrain slaves share; a subclass names its FMU and maps inputs and outputs."""

    NAME = ""
    FMI = "fmi2"
    ERROR = None  # the tool's error status (Fmi2Status.error)

    def _register(self, pythonfmu):
        """Register the FMU's variables with ``pythonfmu`` (the slave's imported module); nothing else happens here."""
        from .variables import register

        self._specs = variables.drivetrain_variables(self.NAME)
        register(self, self._specs, pythonfmu)
        self._component = None
        self._start_time = 0.0

    def setup_experiment(self, start_time, stop_time=None, tolerance=None):
        self._start_time = start_time  # the component's clock starts there

    def _new_component(self, parameters, start_time):
        try:
            return variables.component_from_parameters(self.NAME, parameters, start_time)
        except ConfigError as error:
            self.log(f"{self.NAME}: {error}", self.ERROR)
            raise

    def exit_initialization_mode(self):
        self._component = self._new_component(parameter_values(self, self._specs), self._start_time)
        try:
            self._publish(self._initial_outputs())
        except InputError as error:  # an input that is not a finite number
            self.log(f"{self.NAME}: {error}", self.ERROR)
            self._component = None
            raise

    def do_step(self, current_time, step_size):
        where = f"{self.NAME} at t = {current_time!r} s"
        if self._component is None:
            self.log(f"{where}: the instance is not initialised (or was terminated, or a state saved before "
                     f"{self.FMI}ExitInitializationMode was restored)", self.ERROR)
            return False
        try:
            out = self._step(step_size, current_time)
        except InputError as error:
            self.log(f"{where}: {error}", self.ERROR)
            return False
        self._publish(out)
        return True

    def terminate(self):
        self._component = None

    def _get_fmu_state(self):
        state = super()._get_fmu_state()
        state["_component"] = None if self._component is None else self._component.get_state()
        state["_start_time"] = self._start_time
        return state

    def _set_fmu_state(self, state):
        state = dict(state)
        saved = state.pop("_component", None)
        component = None
        if saved is not None:
            parameters = {s.name: state[s.name] for s in self._specs if s.causality == "parameter"}
            component = self._new_component(parameters, saved["time"])
            component.set_state(saved)
        super()._set_fmu_state(state)
        self._component = component

    def _initial_outputs(self):
        """The outputs at initialisation, from the parameters and the inputs' values."""
        raise NotImplementedError

    def _step(self, step_size, current_time):
        raise NotImplementedError

    def _publish(self, out):
        raise NotImplementedError


class MotorSlave(DrivetrainSlave):
    """Motor: inputs speed_command (rad/s), load_torque (N m); outputs speed, angle, torque."""

    NAME = "Motor"

    def _initial_outputs(self):
        return self._component.outputs(self.speed_command)

    def _step(self, step_size, current_time):
        return self._component.step(step_size, self.speed_command, self.load_torque, at=current_time)

    def _publish(self, out):
        self.speed, self.angle, self.torque = out.speed, out.angle, out.torque


class ShaftSlave(DrivetrainSlave):
    """Shaft: inputs speed_a, speed_b (rad/s); output torque (N m)."""

    NAME = "Shaft"

    def _initial_outputs(self):
        return self._component.outputs(self.speed_a, self.speed_b)

    def _step(self, step_size, current_time):
        return self._component.step(step_size, self.speed_a, self.speed_b, at=current_time)

    def _publish(self, out):
        self.torque = out.torque


class LoadSlave(DrivetrainSlave):
    """Load: inputs shaft_torque, external_torque (N m); outputs speed, angle, load_torque."""

    NAME = "Load"

    def _initial_outputs(self):
        return self._component.outputs()

    def _step(self, step_size, current_time):
        return self._component.step(step_size, self.shaft_torque, self.external_torque, at=current_time)

    def _publish(self, out):
        self.speed, self.angle, self.load_torque = out.speed, out.angle, out.load_torque
