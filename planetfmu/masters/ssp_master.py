"""fmpy's SSP runner on the chain's SSP package: the third master.

:func:`iter_run` builds the chain's SSP package with
:func:`planetfmu.fmi.system_files.write_system_files` in a private folder,
runs it with fmpy's ``simulate_ssp`` and yields the same
:class:`~planetfmu.runs.record.Record` as the other masters.
:func:`simulate_ssp_fmpy` runs any SSP package and returns fmpy's raw table.

fmpy's runner is Jacobi like libcosim (every component steps, then the
connections are applied), with the connector values starting at 0.  It
records each connector after the step that starts at the row's time, so row j
holds the gearbox outputs after the step ending at t_{j+1} and the sensor
outputs computed from the gearbox outputs after the step ending at t_j (row 0:
from the zero initial connector values).  The gearbox outputs after the step
ending at t describe t - D*h (D = ``acquisition_delay_steps``, 17 with
anti-aliasing, 0 without), so sample k takes the gearbox values of row k+D-1
and the sensor values of row k+D.  Without anti-aliasing sample 0 (the
initialised state, and what the sensor makes of it) never appears in fmpy's
table: the record then starts at sample 1, t = 1/fs, and otherwise equals the
other masters' record sample for sample.

With ``frame_size`` K > 1 the package of the frame FMUs runs at the step H
and the record comes at K/H, aligned by ``acquisition_delay_samples``
(:func:`_iter_frames`).

D is read from the gearbox FMU (a short-lived instance initialised with the
same ``antialias``), as the fmpy and libcosim masters read it from theirs:
fmpy's runner must know the number of rows before it starts.

Two fmpy 0.3.32 quirks are handled here: it ignores the parameter bindings
inside the .ssd, so the package's ``gearbox.ssv`` and ``sensor.ssv`` are passed
explicitly (names prefixed with their component), and it sets a Boolean
parameter read as the text "false" to true, so Boolean values are converted
first.  The runner cannot drive the gearbox inputs during a run (it takes
inputs only on system-level connectors, which libcosim's SSP loader refuses),
so the inputs must be constant; they are given as start values.
"""

from __future__ import annotations

import shutil
import tempfile
import zipfile
from collections.abc import Iterator, Mapping
from pathlib import Path

import numpy as np

from ..config import GearSet
from ..dynamics.channels import FIXED_FRAME, ChannelLayout
from ..errors import FmuError, InputError
from ..fmi.build import DEFAULT_FMU_DIR, build_fmus
from ..fmi.system_files import write_system_files
from ..runs.batch import DEFAULT_SAMPLE_RATE, prepare_run
from ..runs.inputs import InputSchedule
from ..runs.record import Record
from .records import frame_run_options, record_from_outputs
from .fmu_instance import FmuInstance, collected_log

__all__ = ["iter_run", "simulate_ssp_fmpy"]

