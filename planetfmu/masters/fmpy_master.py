"""fmpy master: PlanetaryGearbox and RingSensor FMUs in a fixed-step co-simulation.

Coupling is Gauss-Seidel: at each communication point t_k = k/fs the master
sets the gearbox inputs (speed and torque sampled from the input schedule),
steps the gearbox to t_k + 1/fs, passes its outputs to the sensor and steps
the sensor, so the sensor sees the gearbox outputs of the same instant.
The wiring is :func:`planetfmu.signals.sensor.sensor_connections` (``paper``:
``ring_acc_y`` to every sensor input ``v_i``; ``per-planet``: ``v_i`` to
``v_i``), the same the OSP and SSP files state.

Without anti-aliasing the outputs after the step ending at t_k are the record
at t_k (t_0 after initialisation), exactly as :func:`planetfmu.runs.batch.simulate`
samples.  With anti-aliasing the gearbox acquires like a DAQ and its outputs
lag by D = ``acquisition_delay_steps`` (read from the gearbox after
initialisation); the master labels the outputs after
the step ending at t_k with t_{k-D} and runs D steps past the end, which
reproduces simulate()'s zero-delay record.
"""

from __future__ import annotations

from collections.abc import Iterator
from pathlib import Path

import numpy as np

from ..config import GearSet
from ..dynamics.channels import ChannelLayout
from ..signals.sensor import sensor_connections
from .records import record_from_outputs
from .fmu_instance import FmuInstance
from ..fmi.variables import gearbox_variables, sensor_variables, WINDOW_CODES
from ..fmi.build import DEFAULT_FMU_DIR, build_fmus
from ..runs.inputs import InputSchedule
from ..runs.batch import DEFAULT_SAMPLE_RATE, Record, prepare_run, sample_progress

__all__ = ["iter_run"]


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
) -> Iterator[Record]:
    """Co-simulate the two FMUs with fmpy and yield the record in chunks.

    Parameters
    ----------
    gearset : GearSet
    duration, revolutions, sample_rate, coupling, antialias, inputs, chunk_samples, progress
        As :func:`planetfmu.runs.batch.iter_simulation` (the FMUs always start
        on the periodic steady state, so there is no ``start``).
    fmu_dir : str or Path
        Where the FMUs are built (only if their sources or gear set changed).
    fmus : (Path, Path), optional
        Gearbox and sensor FMUs with the same variables to run instead.

    Returns
    -------
    iterator of Record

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
    layout = ChannelLayout(n)
    wiring = sensor_connections(coupling, n)
    # One row per sample: the gearbox outputs read, then the sensor outputs read.
    gb_names = ["carrier_angle"] + layout.names
    se_names = ["signal"] + [f"mf_{i}" for i in range(1, n + 1)]
    wired = [gb_names.index(source) for source, _ in wiring]  # gearbox value feeding each sensor input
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
        gb_out = gearbox.refs(gb_names)
        gb_in = gearbox.refs(["input_speed", "input_torque"])
        se_in_names = [target for _, target in wiring]
        se_in = sensor.refs(se_in_names)
        se_out = sensor.refs(se_names)

        def wire(gb_values):
            return [gb_values[i] for i in wired]

        gearbox.initialise({**gb_params, "input_speed": float(speeds[0]), "input_torque": float(torques[0])})
        gb_values = gearbox.call(gearbox.fmu.getReal, gb_out)
        sensor.initialise({**se_params, **dict(zip(se_in_names, wire(gb_values)))})
        delay = gearbox.integer("acquisition_delay_steps")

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
                yield _record(gb_names + se_names, n, rows, first_label, fs, speeds, torques)
                bar.update(len(rows))
                first_label += len(rows)
                rows = []
        if rows:
            yield _record(gb_names + se_names, n, rows, first_label, fs, speeds, torques)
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


def _record(names, planets, rows, first, fs, speeds, torques) -> Record:
    index = first + np.arange(len(rows))
    return record_from_outputs(dict(zip(names, np.array(rows).T)), planets, index, fs, speeds, torques)
