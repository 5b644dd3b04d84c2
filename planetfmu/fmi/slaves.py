"""What the FMI 2 and FMI 3 slaves in ``fmu_src/`` share: each FMU's logic, apart from how its tool holds a frame.

A slave script subclasses the class here before its tool's slave class,
e.g. ``class RingSensor(slaves.RingSensorSlave, Fmi2Slave)``, sets
:attr:`~RingSensorSlave.FMI` (``"fmi2"`` or ``"fmi3"``, for the function
names in messages) and :attr:`~RingSensorSlave.ERROR` (its tool's error
status), registers its variables in ``__init__`` and implements the few
methods that depend on the FMI version: how a frame's inputs are read and
its outputs written (K structured scalars in FMI 2, one array in FMI 3).
The slaves import this module like the rest of the bundled library, through
their ``LIBRARY`` package; it imports no FMI tool itself.
"""

from __future__ import annotations

import importlib
import pkgutil

from ..config.checks import require_positive
from ..dynamics.flanges import sun_side_torque
from ..dynamics.kinematics import mesh_frequency
from ..errors import ConfigError, InputError
from ..runs.stream import GearboxStream
from ..signals import sensor  # the module: modulation, signal, input checks
from . import variables

__all__ = ["GearboxSlave", "RingSensorSlave", "not_initialised", "PHYSICS_PACKAGES"]

#: The bundled library's layers that a slave imports whole when it loads.
PHYSICS_PACKAGES = ("config", "dynamics", "signals", "runs")


def _import_the_physics() -> None:
    """Import every module of the physics layers of this (bundled) library now.

    A host may delete an FMU's unzipped folder when it frees the instance
    (fmpy does), while the bundled package stays loaded in the process: a
    module first needed later, by another instance of the same build, would
    be looked for in a folder that is gone (ModuleNotFoundError).
    """
    top = __name__.rsplit(".", 2)[0]
    for package in PHYSICS_PACKAGES:
        layer = importlib.import_module(f"{top}.{package}")
        for info in pkgutil.walk_packages(layer.__path__, layer.__name__ + "."):
            importlib.import_module(info.name)


_import_the_physics()


_NOT_INITIALISED = {
    "RingSensor": (
        "the instance is not initialised (it was not initialised, was terminated, or a state saved before "
        "{fmi}ExitInitializationMode or after {fmi}Terminate was restored); restore a state saved in step mode"
    ),
    "PlanetaryGearbox": (
        "the instance has no initialised state to step from (it was not initialised, was terminated, "
        "or a state saved before {fmi}ExitInitializationMode or after {fmi}Terminate was restored); "
        "restore a state saved in step mode"
    ),
}


def not_initialised(name: str, fmi: str) -> str:
    """Why the slave ``name`` refuses to step when not initialised (``fmi``: "fmi2" or "fmi3")."""
    return _NOT_INITIALISED[name].format(fmi=fmi)


class GearboxSlave:
    """The PlanetaryGearbox slave over the library's GearboxStream: parameters, stepping, state.

    Inputs input_speed (rad/s) and input_torque (N*m) on the sun or
    load_torque (N*m) on the carrier (one of the two, the other 0) are held
    over each communication step; the stream keeps the instance's time and
    refuses, unchanged, every step it cannot take.  A subclass sets, in ``__init__``
    after registering its variables: ``_base`` (the build's gear set),
    ``_frame_size`` (K), ``_specs`` (the FMI 2 variable specs),
    ``_start_time`` (where the stream starts), ``_stream = None`` and, for
    K > 1, ``_fixed_block`` (the (2, K) frame-buffer view of the fixed-frame
    outputs, unless it overrides :meth:`_publish_fixed`); and implements
    ``exit_initialization_mode`` and :meth:`_publish`.
    """

    FMI = "fmi2"  # the FMI function prefix, for messages
    ERROR = None  # the tool's error status (Fmi2Status.error, Fmi3Status.error)

    def _new_stream(self, parameters, input_speed, input_torque, load_torque=0.0):
        try:
            gearset = variables.gearset_from_parameters(parameters, self._base)
            return GearboxStream(
                gearset,
                antialias=parameters["antialias"],
                exact_speed=parameters["exact_speed"],
                input_speed=input_speed,
                input_torque=sun_side_torque(gearset, input_torque, load_torque),
                start_time=self._start_time,
                frame_size=self._frame_size,
            )
        except (ConfigError, InputError) as error:
            self.log(f"PlanetaryGearbox: {variables.fmu_message(error)}", self.ERROR)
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
        saved = state.pop("_stream", None)
        stream = None
        if saved is not None:
            # Rebuild from the saved parameters and engine inputs (the input
            # variables may hold a value a refused step did not take) before
            # anything changes.
            parameters = {s.name: state[s.name] for s in self._specs if s.causality == "parameter"}
            try:
                stream = self._new_stream(parameters, *GearboxStream.saved_inputs(saved))
                stream.set_state(saved)
            except InputError as error:
                self.log(f"PlanetaryGearbox: cannot restore the FMU state: {error}", self.ERROR)
                raise
        super()._set_fmu_state(state)
        self._stream = stream

    def do_step(self, current_time, step_size):
        where = f"PlanetaryGearbox at t = {current_time!r} s"
        if self._stream is None:
            self.log(f"{where}: {not_initialised('PlanetaryGearbox', self.FMI)}", self.ERROR)
            return False
        self._before_step(current_time)
        try:
            torque = sun_side_torque(self._stream.gearset, self.input_torque, self.load_torque)
            out = self._stream.step(step_size, self.input_speed, torque, at=current_time)
        except InputError as error:
            self.log(f"{where}: {variables.fmu_message(error)}", self.ERROR)
            return False
        self._publish_scalars(out)
        self._publish(out)
        self._publish_fixed(out)
        return True

    def _publish_fixed(self, out):
        """Write the fixed-frame ring acceleration of ``out`` (docs/fmu.md): scalars, or frames ``name[k]``."""
        if self._frame_size == 1:
            self.__dict__.update(variables.fixed_frame_outputs(out))
            return
        variables.write_fixed_frame(self._fixed_block, out)

    def _before_step(self, current_time):
        """Called with the stream in place before it steps from ``current_time``."""

    def _publish(self, out):
        """Write the step's outputs ``out`` (a StreamOutput) into the channel or frame variables."""
        raise NotImplementedError

    def _publish_scalars(self, out):
        self.carrier_angle = out.carrier_angle
        self.carrier_speed = out.carrier_speed
        self.mesh_frequency = mesh_frequency(self._stream.gearset, out.carrier_speed)
        self.sun_torque = out.sun_torque
        self.ring_torque = out.ring_torque