_COMPONENTS = ("gearbox", "sensor")  # the component names of the SSD, also fmpy's instance names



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
    chunk_samples: int = 8192,
    progress: bool = False,
    frame_size: int = 1,
    step: float | None = None,
) -> Iterator[Record]:
    """Co-simulate the two FMUs with fmpy's SSP runner and yield the record in chunks.

    Parameters
    ----------
    gearset : GearSet
    duration, revolutions, sample_rate, coupling, antialias, chunk_samples
        As :func:`planetfmu.runs.batch.iter_simulation` (no ``start``: the FMUs
        start on the periodic steady state).
    inputs : InputSchedule, optional
        Must be constant (see the module docstring); default the gear set's
        operating point.
    fmu_dir : str or Path
        Where the FMUs are built (only if their sources or gear set changed);
        the SSP package is written elsewhere, into a private folder.
    progress : bool
        Accepted for the masters' common signature; fmpy's runner reports no
        progress, so no bar is shown.
    frame_size, step
        As :func:`planetfmu.masters.fmpy_master.iter_run`: K > 1 runs the
        frame FMUs at the step H = ``step`` and yields the record at K/H
        (:func:`_iter_frames` gives the alignment).

    Returns
    -------
    iterator of Record
        Samples 0..K-1 with anti-aliasing, 1..K-1 without (the module
        docstring says why).  fmpy's runner returns its whole table at once,
        so the chunks bound the records' size, not the run's memory.

    Raises
    ------
    InputError
        For invalid options, or inputs that change during the run.
    FmuError
        If an FMU refuses a call (with the messages the FMUs logged).
    """
    K = 1
    if frame_size != 1:
        K, H, sample_rate = frame_run_options(frame_size, step, sample_rate)
    elif step is not None:
        sample_rate = frame_run_options(1, step, sample_rate)[2]
    inputs, total, fs = prepare_run(
        gearset, duration=duration, revolutions=revolutions, sample_rate=sample_rate,
        coupling=coupling, inputs=inputs, chunk_samples=chunk_samples,
    )
    if not inputs.is_constant:
        raise InputError(
            "inputs must be constant for the ssp master: fmpy's SSP runner cannot drive the gearbox inputs "
            "during a run (use the fmpy or libcosim master for a schedule)"
        )
    if K > 1:
        yield from _iter_frames(gearset, coupling, antialias, fmu_dir, chunk_samples, inputs, total, fs, K, H)
        return
    built = build_fmus(gearset, fmu_dir)
    delay = _acquisition_delay(built.gearbox, antialias)
    speeds, torques = inputs.at(np.arange(total) / fs)
    private = Path(tempfile.mkdtemp(prefix="planetfmu_ssp_"))
    try:
        for fmu in (built.gearbox, built.sensor):
            shutil.copyfile(fmu, private / fmu.name)
        write_system_files(gearset, private, step_size=1.0 / fs, antialias=antialias)
        table = simulate_ssp_fmpy(
            private / f"PlanetaryChain_{coupling}.ssp",
            duration=(total + delay) / fs,
            step_size=1.0 / fs,
            start_values={"gearbox.input_speed": float(speeds[0]), "gearbox.input_torque": float(torques[0])},
        )
    finally:
        shutil.rmtree(private, ignore_errors=True)
    n = gearset.geometry.planets
    gearbox_names = ["carrier_angle"] + ChannelLayout(n).names + list(FIXED_FRAME)
    sensor_names = ["signal"] + [f"mf_{i}" for i in range(1, n + 1)]
    first_sample = max(0, 1 - delay)  # without the delay, sample 0 is not in the table
    for first in range(first_sample, total, chunk_samples):
        index = np.arange(first, min(first + chunk_samples, total))
        outputs = {name: table[f"gearbox.{name}"][index + delay - 1] for name in gearbox_names}
        outputs.update({name: table[f"sensor.{name}"][index + delay] for name in sensor_names})
        yield record_from_outputs(outputs, n, index, fs, speeds, torques)


def _iter_frames(gearset, coupling, antialias, fmu_dir, chunk_samples, inputs, total, fs, K, H) -> Iterator[Record]:
    """:func:`iter_run` on FMUs of frame size K > 1 at the step H (s); the record at fs = K/H.

    Row r of fmpy's table holds the gearbox frame of the step ending at
    t_{r+1} and the sensor frame made from the gearbox frame of the step
    ending at t_r.  Record sample i is frame sample j = i - 1 + D of the run
    (D = ``acquisition_delay_samples``): the step s = (j + K) // K, sample
    k = j % K of the gearbox's row s - 1 and of the sensor's row s.  Without
    the delay sample 0 (s = 0) is not in the table, as for K = 1.
    """
    built = build_fmus(gearset, fmu_dir, frame_size=K)
    delay = _acquisition_delay(built.gearbox, antialias, "acquisition_delay_samples")
    speeds, torques = inputs.at(np.arange(total) / fs)
    rows = (total - 2 + delay + K) // K + 1  # up to the sensor row of the last sample
    private = Path(tempfile.mkdtemp(prefix="planetfmu_ssp_"))
    try:
        for fmu in (built.gearbox, built.sensor):
            shutil.copyfile(fmu, private / fmu.name)
        write_system_files(gearset, private, step_size=H, antialias=antialias, frame_size=K)
        table = simulate_ssp_fmpy(
            private / f"PlanetaryChain_{coupling}_K{K}.ssp",
            duration=rows * H,
            step_size=H,
            start_values={"gearbox.input_speed": float(speeds[0]), "gearbox.input_torque": float(torques[0])},
        )
    finally:
        shutil.rmtree(private, ignore_errors=True)
    n = gearset.geometry.planets
    gearbox_names = ChannelLayout(n).names + ["carrier_angle_frame"] + list(FIXED_FRAME)
    sensor_names = ["signal"] + [f"mf_{i}" for i in range(1, n + 1)]

    def frame(component, name):  # (rows, K): row r, sample k + 1
        return np.column_stack([table[f"{component}.{name}[{k}]"] for k in range(1, K + 1)])

    gearbox = {name: frame("gearbox", name) for name in gearbox_names}
    sensor = {name: frame("sensor", name) for name in sensor_names}
    first_sample = max(0, 1 - delay)  # without the delay, sample 0 is not in the table
    for first in range(first_sample, total, chunk_samples):
        index = np.arange(first, min(first + chunk_samples, total))
        j = index - 1 + delay
        step_of, k = (j + K) // K, (j + K) % K
        outputs = {name: values[step_of - 1, k] for name, values in gearbox.items()}
        outputs.update({name: values[step_of, k] for name, values in sensor.items()})
        outputs["carrier_angle"] = outputs["carrier_angle_frame"]
        yield record_from_outputs(outputs, n, index, fs, speeds, torques)


