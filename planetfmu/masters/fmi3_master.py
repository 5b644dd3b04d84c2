"""fmpy master for the FMI 3.0 FMUs: the chain under fmpy's ``FMU3Slave``, Gauss-Seidel.

The same scheme, wiring and time alignment as :mod:`.fmpy_master` (docs/time.md),
for the FMUs of :func:`planetfmu.fmi.build_fmi3.build_fmus_fmi3`: at each
communication point m*H the master sets the gearbox inputs (the schedule
sampled there, held over the step), steps the gearbox, passes its outputs to
the sensor and steps the sensor.  With frame size K > 1 each frame is one
Float64 array of K samples, read and written with one ``fmi3GetFloat64`` /
``fmi3SetFloat64`` per FMU and step.  Frame sample j (0-based over the run) is
the record's sample j + 1 - D, D the gearbox's ``acquisition_delay_samples``
(K = 1: ``acquisition_delay_steps``); so the record equals the FMI 2 chain's and
``planetfmu simulate``'s at K/H.
"""

from __future__ import annotations

import itertools
import shutil
import tempfile
from collections.abc import Iterator
from pathlib import Path

import numpy as np

from ..config import GearSet
from ..dynamics.channels import ChannelLayout
from ..errors import FmuError, InputError
from ..fmi import DEFAULT_FMU_DIR
from ..fmi.variables import FRAME_CHANNELS, WINDOW_CODES, gearbox_variables, sensor_variables
from ..runs.batch import DEFAULT_SAMPLE_RATE, Record, prepare_run, sample_progress
from ..runs.inputs import InputSchedule
from ..signals.sensor import sensor_connections
from .records import frame_run_options, record_from_outputs

__all__ = ["Fmu3Instance", "iter_run"]

_INSTANCE_NUMBERS = itertools.count(1)


class Fmu3Instance:
    """One FMI 3 co-simulation FMU under fmpy's ``FMU3Slave``, addressed by name, with its log collected.

    Every failed FMI call raises :class:`~planetfmu.errors.FmuError` with the
    messages the FMU logged during the call.

    Raises
    ------
    FmuError
        If ``path`` is not an FMI 3 co-simulation FMU or cannot be instantiated.
    """

    def __init__(self, path: Path, instance_name: str):
        from fmpy import extract, read_model_description
        from fmpy.fmi3 import FMU3Slave

        self.path = Path(path)
        self.description = read_model_description(str(self.path))
        if self.description.fmiVersion != "3.0" or self.description.coSimulation is None:
            raise FmuError(f"{self.path.name} is not an FMI 3.0 co-simulation FMU (fmiVersion {self.description.fmiVersion})")
        self.variables = {v.name: v for v in self.description.modelVariables}
        self.log: list[str] = []
        self.instance_name = f"{instance_name}#{next(_INSTANCE_NUMBERS)}"
        self._folder = tempfile.mkdtemp(prefix="planetfmu_fmu3_")
        self.fmu = None
        self._instantiated = False
        self._closed = False
        try:
            extract(str(self.path), self._folder)
            try:
                self.fmu = FMU3Slave(
                    guid=self.description.guid, unzipDirectory=self._folder,
                    modelIdentifier=self.description.coSimulation.modelIdentifier, instanceName=self.instance_name,
                )
            except Exception as error:  # fmpy raises a plain Exception for an unloadable library
                raise FmuError(f"{self.path.name}: cannot load the FMU's shared library: {error}") from None
            try:
                self.fmu.instantiate(loggingOn=True, logMessage=self._log_message)
            except Exception:
                detail = "; ".join(self.log) or "no message logged"
                raise FmuError(f"{self.path.name}: fmi3InstantiateCoSimulation failed: {detail}") from None
            self._instantiated = True
        except BaseException:
            self.close()
            raise

    def _log_message(self, environment, status, category, message) -> None:
        self.log.append(message.decode("utf-8", "replace") if message else "")

    def size(self, name: str) -> int:
        """Number of values of the variable ``name`` (its dimension's start, 1 for a scalar)."""
        dimensions = self.variables[name].dimensions
        return int(np.prod([int(d.start) for d in dimensions])) if dimensions else 1

    def refs(self, names) -> list[int]:
        """Value references of the variables ``names``."""
        try:
            return [self.variables[name].valueReference for name in names]
        except KeyError as error:
            raise InputError(f"{self.path.name} has no variable {error.args[0]!r}") from None

    def call(self, function, *args):
        """Call an FMI function; failures raise FmuError with the FMU's log."""
        from fmpy.fmi1 import FMICallException

        logged = len(self.log)
        try:
            return function(*args)
        except FMICallException as error:
            detail = "; ".join(self.log[logged:]) or "no message logged"
            raise FmuError(f"{self.path.name}: {error} {detail}") from None

    def set(self, values: dict) -> None:
        """Set variables by name (an array from a sequence of its values); the type comes from the model description."""
        setters = {"Float64": self.fmu.setFloat64, "Int32": self.fmu.setInt32, "Boolean": self.fmu.setBoolean}
        groups: dict[str, tuple[list, list]] = {}
        for name, value in values.items():
            variable = self.variables[name]
            refs, vals = groups.setdefault(variable.type, ([], []))
            refs.append(variable.valueReference)
            if variable.dimensions:
                vals.extend(np.ravel(value).tolist())
            else:
                vals.append(value)
        for kind, (refs, vals) in groups.items():
            self.call(setters[kind], refs, vals)

    def initialise(self, values: dict, start_time: float = 0.0) -> None:
        """Enter initialisation mode at ``start_time``, set ``values`` (by name) and leave it."""
        self.call(self.fmu.enterInitializationMode, None, start_time, None)
        self.set(values)
        self.call(self.fmu.exitInitializationMode)

    def get_float64(self, names) -> np.ndarray:
        """The values of the Float64 variables ``names``, each array's elements in a row, concatenated."""
        return np.array(self.call(self.fmu.getFloat64, self.refs(names), sum(self.size(n) for n in names)))

    def int32(self, name: str) -> int:
        return int(self.call(self.fmu.getInt32, self.refs([name]))[0])

    def close(self) -> None:
        """Terminate and free the instance and remove its extracted folder (safe to call twice)."""
        from fmpy.fmi1 import FMICallException

        if self._closed:
            return
        self._closed = True
        try:
            if self._instantiated:
                try:
                    self.fmu.terminate()
                except FMICallException:
                    pass
                self.fmu.freeInstance()
            elif self.fmu is not None:
                self.fmu.freeLibrary()
        finally:
            shutil.rmtree(self._folder, ignore_errors=True)


