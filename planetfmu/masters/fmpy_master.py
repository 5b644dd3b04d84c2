"""fmpy master: PlanetaryGearbox and RingSensor FMUs in a fixed-step co-simulation.

Coupling is Gauss-Seidel: at each communication point t_k = k/fs the master
sets the gearbox inputs (speed and torque sampled from the input schedule),
steps the gearbox to t_k + 1/fs, passes its outputs to the sensor and steps
the sensor, so the sensor sees the gearbox outputs of the same instant.
``paper`` coupling wires ``ring_acc_y`` to every sensor input ``v_i``;
``per-planet`` wires ``v_i`` to ``v_i``.

Without anti-aliasing the outputs after the step ending at t_k are the record
at t_k (t_0 after initialisation), exactly as :func:`planetfmu.runs.batch.simulate`
samples.  With anti-aliasing the gearbox acquires like a DAQ and its outputs
lag by D = ``acquisition_delay_steps``; the master labels the outputs after
the step ending at t_k with t_{k-D} and runs D steps past the end, which
reproduces simulate()'s zero-delay record.
"""

from __future__ import annotations

from collections.abc import Iterator
from pathlib import Path

import numpy as np

from ..config import GearSet
from ..dynamics.engine import output_names
from ..errors import InputError
from .fmu_instance import FmuInstance
from ..fmi.variables import gearbox_variables, sensor_variables, WINDOW_CODES
from ..fmi.build import DEFAULT_FMU_DIR, build_fmus
from ..runs.inputs import InputSchedule
from ..runs.batch import DEFAULT_SAMPLE_RATE, Record, prepare_run, sample_progress

__all__ = ["run", "iter_run"]


def _parameters(specs) -> dict:
    return {spec.name: spec.start for spec in specs if spec.causality == "parameter"}


def run(gearset: GearSet, **options) -> Record:
    """Run the FMU chain and return the whole record; options of :func:`iter_run`."""
    return Record.concatenate(list(iter_run(gearset, **options)))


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
) -> Iterator[Record]:
    """Co-simulate the two FMUs with fmpy and yield the record in chunks.

    Options as :func:`planetfmu.runs.batch.iter_simulation` (the FMUs always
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
