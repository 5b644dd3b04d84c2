"""The drivetrain run: build its FMUs and system files, run one master, write the files and figures.

:func:`prepare` builds the five FMUs (the gearbox and sensor with the run's
frame size, the Motor, Shaft and Load components) and states every
instance's start values; :func:`write_system` writes the drivetrain's OSP
system structure and SSP package beside the FMUs
(:mod:`planetfmu.fmi.drivetrain_files`); :func:`run` runs the scenario under
fmpy (:mod:`.drivetrain_fmpy`) or libcosim (:mod:`.drivetrain_libcosim`)
into ``DIR``: drivetrain.csv, vibration.csv and summary.json
(:mod:`.drivetrain_record`).
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

from ..config import GearSet
from ..errors import InputError
from ..fmi.build import DEFAULT_FMU_DIR, build_fmus
from ..fmi.build_drivetrain import build_drivetrain_fmus
from ..fmi.drivetrain_files import drivetrain_osp_structure, drivetrain_ssd, write_drivetrain_package
from ..fmi.drivetrain_variables import drivetrain_variables
from ..fmi.osp import write_model_descriptions
from ..fmi.variables import FRAME_CODES, WINDOW_CODES, gearbox_variables, sensor_variables
from .chain import parameters as parameter_starts
from .drivetrain_record import DrivetrainWiring
from .drivetrain_scenario import (
    INSTANCES, MASTER_INPUTS, PORT_CONNECTIONS, DrivetrainScenario, flange_connections, vibration_connections,
)

__all__ = ["MASTERS", "DrivetrainSetup", "prepare", "write_system", "run"]

MASTERS = ("fmpy", "libcosim")
_FAN_LAW = 2  # the Load FMU's torque_law code of the fan law c*w^2


@dataclass(frozen=True)
class DrivetrainSetup:
    """The built FMUs of a drivetrain run and every instance's start values.

    Attributes
    ----------
    fmus : dict
        Instance -> FMU path.
    start_values : dict
        Instance -> {variable: value}: parameters and the inputs' initial values.
    """

    fmus: dict
    start_values: dict


def _specs(gearset: GearSet, frame_size: int) -> dict:
    return {
        "motor": drivetrain_variables("Motor"),
        "gearbox": gearbox_variables(gearset, frame_size),
        "shaft": drivetrain_variables("Shaft"),
        "load": drivetrain_variables("Load"),
        "sensor": sensor_variables(gearset, frame_size),
    }


def prepare(gearset: GearSet, scenario: DrivetrainScenario, fmu_dir=DEFAULT_FMU_DIR, *, force: bool = False) -> DrivetrainSetup:
    """Build (if changed) the five FMUs into ``fmu_dir`` and state the start values of the run.

    The drivetrain starts at rest: every speed and torque 0, the gearbox
    loaded at its carrier (``input_torque`` 0), the load a fan law that takes
    the nominal load at the target speed.
    """
    built = build_fmus(gearset, fmu_dir, force=force, frame_size=scenario.frame_size)
    # libcosim finds an FMU's OSP model description by its model name, the same for every frame size:
    # describe the run's.
    write_model_descriptions(fmu_dir, ("PlanetaryGearbox", "RingSensor"), gearset, scenario.frame_size)
    components = {name: path for name, (path, _) in build_drivetrain_fmus(fmu_dir, force=force).items()}
    fmus = {"motor": components["Motor"], "gearbox": built.gearbox, "shaft": components["Shaft"],
            "load": components["Load"], "sensor": built.sensor}
    specs = _specs(gearset, scenario.frame_size)
    params = {name: parameter_starts(specs[name]) for name in INSTANCES}
    params["gearbox"]["antialias"] = bool(scenario.antialias)
    params["sensor"]["window"] = WINDOW_CODES[gearset.sensor.window]
    params["sensor"]["frame"] = FRAME_CODES[gearset.sensor.frame]
    params["motor"]["initial_speed"] = 0.0
    params["load"].update(initial_speed=0.0, torque_law=_FAN_LAW, fan_coefficient=scenario.fan_coefficient(gearset))
    inputs = {
        "motor": {"speed_command": 0.0, "load_torque": 0.0},
        "gearbox": {"input_speed": 0.0, "input_torque": 0.0, "load_torque": 0.0},
        "shaft": {"speed_a": 0.0, "speed_b": 0.0},
        "load": {"shaft_torque": 0.0, "external_torque": 0.0},
        "sensor": {},
    }
    start = {name: {**params[name], **inputs[name]} for name in INSTANCES}
    return DrivetrainSetup(fmus, start)


def _connections(gearset: GearSet, scenario: DrivetrainScenario):
    return flange_connections(), vibration_connections(scenario.coupling, gearset.geometry.planets, scenario.frame_size)


def osp_structure(gearset: GearSet, scenario: DrivetrainScenario, setup: DrivetrainSetup, *, absolute: bool) -> bytes:
    """The drivetrain's OspSystemStructure: flanges by port, frames by variable (sources absolute or file names)."""
    _, frames = _connections(gearset, scenario)
    sources = {name: str(Path(path).resolve()) if absolute else Path(path).name for name, path in setup.fmus.items()}
    return drivetrain_osp_structure(sources, setup.start_values, scenario.step, PORT_CONNECTIONS, frames)


