"""Figures of a drivetrain run: speeds and torques over time, and the vibration with its spectrogram.

Read from the run's files (drivetrain.csv, vibration.csv), so they can be
redrawn from a finished or a stopped run.  Imported only where matplotlib is
wanted (the CLI's ``drivetrain`` and study scripts).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
from matplotlib.figure import Figure

from ..config import GearSet
from ..dynamics.kinematics import carrier_speed
from ..masters.drivetrain_scenario import DrivetrainScenario
from ..signals.orders import spectrogram
from .figures import DPI

__all__ = ["draw_drivetrain", "read_table"]


def read_table(path) -> dict[str, np.ndarray]:
    """A CSV file of this project (a header line, numbers) by column."""
    path = Path(path)
    header, _, body = path.read_text(encoding="utf-8").partition("\n")
    columns = header.split(",")
    if not body.strip():  # a run stopped before its first row: the columns, empty
        return {name: np.zeros(0) for name in columns}
    data = np.loadtxt(path, delimiter=",", skiprows=1, ndmin=2)
    return dict(zip(columns, data.T))


def draw_drivetrain(gearset: GearSet, scenario: DrivetrainScenario, out_dir) -> list[Path]:
    """Write drivetrain.png and vibration.png into ``out_dir`` from its CSV files; returns their paths."""
    out_dir = Path(out_dir)
    table = read_table(out_dir / "drivetrain.csv")
    written = []
    if table["time"].size:
        written.append(_drivetrain_figure(gearset, table, out_dir / "drivetrain.png"))
    vibration = read_table(out_dir / "vibration.csv")
    if vibration["time"].size >= 64:
        written.append(_vibration_figure(scenario, vibration, out_dir / "vibration.png"))
    return written


def _drivetrain_figure(gearset: GearSet, table: dict, path: Path) -> Path:
    figure = Figure(figsize=(9.0, 6.5), dpi=DPI)
    speeds, torques = figure.subplots(2, 1, sharex=True)
    t = table["time"]
    ratio = carrier_speed(gearset, 1.0)
    speeds.plot(t, table["speed_command"], "k--", lw=0.9, label="speed command (sun)")
    speeds.plot(t, table["motor_speed"], lw=1.0, label="motor = sun")
    speeds.plot(t, table["carrier_speed"] / ratio, lw=1.0, label="carrier, referred to the sun")
    speeds.plot(t, table["load_speed"] / ratio, lw=1.0, label="load, referred to the sun")
    speeds.set_ylabel("speed (rad/s)")
    speeds.legend(loc="lower right", fontsize=8)
    speeds.set_title("Drivetrain: motor -> gearbox -> shaft -> load")
    torques.plot(t, table["sun_torque"], lw=1.0, label="sun_torque (gearbox input)")
    torques.plot(t, table["ring_torque"], lw=1.0, label="ring_torque (housing)")
    torques.plot(t, table["shaft_torque"], lw=1.0, label="shaft torque (gearbox load_torque)")
    torques.plot(t, table["load_torque"], "--", lw=0.9, label="load machine's torque")
    torques.plot(t, table["motor_torque"], ":", lw=0.9, label="motor torque")
    torques.set_ylabel("torque (N*m)")
    torques.set_xlabel("time (s)")
    torques.legend(loc="upper left", fontsize=8)
    for ax in (speeds, torques):
        ax.grid(True, alpha=0.3)
    figure.tight_layout()
    figure.savefig(path)
    return path


def _vibration_figure(scenario: DrivetrainScenario, vibration: dict, path: Path) -> Path:
    figure = Figure(figsize=(9.0, 6.5), dpi=DPI)
    trace, spectra = figure.subplots(2, 1, sharex=True)
    t, signal = vibration["time"], vibration["signal"]
    fs = scenario.frame_size / scenario.step
    trace.plot(t, signal, lw=0.4)
    trace.set_ylabel("sensor signal (m/s^2)")
    trace.set_title(f"Ring sensor at {fs / 1000:g} kHz")
    window = min(0.05, 0.25 * (t[-1] - t[0]))
    spec = spectrogram(signal, fs, window_duration=window, max_frequency=min(fs / 2, 6000.0), start_time=float(t[0]))
    level = 20 * np.log10(np.maximum(spec.amplitude.T, 1e-12 * max(spec.amplitude.max(), 1e-300)))
    top = level.max()
    mesh = spectra.pcolormesh(spec.time, spec.frequency, level, shading="auto", vmin=top - 60, vmax=top, cmap="viridis")
    figure.colorbar(mesh, ax=spectra, label="dB")
    spectra.set_ylabel("frequency (Hz)")
    spectra.set_xlabel("time (s)")
    figure.tight_layout()
    figure.savefig(path)
    return path
