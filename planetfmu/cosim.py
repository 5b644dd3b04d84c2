"""fmpy master: PlanetaryGearbox and RingSensor FMUs in a fixed-step co-simulation.

Coupling is Gauss-Seidel: at each communication point t_k = k/fs the master
sets the gearbox inputs (speed and torque sampled from the input schedule),
steps the gearbox to t_k + 1/fs, passes its outputs to the sensor and steps
the sensor, so the sensor sees the gearbox outputs of the same instant.
``paper`` coupling wires ``ring_acc_y`` to every sensor input ``v_i``;
``per-planet`` wires ``v_i`` to ``v_i``.

Without anti-aliasing the outputs after the step ending at t_k are the record
at t_k (t_0 after initialisation), exactly as :func:`planetfmu.simulation.simulate`
samples.  With anti-aliasing the gearbox acquires like a DAQ and its outputs
lag by D = ``acquisition_delay_steps``; the master labels the outputs after
the step ending at t_k with t_{k-D} and runs D steps past the end, which
reproduces simulate()'s zero-delay record.
"""

from __future__ import annotations

import itertools
import shutil
import tempfile
from collections.abc import Iterator
from pathlib import Path

import numpy as np

from .config import GearSet
from .engine import output_names
from .errors import InputError
from .fmi_variables import gearbox_variables, sensor_variables, WINDOW_CODES
from .fmu_build import DEFAULT_FMU_DIR, build_fmus
from .inputs import InputSchedule
from .simulation import DEFAULT_SAMPLE_RATE, Record, prepare_run, sample_progress

__all__ = ["cosimulate", "iter_cosimulation", "FmuError", "FmuInstance"]


class FmuError(RuntimeError):
    """An FMU call failed; the message holds the FMU's own log lines."""


class FmuInstance:
    """One instantiated FMU with name-based access and its log collected.

    Parameters
    ----------
    path : Path
        The .fmu file.
    instance_name : str
    unzipped : Path, optional
        An existing extraction of ``path`` to share (kept on close); by
        default the FMU is extracted into a temporary folder removed on close.
    """

    def __init__(self, path: Path, instance_name: str, unzipped: Path | None = None):
        from fmpy import extract, read_model_description
        from fmpy.fmi2 import FMU2Slave

        # fmpy's logger proxy keeps one Python logger per process, so messages of
        # all instances reach the last one installed: route them by a unique name.
        instance_name = f"{instance_name}#{next(_INSTANCE_NUMBERS)}"
        self.path = Path(path)
        self.description = read_model_description(str(self.path))
        self._owns_folder = unzipped is None
        self._unzipped = str(unzipped) if unzipped else extract(str(self.path), tempfile.mkdtemp(prefix="planetfmu_fmu_"))
        self.variables = {v.name: v for v in self.description.modelVariables}
        self.log: list[str] = []
        self.fmu = FMU2Slave(
            guid=self.description.guid,
            unzipDirectory=self._unzipped,
            modelIdentifier=self.description.coSimulation.modelIdentifier,
            instanceName=instance_name,
        )
        _LOGS[instance_name] = self.log
        self.fmu.instantiate(loggingOn=True, callbacks=self._callbacks())

    def _callbacks(self):
        from ctypes import byref

        from fmpy import calloc, free
        from fmpy.fmi2 import (
            fmi2CallbackAllocateMemoryTYPE,
            fmi2CallbackFreeMemoryTYPE,
            fmi2CallbackFunctions,
            fmi2CallbackLoggerTYPE,
        )
        from fmpy.logging import addLoggerProxy

        callbacks = fmi2CallbackFunctions()
        callbacks.logger = fmi2CallbackLoggerTYPE(_route_log_message)
        callbacks.allocateMemory = fmi2CallbackAllocateMemoryTYPE(calloc)
        callbacks.freeMemory = fmi2CallbackFreeMemoryTYPE(free)
        addLoggerProxy(byref(callbacks))
        self._keep_alive = callbacks  # ctypes callbacks must outlive the instance
        return callbacks

    def refs(self, names) -> list[int]:
        """Value references of the variables ``names``."""
        try:
            return [self.variables[name].valueReference for name in names]
        except KeyError as error:
            raise InputError(f"{self.path.name} has no variable {error.args[0]!r}") from None

    def set(self, values: dict) -> None:
        """Set variables by name; the type comes from the model description."""
        groups: dict[str, tuple[list, list]] = {}
        for name, value in values.items():
            kind = self.variables[name].type
            refs, vals = groups.setdefault(kind, ([], []))
            refs.append(self.variables[name].valueReference)
            vals.append(value)
        setters = {"Real": self.fmu.setReal, "Integer": self.fmu.setInteger, "Boolean": self.fmu.setBoolean}
        for kind, (refs, vals) in groups.items():
            self.call(setters[kind], refs, vals)

    def call(self, function, *args):
        """Call an FMI function; failures raise FmuError with the FMU's log."""
        from fmpy.fmi1 import FMICallException

        logged = len(self.log)
        try:
            return function(*args)
        except FMICallException as error:
            detail = "; ".join(self.log[logged:]) or "no message logged"
            raise FmuError(f"{self.path.name}: {error} {detail}") from None

    def close(self) -> None:
        try:
            self.fmu.terminate()
        except Exception:  # already failed or not initialised: freeing is what matters
            pass
        self.fmu.freeInstance()
        _LOGS.pop(self.fmu.instanceName, None)
        if self._owns_folder:
            shutil.rmtree(self._unzipped, ignore_errors=True)


