"""RingSensor: FMI 3.0 co-simulation slave applying the paper's modulation (eq. 2-3) (pythonfmu3).

The FMI 3 twin of ring_sensor.py, with the same variables and refusals:
inputs carrier_angle (rad) and v_1..v_N (m/s2); outputs signal (m/s2) and
mf_1..mf_N (1/m), computed from the inputs of the same instant.  Built with a
frame size K > 1, each of them is one Float64 array of K samples, computed
with the library's vectorised modulation_functions and sensor_signal.
"""

import importlib

import pythonfmu3
from pythonfmu3 import Fmi3Slave
from pythonfmu3.enums import Fmi3Status

LIBRARY = "planetfmu"  # the build replaces this with the bundled copy's unique name
fmi = importlib.import_module(LIBRARY + ".fmi.variables")
fmi3 = importlib.import_module(LIBRARY + ".fmi.fmi3")
sensor = importlib.import_module(LIBRARY + ".signals.sensor")
errors = importlib.import_module(LIBRARY + ".errors")
checks = importlib.import_module(LIBRARY + ".config.checks")
np = importlib.import_module("numpy")

NOT_INITIALISED = (
    "the instance is not initialised (it was not initialised, was terminated, or a state saved before "
    "fmi3ExitInitializationMode or after fmi3Terminate was restored); restore a state saved in step mode"
)


@fmi3.survive_hook_errors  # pythonfmu3 0.3.4 double-releases a slave whose hook raised
class RingSensor(Fmi3Slave):
    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self.author = "planetfmu"
        self.description = "Ring-mounted transducer: distance-based modulation of each planet's vibration (Graja et al.)"
        self._frame_size = K = fmi.frame_size_from_resources(self.resources)
        self._specs, variables = fmi3.slave_variables("RingSensor", fmi.gearset_from_resources(self.resources), K)
        fmi3.register(self, variables, pythonfmu3)  # `time` included
        self._inputs = [f"v_{i}" for i in range(1, self.planets + 1)]
        self._mf_names = [f"mf_{i}" for i in range(1, self.planets + 1)]
        self._sensor = None

    def exit_initialization_mode(self):
        self._sensor = self._new_sensor(fmi.parameter_values(self, self._specs))
        self._update()

    def _new_sensor(self, parameters):
        try:
            return fmi.sensor_from_parameters(parameters)
        except errors.ConfigError as error:
            self.log(f"RingSensor: {error}", Fmi3Status.error)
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
            self.log(f"{where}: {NOT_INITIALISED}", Fmi3Status.error)
            return False
        try:
            checks.require_positive("step size", step_size, "s")
            if self._frame_size == 1:
                sensor.check_transducer_inputs(self.carrier_angle, [getattr(self, name) for name in self._inputs])
            else:
                fmi.check_frame_inputs(*self._frame_inputs())
        except errors.InputError as error:
            self.log(f"{where}: {error}", Fmi3Status.error)
            return False
        self.time = current_time + step_size
        self._update()
        return True

    def _frame_inputs(self):
        values = self.__dict__
        angles = values["carrier_angle"]
        vibrations = np.column_stack([values[name] for name in self._inputs])  # (K, N)
        return angles, vibrations

    def _update(self):
        if self._frame_size > 1:
            angles, vibrations = self._frame_inputs()
            mf = sensor.modulation_functions(angles, self.planets, self._sensor)  # (K, N)
            self.signal = np.asarray(sensor.sensor_signal(mf, vibrations, self._sensor), dtype=float)  # (K,)
            for i, name in enumerate(self._mf_names):
                self.__dict__[name] = np.array(mf[:, i], dtype=float)
            return
        vibrations = [getattr(self, name) for name in self._inputs]
        self.signal, mf = sensor.transducer_sample(self.carrier_angle, vibrations, self._sensor)
        self.__dict__.update(zip(self._mf_names, mf))