class RingSensorSlave:
    """The RingSensor slave (the paper's modulation, eq. 2-3) over the library's sensor functions.

    Inputs carrier_angle (rad) and v_1..v_N (m/s2); outputs signal (m/s2)
    and mf_1..mf_N (1/m), computed from the inputs of the same instant; no
    dynamic state, so any step size and communication point will do.  A
    subclass sets, in ``__init__`` after registering its variables:
    ``_frame_size`` (K), ``_specs`` (the FMI 2 variable specs),
    ``_inputs`` (``v_1``..``v_N``) and ``_mf_names`` (``mf_1``..``mf_N``),
    ``_planet_angles`` and ``_pressure_angle`` (:func:`.variables.sensor_geometry`)
    and ``_sensor = None``; and implements :meth:`_frame_inputs` and
    :meth:`_publish_frame` for K > 1.
    """

    FMI = "fmi2"  # the FMI function prefix, for messages
    ERROR = None  # the tool's error status (Fmi2Status.error, Fmi3Status.error)
    _planet_angles = None  # psi_n (rad) of a build with planet position errors; None: equally spaced
    _pressure_angle = None  # alpha (rad) of the build's gear set, for a fixed-frame transducer (frame = 1)

    def exit_initialization_mode(self):
        self._sensor = self._new_sensor(variables.parameter_values(self, self._specs))
        self._update()

    def _new_sensor(self, parameters):
        try:
            return variables.sensor_from_parameters(parameters)
        except ConfigError as error:
            self.log(f"RingSensor: {error}", self.ERROR)
            raise

    def terminate(self):
        self._sensor = None

    def _get_fmu_state(self):
        state = super()._get_fmu_state()
        state["_initialised"] = self._sensor is not None
        return state

    def _set_fmu_state(self, state):
        state = dict(state)
        initialised = state.pop("_initialised", True)
        parameters = {s.name: state[s.name] for s in self._specs if s.causality == "parameter"}
        new = self._new_sensor(parameters) if initialised else None
        super()._set_fmu_state(state)
        self._sensor = new

    def do_step(self, current_time, step_size):
        where = f"RingSensor at t = {current_time!r} s"
        if self._sensor is None:
            self.log(f"{where}: {not_initialised('RingSensor', self.FMI)}", self.ERROR)
            return False
        try:
            require_positive("step size", step_size, "s")
            if self._frame_size == 1:
                sensor.check_transducer_inputs(self.carrier_angle, [getattr(self, name) for name in self._inputs])
            else:
                variables.check_frame_inputs(*self._frame_inputs())
        except InputError as error:
            self.log(f"{where}: {error}", self.ERROR)
            return False
        self._stepped(current_time, step_size)
        self._update()
        return True

    def _stepped(self, current_time, step_size):
        """A step from ``current_time`` of ``step_size`` is taken (before the outputs are updated)."""

    def _frame_inputs(self):
        """K > 1: the frame's carrier angles (K,) and vibrations (K, N) from the input variables."""
        raise NotImplementedError

    def _publish_frame(self, signal, mf):
        """K > 1: write the frame's signal (K,) and modulation functions (K, N) into the output variables."""
        raise NotImplementedError

    def _update(self):
        if self._frame_size > 1:
            angles, vibrations = self._frame_inputs()
            planets = self.planets if self._planet_angles is None else self._planet_angles
            mf = sensor.modulation_functions(angles, planets, self._sensor)  # (K, N)
            p = sensor.projections(angles, planets, self._sensor, self._pressure_angle)  # (K, N); None: carrier frame
            self._publish_frame(sensor.sensor_signal(mf, vibrations, self._sensor, p), mf)  # signal (K,)
            return
        vibrations = [getattr(self, name) for name in self._inputs]
        self.signal, mf = sensor.transducer_sample(
            self.carrier_angle, vibrations, self._sensor, self._planet_angles, self._pressure_angle)
        self.__dict__.update(zip(self._mf_names, mf))
