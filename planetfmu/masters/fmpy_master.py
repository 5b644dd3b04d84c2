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

With ``frame_size`` K > 1 the master runs FMUs built with that frame size
(``PlanetaryGearbox_K<K>.fmu``, docs/fmu.md, 'Frames') at the communication
step H = ``step``: each step yields K samples of the record at the sample
rate K/H.  The inputs are sampled from the schedule at the communication
points m*H and held over the step.  Frame sample j (0-based over the run) is
the record's sample j + 1 - D, D = ``acquisition_delay_samples`` read from
the gearbox (0 without anti-aliasing, where sample 0 is the initialised
state); the master runs until the last sample is out.
"""

from __future__ import annotations

from collections.abc import Iterator
from pathlib import Path

import numpy as np

from ..config import GearSet
from ..dynamics.channels import ChannelLayout
from ..signals.sensor import sensor_connections
from .chain import ChainRun, frame_records, frame_rows, prepare_chain
from .records import record_from_outputs
from .fmu_instance import FmuInstance, RealPort
from ..errors import InputError
from ..fmi.variables import FIXED_FRAME, FRAME_CHANNELS, frame_connections, frame_names
from ..fmi.build import DEFAULT_FMU_DIR, build_fmus
from ..runs.inputs import InputSchedule
from ..runs.batch import DEFAULT_SAMPLE_RATE, Record, sample_progress

__all__ = ["iter_run"]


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
    frame_size : int
        Samples per communication step K (-): K = 1 (default) runs today's
        FMUs, one sample per step of 1/``sample_rate``; K > 1 the FMUs built
        with that frame size, whose record comes at K/``step``.
    step : float, optional
        Communication step H (s) for K > 1; default K/``sample_rate``.  Given,
        ``sample_rate`` becomes K/H (a ``sample_rate`` other than the default
        must then agree with it).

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
    # (K = 1 with a step: the scalar FMUs at the rate 1/step)
    run = prepare_chain(
        gearset, duration=duration, revolutions=revolutions, sample_rate=sample_rate, coupling=coupling,
        antialias=antialias, inputs=inputs, chunk_samples=chunk_samples, frame_size=frame_size, step=step,
    )
    if frame_size != 1:
        yield from _iter_frames(gearset, run, fmu_dir=fmu_dir, fmus=fmus, progress=progress)
        return
    total, fs, speeds, torques = run.total, run.sample_rate, run.speeds, run.torques
    gearbox_path, sensor_path = fmus if fmus is not None else _built(gearset, fmu_dir)
    n = gearset.geometry.planets
    layout = ChannelLayout(n)
    wiring = sensor_connections(coupling, n)
    # One row per sample: the gearbox outputs read, then the sensor outputs read.
    gb_names = ["carrier_angle"] + layout.names + list(FIXED_FRAME)
    se_names = ["signal"] + [f"mf_{i}" for i in range(1, n + 1)]
    wired = np.array([gb_names.index(source) for source, _ in wiring])  # gearbox value feeding each sensor input
    gearbox = FmuInstance(gearbox_path, "gearbox")
    sensor = None
    bar = None
    try:
        sensor = FmuInstance(sensor_path, "sensor")
        gb_params, se_params = run.gearbox_parameters, run.sensor_parameters
        gb_out = gearbox.refs(gb_names)
        gb_in = gearbox.refs(["input_speed", "input_torque"])
        se_in_names = [target for _, target in wiring]
        se_in = sensor.refs(se_in_names)
        se_out = sensor.refs(se_names)
        # Ports with ctypes buffers built once: fmpy's getReal/setReal build them at every call.
        gb_in_port, gb_out_port = RealPort(gearbox.fmu, gb_in), RealPort(gearbox.fmu, gb_out)
        se_in_port, se_out_port = RealPort(sensor.fmu, se_in), RealPort(sensor.fmu, se_out)

        gearbox.initialise({**gb_params, "input_speed": float(speeds[0]), "input_torque": float(torques[0])})
        gb_values = gearbox.call(gb_out_port.get)
        sensor.initialise({**se_params, **dict(zip(se_in_names, gb_values[wired].tolist()))})
        delay = gearbox.integer("acquisition_delay_steps")

        rows: list[list[float]] = []
        first_label = 0
        if delay == 0:
            rows.append(gb_values.tolist() + sensor.call(se_out_port.get).tolist())
        bar = sample_progress(total, "cosim", progress)
        steps = total - 1 + delay
        for k in range(steps):
            t = k / fs
            m = min(k, total - 1)  # beyond the record the last inputs are held
            gearbox.call(gb_in_port.set, (speeds[m], torques[m]))
            gearbox.call(gearbox.fmu.doStep, t, 1.0 / fs)
            gb_values = gearbox.call(gb_out_port.get)
            sensor.call(se_in_port.set, gb_values[wired])
            sensor.call(sensor.fmu.doStep, t, 1.0 / fs)
            label = k + 1 - delay
            if label >= 0:
                rows.append(gb_values.tolist() + sensor.call(se_out_port.get).tolist())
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


def _built(gearset: GearSet, fmu_dir, frame_size: int = 1) -> tuple[Path, Path]:
    built = build_fmus(gearset, fmu_dir, frame_size=frame_size)
    return built.gearbox, built.sensor


def fmu_frame_size(instance: FmuInstance) -> int:
    """The frame size K an FMU declares (its constant ``frame_size``; 1 if it has none)."""
    variable = instance.variables.get("frame_size")
    return 1 if variable is None else int(variable.start)


def _iter_frames(gearset, run: ChainRun, *, fmu_dir, fmus, progress) -> Iterator[Record]:
    """:func:`iter_run` for FMUs of frame size K: K samples of the record per communication step."""
    K, H = run.frame_size, run.step
    gearbox_path, sensor_path = fmus if fmus is not None else _built(gearset, fmu_dir, K)
    n = gearset.geometry.planets
    layout = ChannelLayout(n)
    channels = layout.names + list(FRAME_CHANNELS) + list(FIXED_FRAME)  # gearbox frame rows, in this order
    gb_names = frame_names(channels, K)
    se_out_names = frame_names(["signal"] + [f"mf_{i}" for i in range(1, n + 1)], K)
    wiring = frame_connections(run.coupling, n, K)
    position = {name: i for i, name in enumerate(gb_names)}
    wired = np.array([position[source] for source, _ in wiring])  # gearbox value feeding each sensor input
    se_in_names = [target for _, target in wiring]
    gearbox = FmuInstance(gearbox_path, "gearbox")
    sensor = None
    try:
        sensor = FmuInstance(sensor_path, "sensor")
        for instance in (gearbox, sensor):
            if fmu_frame_size(instance) != K:
                raise InputError(
                    f"{instance.path.name} has frame_size {fmu_frame_size(instance)}, the run's frame_size is {K} "
                    f"(build it with build_fmus(..., frame_size={K}))"
                )
        gb_out = gearbox.refs(gb_names)
        gb_in = gearbox.refs(["input_speed", "input_torque"])
        se_in = sensor.refs(se_in_names)
        se_out = sensor.refs(se_out_names)

        gearbox.initialise(dict(run.gearbox_parameters, **dict(zip(("input_speed", "input_torque"), run.step_inputs(0)))))
        gb_values = np.array(gearbox.call(gearbox.fmu.getReal, gb_out))
        sensor.initialise({**run.sensor_parameters, **dict(zip(se_in_names, gb_values[wired].tolist()))})
        delay = gearbox.integer("acquisition_delay_samples")

        gb_inputs, gb_outputs = RealPort(gearbox.fmu, gb_in), RealPort(gearbox.fmu, gb_out)
        se_inputs, se_outputs = RealPort(sensor.fmu, se_in), RealPort(sensor.fmu, se_out)

        def step_rows(m):
            t = m * H
            gb_inputs.set(run.step_inputs(m))
            gearbox.call(gearbox.fmu.doStep, t, H)
            gb_values = gb_outputs.get()
            se_inputs.set(gb_values[wired])
            sensor.call(sensor.fmu.doStep, t, H)
            return frame_rows(gb_values, se_outputs.get(), K)

        names = channels + ["signal"] + [f"mf_{i}" for i in range(1, n + 1)]
        initial = frame_rows(gb_values, sensor.call(sensor.fmu.getReal, se_out), K)
        yield from frame_records(names, "carrier_angle_frame", n, run, initial, step_rows, delay, progress)
    finally:
        gearbox.close()
        if sensor is not None:
            sensor.close()


def _record(names, planets, rows, first, fs, speeds, torques) -> Record:
    index = first + np.arange(len(rows))
    return record_from_outputs(dict(zip(names, np.array(rows).T)), planets, index, fs, speeds, torques)