def _acquisition_delay(gearbox_fmu: Path, antialias: bool, name: str = "acquisition_delay_steps") -> int:
    """The gearbox FMU's acquisition delay ``name`` after initialisation with ``antialias``."""
    probe = FmuInstance(gearbox_fmu, "gearbox_delay")
    try:
        probe.initialise({"antialias": bool(antialias)})
        return probe.integer(name)
    finally:
        probe.close()


def simulate_ssp_fmpy(
    ssp_path: str | Path, *, duration: float, step_size: float, start_values: Mapping[str, float] | None = None
) -> np.ndarray:
    """Run ``ssp_path`` with fmpy's SSP runner; returns its raw structured array.

    Parameters
    ----------
    ssp_path : str or Path
        An SSP package as :func:`planetfmu.fmi.system_files.write_system_files` writes.
    duration : float
        Run length (s): round(``duration``/``step_size``) rows come out.
    step_size : float
        Communication step (s).
    start_values : mapping of str to float, optional
        More start values, named ``<component>.<variable>`` (e.g.
        ``gearbox.input_speed`` in rad/s), set with the package's parameters.

    Returns
    -------
    ndarray (structured)
        Columns ``time`` and ``<component>.<connector>`` for every connector,
        e.g. ``sensor.signal`` (m/s^2) and ``gearbox.carrier_angle`` (rad);
        row j as the module docstring describes.

    Raises
    ------
    FmuError
        If an FMU refuses a call (with the messages the FMUs logged).
    """
    from fmpy.fmi1 import FMICallException
    from fmpy.ssp.simulation import simulate_ssp
    from fmpy.ssp.ssd import Parameter, read_ssv

    folder = Path(tempfile.mkdtemp(prefix="planetfmu_ssp_"))
    try:
        with zipfile.ZipFile(ssp_path) as archive:
            for component in _COMPONENTS:
                archive.extract(f"resources/{component}.ssv", folder)
        parameters = read_ssv(str(folder / "resources" / "gearbox.ssv"))
        for parameter in parameters.parameters:
            parameter.name = f"gearbox.{parameter.name}"  # fmpy matches "<component>.<variable>"
        for parameter in read_ssv(str(folder / "resources" / "sensor.ssv")).parameters:
            parameter.name = f"sensor.{parameter.name}"
            parameters.parameters.append(parameter)
    finally:
        shutil.rmtree(folder, ignore_errors=True)
    for parameter in parameters.parameters:
        if parameter.type == "Boolean":
            parameter.value = parameter.value.strip().lower() in ("true", "1")
    for name, value in (start_values or {}).items():
        parameters.parameters.append(Parameter(name=name, type="Real", value=float(value)))
    with collected_log(_COMPONENTS[0]) as gearbox_log, collected_log(_COMPONENTS[1]) as sensor_log:
        try:
            # The runner advances time by repeated addition: stop half a step early so
            # that exactly round(duration/step_size) rows come out.
            return simulate_ssp(
                str(ssp_path), stop_time=duration - step_size / 2, step_size=step_size, parameter_set=parameters
            )
        except FMICallException as error:
            detail = "; ".join(gearbox_log + sensor_log) or "no message logged"
            raise FmuError(f"fmpy's SSP runner: {error} {detail}") from None