_INSTANCE_NUMBERS = itertools.count(1)
_LOGS: dict[str, list[str]] = {}  # instance name -> its log lines


def _route_log_message(component, instance, status, category, message) -> None:
    name = instance.decode("utf-8", "replace") if instance else ""
    _LOGS.setdefault(name, []).append(message.decode("utf-8", "replace"))


def _parameters(specs) -> dict:
    return {spec.name: spec.start for spec in specs if spec.causality == "parameter"}


def cosimulate(gearset: GearSet, **options) -> Record:
    """Run the FMU chain and return the whole record; options of :func:`iter_cosimulation`."""
    return Record.concatenate(list(iter_cosimulation(gearset, **options)))


def iter_cosimulation(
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
) -> Iterator[Record]:
    """Co-simulate the two FMUs with fmpy and yield the record in chunks.

    Options as :func:`planetfmu.simulation.iter_simulation` (the FMUs always
    start on the periodic steady state, so there is no ``start``); ``fmu_dir`` is
    where the FMUs are built (only if their sources or gear set changed);
    ``fmus`` (gearbox, sensor) runs other FMUs with the same variables instead.

    Raises
    ------
    InputError
        For invalid options.
    FmuError
        If an FMU call fails (with the FMU's logged message).
    """
    inputs, total, fs = prepare_run(
        gearset, duration=duration, revolutions=revolutions, sample_rate=sample_rate,
        coupling=coupling, inputs=inputs, chunk_samples=chunk_samples,
    )
    gearbox_path, sensor_path = fmus if fmus is not None else _built(gearset, fmu_dir)
    n = gearset.geometry.planets
    gearbox = FmuInstance(gearbox_path, "gearbox")
    sensor = None
    bar = None
    try:
        sensor = FmuInstance(sensor_path, "sensor")
        speeds, torques = inputs.at(np.arange(total) / fs)
        gb_params = _parameters(gearbox_variables(gearset))
        gb_params["antialias"] = bool(antialias)
        se_params = _parameters(sensor_variables(gearset))
        se_params["window"] = WINDOW_CODES[gearset.sensor.window]
        gb_out = gearbox.refs(["carrier_angle"] + output_names(n))
        gb_in = gearbox.refs(["input_speed", "input_torque"])
        se_in = sensor.refs(["carrier_angle"] + [f"v_{i}" for i in range(1, n + 1)])
        se_out = sensor.refs(["signal"] + [f"mf_{i}" for i in range(1, n + 1)])
        acc_y = 2  # index of ring_acc_y in the gearbox outputs read below
        v_slice = slice(1 + 2 + 2 * n, 1 + 2 + 3 * n)

        def wire(gb_values):
            wired = [gb_values[acc_y]] * n if coupling == "paper" else gb_values[v_slice]
            return [gb_values[0]] + list(wired)

        for fmu, params in ((gearbox, gb_params), (sensor, se_params)):
            fmu.call(fmu.fmu.setupExperiment, None, 0.0)
            fmu.call(fmu.fmu.enterInitializationMode)
            fmu.set(params)
        gearbox.call(gearbox.fmu.setReal, gb_in, [float(speeds[0]), float(torques[0])])
        gearbox.call(gearbox.fmu.exitInitializationMode)
        gb_values = gearbox.call(gearbox.fmu.getReal, gb_out)
        sensor.call(sensor.fmu.setReal, se_in, wire(gb_values))
        sensor.call(sensor.fmu.exitInitializationMode)
        delay = gearbox.call(gearbox.fmu.getInteger, gearbox.refs(["acquisition_delay_steps"]))[0]

        rows: list[list[float]] = []
        first_label = 0
        if delay == 0:
            rows.append(list(gb_values) + list(sensor.call(sensor.fmu.getReal, se_out)))
        bar = sample_progress(total, "cosim", progress)
        steps = total - 1 + delay
        for k in range(steps):
            t = k / fs
            m = min(k, total - 1)  # beyond the record the last inputs are held
            gearbox.fmu.setReal(gb_in, [float(speeds[m]), float(torques[m])])
            gearbox.call(gearbox.fmu.doStep, t, 1.0 / fs)
            gb_values = gearbox.fmu.getReal(gb_out)
            sensor.fmu.setReal(se_in, wire(gb_values))
            sensor.call(sensor.fmu.doStep, t, 1.0 / fs)
            label = k + 1 - delay
            if label >= 0:
                rows.append(list(gb_values) + list(sensor.fmu.getReal(se_out)))
            if len(rows) == chunk_samples:
                yield _record(rows, first_label, fs, n, speeds, torques)
                bar.update(len(rows))
                first_label += len(rows)
                rows = []
        if rows:
            yield _record(rows, first_label, fs, n, speeds, torques)
            bar.update(len(rows))
    finally:
        if bar is not None:
            bar.close()
        gearbox.close()
        if sensor is not None:
            sensor.close()


def _built(gearset: GearSet, fmu_dir) -> tuple[Path, Path]:
    built = build_fmus(gearset, fmu_dir)
    return built.gearbox, built.sensor


def _record(rows, first, fs, n, speeds, torques) -> Record:
    # Row layout: carrier_angle, the engine channels (output_names), signal, mf_1..mf_N.
    data = np.array(rows)
    index = first + np.arange(data.shape[0])
    channels = data[:, 1 : 3 + 3 * n]
    return Record.from_channels(
        index / fs, data[:, 0], channels, data[:, 4 + 3 * n :], data[:, 3 + 3 * n], speeds[index], torques[index]
    )
