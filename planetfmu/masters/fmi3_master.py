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

import tempfile
from collections.abc import Iterator
from pathlib import Path

import numpy as np

from ..config import GearSet
from ..dynamics.channels import ChannelLayout
from ..errors import FmuError, InputError
from ..fmi import DEFAULT_FMU_DIR
from ..fmi.variables import FIXED_FRAME, FRAME_CHANNELS
from ..runs.batch import Record
from ..signals.sensor import sensor_connections
from .chain import frame_records, frame_rows, prepare_chain
from .fmu_instance import _INSTANCE_NUMBERS, FmpyInstance

__all__ = ["Fmu3Instance", "iter_run"]


class Fmu3Instance(FmpyInstance):
    """One FMI 3 co-simulation FMU under fmpy's ``FMU3Slave``, addressed by name, with its log collected.

    :class:`.fmu_instance.FmpyInstance` gives ``refs``, ``call`` and
    ``close``, as for the FMI 2 instances: every failed FMI call raises
    :class:`~planetfmu.errors.FmuError` with the messages the FMU logged
    during the call.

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
        self._unzipped = tempfile.mkdtemp(prefix="planetfmu_fmu3_")
        self._owns_folder = True
        self.fmu = None
        self._instantiated = False
        self._closed = False
        try:
            extract(str(self.path), self._unzipped)
            try:
                self.fmu = FMU3Slave(
                    guid=self.description.guid, unzipDirectory=self._unzipped,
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


def iter_run(
    gearset: GearSet, *, fmu_dir: str | Path = DEFAULT_FMU_DIR, fmus: tuple[Path, Path] | None = None,
    progress: bool = False, **options,
) -> Iterator[Record]:
    """Co-simulate the two FMI 3.0 FMUs with fmpy and yield the record in chunks.

    Options as :func:`planetfmu.masters.fmpy_master.iter_run` (``duration``,
    ``revolutions``, ``sample_rate``, ``coupling``, ``antialias``,
    ``inputs``, ``chunk_samples``, ``frame_size``, ``step``:
    :func:`.chain.prepare_chain`); ``fmu_dir`` gets the FMI 3 builds
    (``*_fmi3.fmu``, built only if their sources changed), ``fmus`` names
    other FMI 3 FMUs with the same variables.

    Raises
    ------
    InputError
        For invalid options.
    FmuError
        If an FMU call fails (with the FMU's logged message).
    """
    run = prepare_chain(gearset, **options)
    K, H = run.frame_size, run.step
    if fmus is None:
        from ..fmi.build_fmi3 import build_fmus_fmi3

        built = build_fmus_fmi3(gearset, fmu_dir, frame_size=K)
        fmus = (built.gearbox, built.sensor)
    n = gearset.geometry.planets
    layout = ChannelLayout(n)
    angle = "carrier_angle" if K == 1 else FRAME_CHANNELS[0]  # the angle of each sample's instant
    gb_names = layout.names + [angle] + list(FIXED_FRAME)  # gearbox outputs read, each K values
    se_out_names = ["signal"] + [f"mf_{i}" for i in range(1, n + 1)]
    wiring = [(angle if source == "carrier_angle" else source, target) for source, target in sensor_connections(run.coupling, n)]
    rows_of = {name: i for i, name in enumerate(gb_names)}
    wired = np.array([rows_of[source] for source, _ in wiring])
    se_in_names = [target for _, target in wiring]
    delay_name = "acquisition_delay_steps" if K == 1 else "acquisition_delay_samples"
    gearbox = Fmu3Instance(fmus[0], "gearbox")
    sensor = None
    try:
        sensor = Fmu3Instance(fmus[1], "sensor")
        for instance in (gearbox, sensor):
            built_k = int(instance.variables["frame_size"].start) if "frame_size" in instance.variables else 1
            if built_k != K:
                raise InputError(f"{instance.path.name} has frame_size {built_k}, the run's frame_size is {K}")
        gb_out, gb_count = gearbox.refs(gb_names), K * len(gb_names)
        gb_in = gearbox.refs(["input_speed", "input_torque"])
        se_in = sensor.refs(se_in_names)
        se_out, se_count = sensor.refs(se_out_names), K * len(se_out_names)

        gearbox.initialise(dict(run.gearbox_parameters, **dict(zip(("input_speed", "input_torque"), run.step_inputs(0)))))
        gb_values = np.array(gearbox.call(gearbox.fmu.getFloat64, gb_out, gb_count)).reshape(-1, K)
        sensor.initialise({**run.sensor_parameters,
                           **dict(zip(se_in_names, gb_values[wired] if K > 1 else gb_values[wired, 0]))})
        se_values = sensor.call(sensor.fmu.getFloat64, se_out, se_count)
        delay = gearbox.int32(delay_name)
        get_gb, set_gb, step_gb = gearbox.fmu.getFloat64, gearbox.fmu.setFloat64, gearbox.fmu.doStep
        get_se, set_se, step_se = sensor.fmu.getFloat64, sensor.fmu.setFloat64, sensor.fmu.doStep

        def step_rows(m):
            t = m * H
            set_gb(gb_in, run.step_inputs(m))
            gearbox.call(step_gb, t, H)
            gb_values = np.array(get_gb(gb_out, gb_count)).reshape(-1, K)
            set_se(se_in, gb_values[wired].ravel().tolist())
            sensor.call(step_se, t, H)
            return frame_rows(gb_values, get_se(se_out, se_count), K)

        yield from frame_records(gb_names + se_out_names, angle, n, run, frame_rows(gb_values, se_values, K),
                                 step_rows, delay, progress)
    finally:
        gearbox.close()
        if sensor is not None:
            sensor.close()
