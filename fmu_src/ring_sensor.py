"""RingSensor: FMI 2.0 co-simulation slave applying the paper's modulation (eq. 2-3).

Inputs carrier_angle (rad) and v_1..v_N (m/s2); outputs signal (m/s2) and
mf_1..mf_N (1/m), computed from the inputs of the same instant.  The sensor
has no dynamic state: any step size and communication point will do.
Built with a frame size K > 1, the inputs carrier_angle[k], v_i[k] and the
outputs signal[k], mf_i[k] are frames of K samples, computed with the
library's vectorised modulation_functions and sensor_signal.
"""

import importlib

import pythonfmu
from pythonfmu import Fmi2Slave
from pythonfmu.enums import Fmi2Status

LIBRARY = "planetfmu"  # the build replaces this with the bundled copy's unique name
fmi = importlib.import_module(LIBRARY + ".fmi.variables")
guard = importlib.import_module(LIBRARY + ".fmi.pythonfmu_guard")
access = importlib.import_module(LIBRARY + ".fmi.pythonfmu_access")
sensor = importlib.import_module(LIBRARY + ".signals.sensor")
np = importlib.import_module("numpy")
errors = importlib.import_module(LIBRARY + ".errors")
checks = importlib.import_module(LIBRARY + ".config.checks")

NOT_INITIALISED = (
    "the instance is not initialised (it was not initialised, was terminated, or a state saved before "
    "fmi2ExitInitializationMode or after fmi2Terminate was restored); restore a state saved in step mode"
)


@guard.survive_hook_errors  # pythonfmu 0.7 double-releases a slave whose hook raised
@access.vectorised_real_access  # one pass per fmi2GetReal/fmi2SetReal, not a closure per variable
class RingSensor(Fmi2Slave):
    author = "planetfmu"
    description = "Ring-mounted transducer: distance-based modulation of each planet's vibration (Graja et al.)"

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self._frame_size = K = fmi.frame_size_from_resources(self.resources)
        self._specs = fmi.sensor_variables(fmi.gearset_from_resources(self.resources), K)
        fmi.register(self, self._specs, pythonfmu)
        self._inputs = [f"v_{i}" for i in range(1, self.planets + 1)]
        self._mf_names = [f"mf_{i}" for i in range(1, self.planets + 1)]
        if K > 1:  # frame variables, each name's K samples together
            self._angle_frame = fmi.frame_names(["carrier_angle"], K)
            self._input_frame = fmi.frame_names(self._inputs, K)
            self._output_frame = fmi.frame_names(["signal"] + self._mf_names, K)
        self._sensor = None

    def exit_initialization_mode(self):
        self._sensor = self._new_sensor(fmi.parameter_values(self, self._specs))
        self._update()

    def _new_sensor(self, parameters):
        try:
            return fmi.sensor_from_parameters(parameters)
        except errors.ConfigError as error:
            self.log(f"RingSensor: {error}", Fmi2Status.error)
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
            self.log(f"{where}: {NOT_INITIALISED}", Fmi2Status.error)
            return False
        try:
            checks.require_positive("step size", step_size, "s")
            if self._frame_size == 1:
                sensor.check_transducer_inputs(self.carrier_angle, [getattr(self, name) for name in self._inputs])
            else:
                fmi.check_frame_inputs(*self._frame_inputs())
        except errors.InputError as error:
            self.log(f"{where}: {error}", Fmi2Status.error)
            return False
        self._update()
        return True

    def _frame_inputs(self):
        values = self.__dict__
        angles = np.array([values[name] for name in self._angle_frame])
        vibrations = np.array([values[name] for name in self._input_frame]).reshape(self.planets, self._frame_size).T
        return angles, vibrations

    def _update(self):
        if self._frame_size > 1:
            angles, vibrations = self._frame_inputs()
            mf = sensor.modulation_functions(angles, self.planets, self._sensor)  # (K, N)
            signal = sensor.sensor_signal(mf, vibrations, self._sensor)  # (K,)
            self.__dict__.update(zip(self._output_frame, np.column_stack([signal, mf]).T.ravel().tolist()))
            return
        vibrations = [getattr(self, name) for name in self._inputs]
        self.signal, mf = sensor.transducer_sample(self.carrier_angle, vibrations, self._sensor)
        self.__dict__.update(zip(self._mf_names, mf))
