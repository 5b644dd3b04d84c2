"""Command-line interface: ``planetfmu info|modes|stability|simulate|sidebands|paper|faults|...``.

Bad input ends with exit status 2 and one readable line on stderr, never a
traceback.  Output piped into a reader that stops early (``| head``) ends
quietly with status 0.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import signal
import sys
import threading
from dataclasses import asdict
from pathlib import Path

# Only what every command needs is imported here (no scipy): each command
# imports its own machinery, so `planetfmu info` starts fast.
from .config import RPM, load_config
from .dynamics.kinematics import carrier_speed, kinematics
from .errors import ConfigError, FmuError, InputError
from .fmi import DEFAULT_FMU_DIR
from .masters import MASTERS
from .runs.defaults import DEFAULT_SAMPLE_RATE
from .signals.couplings import COUPLINGS
from .signals.tooth_periods import MEMBERS

__all__ = ["main", "main_exit"]

FMI_VERSIONS = ("2", "3")  # --fmi-version of build-fmus and cosim


class UsageError(Exception):
    """A command-line usage problem (exit 2)."""


class _Parser(argparse.ArgumentParser):
    def error(self, message):  # one line instead of usage + message
        raise UsageError(f"{message} (see '{self.prog} --help')")


def _parser() -> argparse.ArgumentParser:
    parser = _Parser(prog="planetfmu", description="Planetary gearbox vibration (Lin & Parker model, Graja et al. sensor model).")
    sub = parser.add_subparsers(dest="command", required=True, parser_class=_Parser)

    def config_option(p):
        p.add_argument("--config", metavar="F", help="gear set TOML file (default: the paper's Table 1)")

    p = sub.add_parser("info", help="kinematic frequencies and ratio")
    config_option(p)
    p.add_argument("--json", action="store_true", help="print JSON")

    p = sub.add_parser("modes", help="natural frequencies at mean mesh stiffness")
    config_option(p)
    p.add_argument("--speed-rpm", type=float, default=0.0, metavar="X", help="sun (input) speed in rpm (default 0)")
    p.add_argument("--json", action="store_true", help="print JSON")

    p = sub.add_parser("stability", help="largest Floquet multiplier over a speed range, and predicted resonance zones")
    config_option(p)
    p.add_argument("--rpm-range", nargs=2, type=float, metavar=("A", "B"),
                   help="sun speed range in rpm, 0 < A < B (default 0.1x to 3x the operating point)")
    p.add_argument("--points", type=int, default=200, metavar="N", help="speeds from A to B (default 200)")
    p.add_argument("--json", action="store_true", help="print one JSON object")
    p.add_argument("--plot", metavar="FILE.png", help="also draw the chart into a PNG file")

    def run_options(p):
        length = p.add_mutually_exclusive_group()
        length.add_argument("--revolutions", type=float, metavar="R", help="carrier revolutions (default 16)")
        length.add_argument("--duration", type=float, metavar="S", help="record length in s")
        p.add_argument("--sample-rate", type=float, metavar="HZ", help="sample rate in Hz (default 50000)")
        p.add_argument("--coupling", choices=COUPLINGS, default="paper", help="what eq. (3) modulates (default paper)")
        p.add_argument("--no-antialias", action="store_true", help="plain point samples instead of anti-aliased acquisition")
        p.add_argument("--input-file", metavar="CSV", help="time,input_speed (rad/s),input_torque (N*m) held from each row on")
        p.add_argument("--out", required=True, metavar="FILE.csv|FILE.npz",
                       help="output record: .csv (text) or .npz (numpy, faster, with the run's metadata)")

    p = sub.add_parser("simulate", help="run the model (library) and write a record (.csv or .npz)")
    config_option(p)
    run_options(p)
    p.add_argument("--interpolate", choices=("hold", "linear"), default="hold",
                   help="input file rows held until the next (default) or linear between rows "
                        "(the speed ramps with the exact mesh phase)")
    p.add_argument("--exact-speed", action="store_true",
                   help="decompose the model at every distinct input speed (slow when it changes often) "
                        "instead of interpolating between speed nodes while it changes")
    p.add_argument("--no-fixed-frame", action="store_true",
                   help="leave out ring_acc_fixed_x/y (the ring's acceleration in the fixed frame): "
                        "a run with acquisition then takes about 27 %% less time; every other column is the same")

    p = sub.add_parser("sidebands", help="line table k*f_mesh + m*f_c of a recorded signal")
    p.add_argument("record", metavar="FILE.csv|FILE.npz", help="record written by 'planetfmu simulate' or 'cosim'")
    config_option(p)
    p.add_argument("--harmonics", default="1,2,3", metavar="K,K", help="mesh harmonics (default 1,2,3)")
    p.add_argument("--orders", type=int, default=12, metavar="M", help="largest |m| (default 12)")
    p.add_argument("--column", default="signal", help="column to analyse (default signal)")
    p.add_argument("--out", metavar="TABLE.csv", help="also write the table as CSV")

    def fmi_version_option(p, text):
        p.add_argument("--fmi-version", choices=FMI_VERSIONS, default="2", metavar="{2,3}", help=text)

    p = sub.add_parser("cosim", help="run the FMUs under a co-simulation master and write a record (.csv or .npz)")
    config_option(p)
    run_options(p)
    p.add_argument("--fmu-dir", default=str(DEFAULT_FMU_DIR), metavar="DIR", help="where the FMUs are built (default build/fmus)")
    p.add_argument("--master", choices=MASTERS, default="fmpy",
                   help="co-simulation engine (default fmpy); ssp (fmpy's SSP runner) takes constant inputs only")
    p.add_argument("--frame-size", type=int, default=1, metavar="K",
                   help="samples per communication step: run the FMUs built with --frame-size K (default 1)")
    p.add_argument("--step", type=float, metavar="H",
                   help="communication step in s; the record's sample rate is then K/H (default K/--sample-rate)")
    fmi_version_option(p, "run the FMI 2.0 FMUs (default) or the FMI 3.0 ones (*_fmi3.fmu; --master fmpy only)")

    p = sub.add_parser("build-fmus", help="build PlanetaryGearbox.fmu and RingSensor.fmu")
    config_option(p)
    p.add_argument("--out", default=str(DEFAULT_FMU_DIR), metavar="DIR", help="output folder (default build/fmus)")
    p.add_argument("--force", action="store_true", help="rebuild even if nothing changed")
    p.add_argument("--system", action="store_true", help="also write OspSystemStructure_*.xml and PlanetaryChain_*.ssp")
    p.add_argument("--sample-rate", type=float, metavar="HZ",
                   help="sample rate the system files' step gives, K/step (default 50000)")
    p.add_argument("--no-antialias", action="store_true", help="system files set the gearbox's antialias to false")
    p.add_argument("--frame-size", type=int, metavar="K",
                   help="samples per communication step, fixed at build (default 1: scalar outputs; 50 with --drivetrain)")
    p.add_argument("--step", type=float, metavar="H",
                   help="communication step the system files state, in s (default K/--sample-rate)")
    fmi_version_option(p, "2 (default): FMI 2.0 with pythonfmu; 3: FMI 3.0 with pythonfmu3, *_fmi3.fmu, frames as arrays")

    p.add_argument("--drivetrain", action="store_true",
                   help="also build the Motor, Shaft and Load FMUs and write the drivetrain's "
                        "OspSystemStructure_drivetrain_K<K>.xml and Drivetrain_K<K>.ssp (K = --frame-size)")

    p = sub.add_parser("drivetrain", help="run the five-FMU drivetrain (motor, gearbox, shaft, load, sensor) from rest "
                                          "through a load step; write its CSV files, summary.json and figures")
    config_option(p)
    p.add_argument("--master", choices=("fmpy", "libcosim"), default="fmpy", help="co-simulation engine (default fmpy)")
    p.add_argument("--duration", type=float, metavar="S", help="simulated time in s (default 6)")
    p.add_argument("--step", type=float, metavar="H", help="communication step in s (default 0.001)")
    p.add_argument("--frame-size", type=int, metavar="K", help="vibration samples per step (default 50: 50 kHz at 1 ms)")
    p.add_argument("--ramp-time", type=float, metavar="S", help="the speed command's ramp from rest, s (default 2)")
    p.add_argument("--target-rpm", type=float, metavar="RPM", help="sun speed commanded after the ramp (default the config's)")
    p.add_argument("--load-step-time", type=float, metavar="S", help="when the load steps, s (default 4)")
    p.add_argument("--load-step", type=float, metavar="F", help="the step, a fraction of the nominal load (default 0.2)")
    p.add_argument("--fmu-dir", default=str(DEFAULT_FMU_DIR), metavar="DIR", help="where the FMUs are built (default build/fmus)")
    p.add_argument("--out", required=True, metavar="DIR", help="output folder: drivetrain.csv, vibration.csv, summary.json, figures")
    p.add_argument("--no-antialias", action="store_true", help="point samples of the vibration instead of the acquisition")
    p.add_argument("--no-figures", action="store_true", help="skip the PNG figures")
    p.add_argument("--progress", action="store_true", help="show a progress bar")

    p = sub.add_parser("analyze", help="order, envelope and synchronous-average diagnostics of a record, with fault frequencies")
    p.add_argument("record", metavar="FILE.csv|FILE.npz", help="record written by 'planetfmu simulate' or 'cosim'")
    config_option(p)
    p.add_argument("--orders", action="store_true", help="spectrum over carrier orders (resampled on the carrier angle)")
    p.add_argument("--envelope", nargs=2, type=float, metavar=("LOW", "HIGH"),
                   help="envelope spectrum of the signal band-passed to LOW-HIGH Hz (0 < LOW < HIGH < fs/2)")
    p.add_argument("--tsa", choices=MEMBERS,
                   help="synchronous average over the member's period (sun, planet: its revolution relative to the "
                        "carrier; carrier: one revolution; hunting: the sun-planet hunting period)")
    p.add_argument("--reference", metavar="HEALTHY", help="healthy record of the same gear set and sample rate: the residual")
    p.add_argument("--column", default="signal", help="column to analyse (default signal)")
    p.add_argument("--plot", metavar="OUT.png", help="also draw the analyses into a PNG file")
    p.add_argument("--json", action="store_true", help="print one JSON object")

    p = sub.add_parser("paper", help="reproduce the paper's figures and Table 3 through the FMUs")
    config_option(p)
    p.add_argument("--out", default="results", metavar="DIR", help="output folder (default results)")
    p.add_argument("--fmu-dir", default=str(DEFAULT_FMU_DIR), metavar="DIR", help="where the FMUs are built (default build/fmus)")
    p.add_argument("--library", action="store_true", help="run the library directly instead of the FMUs")

    p = sub.add_parser("faults", help="fault study through the FMUs: healthy, cracked sun, planet and ring tooth")
    config_option(p)
    p.add_argument("--out", default="results/faults", metavar="DIR", help="output folder (default results/faults)")
    p.add_argument("--fmu-dir", default="build/faults", metavar="DIR",
                   help="where each case's FMUs are built, one folder per case (default build/faults)")
    p.add_argument("--severity", type=float, default=0.3, metavar="X", help="each crack's stiffness loss, 0 < X < 1 (default 0.3)")
    p.add_argument("--library", action="store_true", help="run the library directly instead of the FMUs")

    p = sub.add_parser("sweep", help="a labelled dataset on Dask: a plan's records into one Zarr store (docs/datasets.md)")
    p.add_argument("plan", metavar="PLAN.toml", help="sweep plan: [base], [run], [grid], [random], [noise]")
    p.add_argument("--out", required=True, metavar="DATASET.zarr", help="the store; rerun to resume it")
    p.add_argument("--scheduler", metavar="ADDRESS", help="a running Dask scheduler, tcp://HOST:8786 (default: a local cluster)")
    p.add_argument("--workers", type=int, metavar="N", help="local cluster worker processes (default: the core count)")
    return parser


def _info(args) -> None:
    gearset = load_config(args.config)
    kin = kinematics(gearset)
    if args.json:
        values = asdict(kin)
        print(json.dumps({key: value if math.isfinite(value) else None for key, value in values.items()}))
        return
    print(f"sun frequency          {kin.sun_frequency_hz:10.4f} Hz")
    print(f"carrier frequency      {kin.carrier_frequency_hz:10.4f} Hz")
    print(f"mesh frequency         {kin.mesh_frequency_hz:10.4f} Hz")
    print(f"planet-pass frequency  {kin.planet_pass_frequency_hz:10.4f} Hz")
    print(f"ratio (carrier/sun)    {kin.ratio:10.5f}")
    print(f"sun fault frequency    {kin.sun_fault_frequency_hz:10.4f} Hz")
    print(f"planet fault frequency {kin.planet_fault_frequency_hz:10.4f} Hz (one flank)")
    print(f"ring fault frequency   {kin.ring_fault_frequency_hz:10.4f} Hz")
    print(f"hunting period         {kin.hunting_period_s:10.4f} s")


def _modes(args) -> None:
    gearset = load_config(args.config)
    if not math.isfinite(args.speed_rpm) or args.speed_rpm < 0:
        raise InputError(f"--speed-rpm must be a finite number >= 0, got {args.speed_rpm!r}")
    from .dynamics.modes import natural_modes

    modes = natural_modes(gearset, carrier_speed(gearset, args.speed_rpm * RPM))
    if args.json:
        print(json.dumps({"modes": [asdict(m) for m in modes]}))
        return
    print(f"{'frequency (Hz)':>15}  {'type':<13} multiplicity")
    for mode in modes:
        print(f"{mode.frequency_hz:15.2f}  {mode.type:<13} {mode.multiplicity}")


_MAX_POINTS = 100_000  # a chart of more speeds takes hours (~15 ms each)


def _plot_path(value: str | None) -> Path | None:
    """``--plot`` as a Path (None if not given), checked before any work: a .png in a folder that exists."""
    if not value:
        return None
    plot = Path(value)
    if plot.suffix.lower() != ".png":
        raise InputError(f"--plot must name a .png file, got {value!r}")
    if not plot.parent.exists():
        raise InputError(f"--plot: folder {str(plot.parent)!r} does not exist")
    return plot


def _stability(args) -> None:
    from .dynamics.stability import stability_chart

    gearset = load_config(args.config)
    operating = gearset.operation.input_speed / RPM
    if args.rpm_range is None:
        if operating <= 0:
            raise InputError("--rpm-range is needed: the default range (0.1x to 3x the operating point) is empty at 0 rpm")
        low, high = 0.1 * operating, 3.0 * operating
    else:
        low, high = args.rpm_range
        if not (math.isfinite(low) and math.isfinite(high) and 0 < low < high):
            raise InputError(f"--rpm-range must be two finite speeds 0 < A < B in rpm, got {low!r} {high!r}")
    if not 2 <= args.points <= _MAX_POINTS:
        raise InputError(f"--points must be an integer from 2 to {_MAX_POINTS}, got {args.points}")
    plot = _plot_path(args.plot)
    import numpy as np

    chart = stability_chart(gearset, np.linspace(low, high, args.points) * RPM, progress=True)
    intervals = [[a / RPM, b / RPM] for a, b in chart.unstable_intervals()]
    if plot is not None:
        from .reports.stability_chart import draw_stability_chart

        draw_stability_chart(chart, operating_rpm=operating if low <= operating <= high else None).save(plot)
    if args.json:
        print(json.dumps({**chart.as_dict(), "unstable_intervals_rpm": intervals, "operating_rpm": operating}))
        return
    print("Largest |Floquet multiplier| per mesh cycle of the free vibration (stable below 1; docs/stability.md)")
    print(f"{'rpm':>10}  {'multiplier':>12}  stable")
    for rpm, rho, ok in zip(chart.rpm, chart.multipliers, chart.stable):
        print(f"{rpm:10.2f}  {rho:12.6f}  {'yes' if ok else 'no'}")
    listed = ", ".join(f"{a:.6g}-{b:.6g}" for a, b in intervals) if intervals else "none"
    print(f"unstable (rpm): {listed}")
    print(f"predicted zones (first order; h = mesh harmonic; {len(chart.zones)} in range):")
    print(f"{'rpm':>10}  {'+-rpm':>7}  {'kind':<11}  {'h':>2}  {'modes':<48} opens")
    for zone in chart.zones:
        modes = " + ".join(f"{m.frequency_hz:.1f} Hz {m.type}" for m in zone.modes)
        print(f"{zone.rpm:10.2f}  {zone.half_width / RPM:7.2f}  {zone.kind:<11}  {zone.harmonic:>2}  {modes:<48} {'yes' if zone.opens else 'no'}")
    if plot is not None:
        print(f"wrote {plot}")


def _run_to_csv(args, runner, **extra) -> None:
    """Run and write the record to ``--out``; the extension (.csv or .npz) chooses the format."""
    from .runs.batch import DEFAULT_REVOLUTIONS, record_length
    from .runs.inputs import InputSchedule
    from .runs.record_io import record_format, record_metadata, write_record

    if args.sample_rate is None:
        args.sample_rate = DEFAULT_SAMPLE_RATE
    out = Path(args.out)
    record_format(out, "--out")  # an unknown extension is refused before the run
    gearset = load_config(args.config)
    interpolation = getattr(args, "interpolate", "hold")
    if interpolation != "hold" and not args.input_file:
        raise InputError("--interpolate linear needs an --input-file")
    inputs = InputSchedule.from_csv(args.input_file, gearset, interpolation) if args.input_file else None
    options = dict(
        duration=args.duration,
        revolutions=args.revolutions,
        sample_rate=args.sample_rate,
        inputs=inputs,
    )
    total = record_length(gearset, **options)
    if out.parent and not out.parent.exists():
        raise InputError(f"--out: folder {str(out.parent)!r} does not exist")
    antialias = not args.no_antialias
    metadata = record_metadata(
        gearset,
        sample_rate=args.sample_rate,
        coupling=args.coupling,
        antialias=antialias,
        duration=args.duration,
        revolutions=(args.revolutions or DEFAULT_REVOLUTIONS) if args.duration is None else None,
        runner=extra.get("master", "library"),
        input_file=args.input_file,
        frame_size=extra.get("frame_size", 1),
        communication_step=extra.get("step"),
        exact_speed=extra.get("exact_speed", False),
        input_interpolation=interpolation,
    )
    chunks = runner(gearset, coupling=args.coupling, antialias=antialias, progress=True, **options, **extra)
    rows = write_record(out, chunks, metadata, option="--out")
    print(f"wrote {rows} samples ({total / args.sample_rate:.4g} s) to {out}")


def _simulate(args) -> None:
    from .runs.batch import iter_simulation

    _run_to_csv(args, iter_simulation, exact_speed=args.exact_speed, fixed_frame=not args.no_fixed_frame)


def _cosim(args) -> None:
    from .masters import iter_cosimulation

    extra = {}
    if args.frame_size != 1 or args.step is not None:
        if args.frame_size < 1:
            raise InputError(f"--frame-size must be an integer >= 1 (samples per step), got {args.frame_size}")
        if args.step is not None:
            if not (math.isfinite(args.step) and args.step > 0):
                raise InputError(f"--step must be a finite number > 0 s, got {args.step!r}")
            rate = args.frame_size / args.step
            if args.sample_rate is not None and abs(args.sample_rate - rate) > 1e-9 * rate:
                raise InputError(
                    f"--sample-rate must be --frame-size/--step = {rate:g} Hz when --step is given, got {args.sample_rate:g}"
                )
            args.sample_rate = rate  # the record's rate, K samples per step
        extra = dict(frame_size=args.frame_size, step=args.step)
    runner = iter_cosimulation
    if args.fmi_version == "3":
        if args.master != "fmpy":
            why = ("libcosim (libcosimpy 0.0.6) has no FMI 3.0 support" if args.master == "libcosim"
                   else "fmpy's SSP runner runs the FMI 2.0 SSP packages of build-fmus --system only")
            raise InputError(f"--master {args.master} cannot run FMI 3.0 FMUs: {why}; use --master fmpy with --fmi-version 3")
        from .masters.fmi3_master import iter_run

        def runner(gearset, master, **options):  # noqa: ARG001 - the master is fmpy
            return iter_run(gearset, **options)

        extra["master"] = "fmpy-fmi3"  # the record's runner
        _run_to_csv(args, runner, fmu_dir=args.fmu_dir, **extra)
        return
    _run_to_csv(args, runner, fmu_dir=args.fmu_dir, master=args.master, **extra)


def _build_fmus(args) -> None:
    from .fmi.build import build_fmus
    from .fmi.system_files import check_nanosecond_step, write_system_files

    gearset = load_config(args.config)
    # Options that only the system files use are refused without --system, not ignored.
    if not (args.system or args.drivetrain) and (args.step is not None or args.sample_rate is not None or args.no_antialias):
        raise InputError("--step, --sample-rate and --no-antialias set the system files: give them with --system or --drivetrain")
    if args.frame_size is None:
        args.frame_size = 50 if args.drivetrain else 1
    drivetrain = _drivetrain_build_scenario(args) if args.drivetrain else None  # judged before anything is built
    if args.step is not None and args.sample_rate is not None:
        raise InputError("give either --step (the communication step) or --sample-rate, not both")
    if args.fmi_version == "3" and args.system:
        raise InputError(
            "--system writes OSP/SSP files for the FMI 2.0 FMUs (libcosim 0.0.6 has no FMI 3.0 support): "
            "give --system without --fmi-version 3"
        )
    if args.sample_rate is None:
        args.sample_rate = DEFAULT_SAMPLE_RATE
    if args.fmi_version == "3":
        from .fmi.build_fmi3 import build_fmus_fmi3 as build_fmus
    built = build_fmus(gearset, args.out, force=args.force, frame_size=args.frame_size)
    for path in (built.gearbox, built.sensor):
        state = "built" if path.stem in built.rebuilt else "up to date"
        print(f"{path} ({state})")
    if drivetrain is not None:
        _build_drivetrain(gearset, drivetrain, args)
    if args.system:
        if args.step is not None:
            if not (math.isfinite(args.step) and args.step > 0):
                raise InputError(f"--step must be a finite number > 0 s, got {args.step!r}")
            rate = 1.0 / args.step  # the communication rate
        elif not (math.isfinite(args.sample_rate) and args.sample_rate > 0):
            raise InputError(f"--sample-rate must be a finite number > 0 Hz, got {args.sample_rate!r}")
        else:
            rate = args.sample_rate / args.frame_size
        step = check_nanosecond_step(rate) * 1e-9
        for path in write_system_files(
            gearset, args.out, step_size=step, antialias=not args.no_antialias, frame_size=args.frame_size
        ):
            print(path)


def _drivetrain_build_scenario(args):
    """The drivetrain scenario ``build-fmus --drivetrain`` writes the system files for (options checked)."""
    from .masters.drivetrain_scenario import DrivetrainScenario

    if args.fmi_version == "3":
        raise InputError("--drivetrain builds FMI 2.0 FMUs (libcosim 0.0.6 has no FMI 3.0 support): drop --fmi-version 3")
    if args.sample_rate is not None:
        raise InputError("--sample-rate sets the chain's system files (--system); the drivetrain's step is --step")
    return DrivetrainScenario.with_options(
        frame_size=args.frame_size, step=args.step, antialias=False if args.no_antialias else None
    )


def _build_drivetrain(gearset, scenario, args) -> None:
    from .masters.drivetrain import prepare, write_system

    setup = prepare(gearset, scenario, args.out, force=args.force)
    for path in (setup.fmus["motor"], setup.fmus["shaft"], setup.fmus["load"]):
        print(path)
    for path in write_system(gearset, scenario, setup, args.out):
        print(path)


def _drivetrain(args) -> int:
    from .masters.drivetrain import run
    from .masters.drivetrain_scenario import DrivetrainScenario

    gearset = load_config(args.config)
    if args.target_rpm is not None and not (math.isfinite(args.target_rpm) and args.target_rpm >= 0):
        raise InputError(f"--target-rpm must be a finite number >= 0 rpm, got {args.target_rpm!r}")
    target = None if args.target_rpm is None else args.target_rpm * RPM
    scenario = DrivetrainScenario.with_options(
        duration=args.duration, step=args.step, frame_size=args.frame_size, ramp_time=args.ramp_time,
        target_speed=target, load_step_time=args.load_step_time, load_step=args.load_step,
        antialias=False if args.no_antialias else None,
    )
    data = run(gearset, scenario, args.out, master=args.master, fmu_dir=args.fmu_dir, progress=args.progress)
    if not args.no_figures:
        from .reports.drivetrain_figures import draw_drivetrain

        draw_drivetrain(gearset, scenario, args.out)
    steady = data.get("steady") or {}
    print(json.dumps({key: data[key] for key in ("master", "completed", "simulated_time_s", "wall_time_s",
                                                  "real_time_factor")} | {"power_ratio": steady.get("power_ratio")}))
    if data["error"]:
        raise FmuError(data["error"])
    return 0


def _parse_harmonics(text: str) -> list[int]:
    try:
        values = [int(part) for part in text.split(",") if part.strip()]
    except ValueError:
        raise InputError(f"--harmonics must be comma-separated integers, got {text!r}") from None
    if not values or any(v < 1 for v in values):
        raise InputError(f"--harmonics must be integers >= 1, got {text!r}")
    return values


def _sidebands(args) -> None:
    harmonics = _parse_harmonics(args.harmonics)
    from .config import gearset_from_dict
    from .runs.csv_io import write_rows_csv
    from .runs.record_io import read_record
    from .signals.spectrum import LINE_COLUMNS, amplitude_spectrum, lines_to_rows, sideband_lines

    gearset = load_config(args.config) if args.config or not str(args.record).lower().endswith(".npz") else None
    record = read_record(args.record, required=("time", "carrier_angle", args.column), option="record")
    columns = record.columns
    time, angle = columns["time"], columns["carrier_angle"]
    if time.size < 3:
        raise InputError(f"{args.record!r} holds too few samples")
    if gearset is None:  # an .npz without --config: the record's own gear set
        stored = record.metadata.get("gearset")
        if not isinstance(stored, dict):
            raise InputError(f"{args.record!r}: its metadata holds no gear set ('gearset'); give --config")
        gearset = gearset_from_dict(stored)
    # The sample rate from the .npz metadata, or from a CSV's time column; f_c
    # from the record itself (its mean carrier speed), so a file made at
    # another speed than the config's is analysed correctly.
    sample_rate = record.sample_rate
    f_carrier = (angle[-1] - angle[0]) / (time[-1] - time[0]) / (2 * math.pi)
    g = gearset.geometry
    spectrum = amplitude_spectrum(columns[args.column], sample_rate, f_carrier)
    lines = sideband_lines(
        spectrum,
        mesh_frequency=g.ring_teeth * f_carrier,
        carrier_frequency=f_carrier,
        ring_teeth=g.ring_teeth,
        planets=g.planets,
        harmonics=harmonics,
        orders=args.orders,
    )
    print(f"f_c = {f_carrier:.4f} Hz, f_mesh = {g.ring_teeth * f_carrier:.3f} Hz, {spectrum.revolutions} revolutions")
    print(f"{'frequency (Hz)':>15}  {'line':<20} {'amplitude':>12} {'level (dB)':>10}  paper  per-planet")
    for line in lines:
        level = f"{line.level_db:10.1f}" if math.isfinite(line.level_db) else f"{'-inf':>10}"
        print(
            f"{line.frequency_hz:15.2f}  {line.label:<20} {line.amplitude:12.5g} {level}  "
            f"{'yes' if line.paper_rule else 'no':<5}  {'yes' if line.per_planet_rule else 'no'}"
        )
    if args.out:
        write_rows_csv(args.out, lines_to_rows(lines), LINE_COLUMNS)


def _analyze(args) -> None:
    from .reports.diagnostics import analyze, load_analysis_record

    plot = _plot_path(args.plot)
    # Without an analysis named, the order spectrum (the fault frequencies are always listed).
    orders = args.orders or not (args.envelope or args.tsa or args.reference)
    record = load_analysis_record(args.record, config=args.config, column=args.column, option="record")
    reference = None
    if args.reference:
        # The reference is checked against the record's gear set, never given one by --config.
        reference = load_analysis_record(args.reference, column=args.column, option="--reference",
                                         default=record.gearset)
    diagnosis = analyze(record, orders=orders, envelope=args.envelope, tsa=args.tsa, reference=reference)
    if plot is not None:
        from .reports.diagnostics_figure import draw_diagnosis

        draw_diagnosis(diagnosis).save(plot)
    result = diagnosis.to_json()
    if args.json:
        print(json.dumps(result))
        return
    _print_diagnosis(result)
    if plot is not None:
        print(f"wrote {plot}")


def _print_diagnosis(result: dict) -> None:
    faults = result["fault_frequencies"]
    print(f"{result['record']}: {result['samples']} samples at {result['sample_rate_hz']:g} Hz, "
          f"{result['carrier_revolutions']:.4g} carrier revolutions, mean f_c {faults['carrier_frequency_hz']:.4f} Hz")
    print(f"fault frequencies (Hz): sun {faults['sun_fault_frequency_hz']:.4f}, planet {faults['planet_fault_frequency_hz']:.4f}, "
          f"ring {faults['ring_fault_frequency_hz']:.4f}; mesh {faults['mesh_frequency_hz']:.3f}; "
          f"hunting period {faults['hunting_period_s']:.6g} s ({faults['hunting_period_revolutions']:.6g} revolutions)")
    for key, title in (("orders", "order spectrum"), ("envelope", "envelope spectrum"),
                       ("envelope_orders", "envelope over carrier orders")):
        if key not in result:
            continue
        print(f"{title}: main peaks")
        print(f"{'order':>10}  {'frequency (Hz)':>14}  {'amplitude':>12}  {'level (dB)':>10}")
        for peak in result[key]["peaks"]:
            print(f"{peak['order']:10.3f}  {peak['frequency_hz']:14.3f}  {peak['amplitude']:12.5g}  {peak['level_db']:10.1f}")
    if "tsa" in result:
        tsa = result["tsa"]
        print(f"synchronous average ({tsa['member']}): {tsa['periods']} periods of {tsa['period_revolutions']:.6g} "
              f"revolutions ({tsa['period_s']:.6g} s), {tsa['samples_per_period']} samples each, RMS {tsa['average_rms']:.5g}")
    if "reference" in result:
        ref = result["reference"]
        relative = ref["relative_rms"]
        print(f"residual against {ref['record']}: RMS {ref['residual_rms']:.5g} "
              f"({'-' if relative is None else f'{relative:.4g}'} of the reference's), peak {ref['residual_peak']:.5g}")


def _paper(args) -> None:
    from .reports.paper import run_paper

    gearset = load_config(args.config)
    if args.library:
        result = run_paper(args.out, gearset, progress=True)
    else:
        from .masters import cosimulate

        def through_fmus(gs, **options):
            return cosimulate(gs, fmu_dir=args.fmu_dir, **options)

        source = "the FMUs PlanetaryGearbox and RingSensor under the fmpy master (planetfmu cosim)"
        result = run_paper(args.out, gearset, progress=True, runner=through_fmus, source=source)
    print(f"wrote {len(result['figures'])} figures, {result['table']} and {result['report']}")


def _faults(args) -> None:
    out = Path(args.out)
    if out.exists() and not out.is_dir():
        raise InputError(f"--out {args.out!r} is a file, not a folder")
    if not (math.isfinite(args.severity) and 0 < args.severity < 1):
        raise InputError(f"--severity must be a number with 0 < X < 1, got {args.severity!r}")
    gearset = load_config(args.config)
    if gearset.faults:
        raise InputError(f"--config {args.config!r} holds [[fault]] tables: the fault study adds its own faults")
    from .reports.fault_study import fmu_runner, run_fault_study

    options = {}
    if not args.library:
        options = dict(runner=fmu_runner(args.fmu_dir),
                       source="the FMUs PlanetaryGearbox and RingSensor (frames of 50 samples per 1 ms step) "
                              "under the fmpy master, built per case into " + str(Path(args.fmu_dir) / "<case>"))
    result = run_fault_study(out, gearset, severity=args.severity, progress=True, **options)
    print(f"wrote {len(result['figures'])} figures and {result['report']}")


def _sweep(args) -> int:
    from .sweep.driver import sweep_command

    summary = sweep_command(args.plan, args.out, scheduler=args.scheduler, workers=args.workers)
    return 1 if summary.failed else 0  # a script sees failed records (the summary lists them; the store keeps them)


_COMMANDS = {
    "info": _info,
    "modes": _modes,
    "stability": _stability,
    "simulate": _simulate,
    "cosim": _cosim,
    "build-fmus": _build_fmus,
    "sidebands": _sidebands,
    "paper": _paper,
    "analyze": _analyze,
    "faults": _faults,
    "sweep": _sweep,
    "drivetrain": _drivetrain,
}


def _terminated(signum, frame):
    # A `kill` (SIGTERM) unwinds like Ctrl-C, so writers remove their temporary files.
    raise SystemExit(128 + signum)


def main(argv: list[str] | None = None) -> int:
    """Run the CLI; returns the exit status (0 ok, 1 a sweep with failed records, 2 bad input, 130 interrupted; 143 on SIGTERM)."""
    previous = None
    if threading.current_thread() is threading.main_thread():
        previous = signal.signal(signal.SIGTERM, _terminated)
    try:
        return _main(argv)
    finally:
        if previous is not None:
            signal.signal(signal.SIGTERM, previous)


def _main(argv: list[str] | None) -> int:
    try:
        args = _parser().parse_args(argv)
        status = _COMMANDS[args.command](args) or 0
        sys.stdout.flush()  # a reader that stopped early shows here, inside the handlers below
    # BrokenPipeError subclasses OSError, so it must be caught first.
    except BrokenPipeError:
        # Output piped into e.g. `head`: stop quietly, like other CLI tools.
        _discard_stdout()
        return 0
    except (UsageError, ConfigError, InputError) as error:
        print(f"planetfmu: error: {error}", file=sys.stderr)
        return 2
    except OSError as error:  # a folder or file the user named cannot be used
        where = f" {error.filename!r}" if getattr(error, "filename", None) else ""
        print(f"planetfmu: error: cannot use{where}: {error.strerror or error}", file=sys.stderr)
        return 2
    except FmuError as error:  # an FMU call failed; the message holds the FMU's log
        print(f"planetfmu: error: {error}".replace("\n", " "), file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("planetfmu: interrupted", file=sys.stderr)
        return 130
    return status


def _discard_stdout() -> None:
    """Point stdout at the null device, so the interpreter's final flush cannot fail again."""
    try:
        null = os.open(os.devnull, os.O_WRONLY)
        os.dup2(null, sys.stdout.fileno())
    except (OSError, ValueError, AttributeError):  # no file descriptor (stdout replaced, e.g. by a test)
        sys.stdout = open(os.devnull, "w")


def main_exit() -> None:
    """Console-script entry point."""
    sys.exit(main())


if __name__ == "__main__":
    main_exit()