def write_system(gearset: GearSet, scenario: DrivetrainScenario, setup: DrivetrainSetup, fmu_dir) -> list[Path]:
    """Write ``OspSystemStructure_drivetrain_K<K>.xml`` and ``Drivetrain_K<K>.ssp`` into ``fmu_dir``; returns their paths."""
    fmu_dir = Path(fmu_dir)
    suffix = f"_K{scenario.frame_size}"
    osp = fmu_dir / f"OspSystemStructure_drivetrain{suffix}.xml"
    osp.write_bytes(osp_structure(gearset, scenario, setup, absolute=False))
    flanges, frames = _connections(gearset, scenario)
    wiring = DrivetrainWiring(gearset, scenario)
    driven = set(MASTER_INPUTS)
    connectors = {name: [(v, "output") for v in wiring.outputs[name]] for name in INSTANCES}
    for name in INSTANCES:  # the master's inputs stay out: unconnected (fmpy's SSP runner fails on such a connector)
        connectors[name] += [(v, "input") for v in wiring.inputs[name] if (name, v) not in driven]
    ssd = drivetrain_ssd({name: Path(path).name for name, path in setup.fmus.items()}, flanges + frames, connectors)
    ssp = write_drivetrain_package(fmu_dir / f"Drivetrain{suffix}.ssp", setup.fmus, ssd, ssp_start_values(gearset, scenario, setup))
    return [osp, ssp]


def ssp_start_values(gearset: GearSet, scenario: DrivetrainScenario, setup: DrivetrainSetup) -> dict:
    """Each instance's start values in the SSP package: the run's, with the speed command at its target.

    Without a master the package runs the command as a step from rest to the
    target speed (the Motor's torque limit makes it a ramp) at the nominal fan
    load; the gearbox is loaded at its carrier (``input_torque`` 0).
    """
    values = {name: dict(setup.start_values[name]) for name in INSTANCES}
    values["motor"]["speed_command"] = scenario.sun_speed(gearset)
    return values


def run(gearset: GearSet, scenario: DrivetrainScenario, out_dir, *, master: str = "fmpy", fmu_dir=DEFAULT_FMU_DIR,
        progress: bool = False) -> dict:
    """Run the drivetrain scenario under ``master`` and write its files into ``out_dir``.

    The figures come from :func:`planetfmu.reports.drivetrain_figures.draw_drivetrain`
    (the CLI draws them).

    Returns
    -------
    dict
        The summary written to ``out_dir``/summary.json.

    Raises
    ------
    InputError
        For an unknown master, or libcosimpy missing for libcosim.
    ConfigError, InputError
        If the gear set cannot run at the scenario's start (checked before any FMU starts).
    """
    if master not in MASTERS:
        raise InputError(f"master must be one of {', '.join(MASTERS)}, got {master!r}")
    from ..dynamics.engine import Engine

    Engine(gearset, input_speed=0.0, input_torque=0.0)  # the start at rest, judged before libcosim could end the process
    setup = prepare(gearset, scenario, fmu_dir)
    if master == "fmpy":
        from .drivetrain_fmpy import run as run_master

        data = run_master(gearset, scenario, setup.fmus, setup.start_values, out_dir, progress=progress)
    else:
        from .drivetrain_libcosim import run as run_master

        data = run_master(gearset, scenario, osp_structure(gearset, scenario, setup, absolute=True), out_dir,
                          progress=progress)
    return data