def _parameters(specs) -> dict:
    return {spec.name: spec.start for spec in specs if spec.causality == "parameter"}


def iter_run(
    gearset: GearSet,
    *,
    duration: float | None = None,
    revolutions: float | None = None,
    sample_rate: float = DEFAULT_SAMPLE_RATE,
    coupling: str = "paper",
    antialias: bool = True,
    inputs: InputSchedule | None = None,
    fmu_dir: str | Path = DEFAULT_FMU_DIR,
    fmus: tuple[Path, Path] | None = None,
    chunk_samples: int = 8192,
    progress: bool = False,
    frame_size: int = 1,
    step: float | None = None,
) -> Iterator[Record]:
    """Co-simulate the two FMI 3.0 FMUs with fmpy and yield the record in chunks.

    Options as :func:`planetfmu.masters.fmpy_master.iter_run`; ``fmu_dir``
    gets the FMI 3 builds (``*_fmi3.fmu``, built only if their sources
    changed), ``fmus`` names other FMI 3 FMUs with the same variables.

    Raises
    ------
    InputError
        For invalid options.
    FmuError
        If an FMU call fails (with the FMU's logged message).
    """
    K, H, fs = frame_run_options(frame_size, step, sample_rate) if (frame_size != 1 or step is not None) else (
        1, None, sample_rate)
    inputs, total, fs = prepare_run(
        gearset, duration=duration, revolutions=revolutions, sample_rate=fs,
        coupling=coupling, inputs=inputs, chunk_samples=chunk_samples,
    )
    H = K / fs if H is None else H
    if fmus is None:
        from ..fmi.build_fmi3 import build_fmus_fmi3

        built = build_fmus_fmi3(gearset, fmu_dir, frame_size=K)
        fmus = (built.gearbox, built.sensor)
    n = gearset.geometry.planets
    layout = ChannelLayout(n)
    angle = "carrier_angle" if K == 1 else FRAME_CHANNELS[0]  # the angle of each sample's instant
    gb_names = layout.names + [angle]  # gearbox outputs read, each K values
    se_out_names = ["signal"] + [f"mf_{i}" for i in range(1, n + 1)]
    wiring = [(angle if source == "carrier_angle" else source, target) for source, target in sensor_connections(coupling, n)]
    rows_of = {name: i for i, name in enumerate(gb_names)}
    wired = np.array([rows_of[source] for source, _ in wiring])
    se_in_names = [target for _, target in wiring]
    delay_name = "acquisition_delay_steps" if K == 1 else "acquisition_delay_samples"
    gearbox = Fmu3Instance(fmus[0], "gearbox")
    sensor = None
    bar = None
    try:
        sensor = Fmu3Instance(fmus[1], "sensor")
        for instance in (gearbox, sensor):
            built_k = int(instance.variables["frame_size"].start) if "frame_size" in instance.variables else 1
            if built_k != K:
                raise InputError(f"{instance.path.name} has frame_size {built_k}, the run's frame_size is {K}")
        speeds, torques = inputs.at(np.arange(total) / fs)
        gb_params = _parameters(gearbox_variables(gearset, K))
        gb_params["antialias"] = bool(antialias)
        se_params = _parameters(sensor_variables(gearset, K))
        se_params["window"] = WINDOW_CODES[gearset.sensor.window]
        gb_out, gb_count = gearbox.refs(gb_names), K * len(gb_names)
        gb_in = gearbox.refs(["input_speed", "input_torque"])
        se_in = sensor.refs(se_in_names)
        se_out, se_count = sensor.refs(se_out_names), K * len(se_out_names)

        def step_inputs(m):  # the inputs at the communication point m*H, beyond the record its last
            i = min(m * K, total - 1)
            return [float(speeds[i]), float(torques[i])]

        gearbox.initialise(dict(gb_params, **dict(zip(("input_speed", "input_torque"), step_inputs(0)))))
        gb_values = np.array(gearbox.call(gearbox.fmu.getFloat64, gb_out, gb_count)).reshape(-1, K)
        sensor.initialise({**se_params, **dict(zip(se_in_names, gb_values[wired] if K > 1 else gb_values[wired, 0]))})
        se_values = sensor.call(sensor.fmu.getFloat64, se_out, se_count)
        delay = gearbox.int32(delay_name)

        def block(gb_values, se_values):  # (K, columns): gearbox rows then sensor rows, sample by sample
            return np.concatenate([gb_values, np.asarray(se_values).reshape(-1, K)]).T

        names = gb_names + se_out_names
        blocks: list[np.ndarray] = []
        pending = 0
        first_label = 0
        if delay == 0:  # sample 0: the initialised state
            blocks.append(block(gb_values, se_values)[-1:])
            pending = 1
        bar = sample_progress(total, "cosim", progress)
        steps = -(-(total + delay - 1) // K)
        get_gb, set_gb, step_gb = gearbox.fmu.getFloat64, gearbox.fmu.setFloat64, gearbox.fmu.doStep
        get_se, set_se, step_se = sensor.fmu.getFloat64, sensor.fmu.setFloat64, sensor.fmu.doStep
        for m in range(steps):
            t = m * H
            set_gb(gb_in, step_inputs(m))
            gearbox.call(step_gb, t, H)
            gb_values = np.array(get_gb(gb_out, gb_count)).reshape(-1, K)
            set_se(se_in, gb_values[wired].ravel().tolist())
            sensor.call(step_se, t, H)
            rows = block(gb_values, get_se(se_out, se_count))
            labels = m * K + np.arange(K) + 1 - delay
            keep = (labels >= 0) & (labels < total)
            if keep.any():
                blocks.append(rows[keep])
                pending += int(keep.sum())
            while pending >= chunk_samples:
                data = np.concatenate(blocks)
                yield _record(names, angle, n, data[:chunk_samples], first_label, fs, speeds, torques)
                bar.update(chunk_samples)
                first_label += chunk_samples
                blocks, pending = [data[chunk_samples:]], pending - chunk_samples
        if pending:
            yield _record(names, angle, n, np.concatenate(blocks), first_label, fs, speeds, torques)
            bar.update(pending)
    finally:
        if bar is not None:
            bar.close()
        gearbox.close()
        if sensor is not None:
            sensor.close()


def _record(names, angle, planets, data, first, fs, speeds, torques) -> Record:
    columns = dict(zip(names, data.T))
    columns["carrier_angle"] = columns[angle]
    index = first + np.arange(len(data))
    return record_from_outputs(columns, planets, index, fs, speeds, torques)
