"""A run-up through the FMUs: the sun speed climbs in holds, and the mesh line of the transducer signal follows.

    python simulations/run_up.py [FIGURE.png]

The speed changes every ``hold`` seconds (a staircase), since every new speed
costs one modal decomposition of the model (about 5 ms here).  Each hold is
long enough (20 ms by default: 9 to 20 mesh cycles, a 50 Hz resolution) to
find the mesh line of the signal in its spectrum; the figure shows each
hold's spectrum, the kinematic mesh frequency Zr*f_c of its speed and the
line found.
"""

from __future__ import annotations

import math
import sys
from pathlib import Path

import numpy as np

from planetfmu.config import GearSet
from planetfmu.masters import cosimulate
from planetfmu.fmi.build import DEFAULT_FMU_DIR
from planetfmu.runs.inputs import InputSchedule
from planetfmu.dynamics.kinematics import carrier_speed

# Zero padding of each hold's spectrum: the peak is located to 1/16 of a bin.
PADDING = 16
# The mesh line is searched within +/-30 % of Zr*f_c: wide enough to hold the
# neighbouring holds' mesh frequencies, so a line that did not move is found
# where it stayed, and narrow enough to exclude the other mesh harmonics.
BAND = 0.3


def hold_spectrum(signal, sample_rate: float) -> tuple[np.ndarray, np.ndarray]:
    """Hann-windowed, zero-padded amplitude spectrum of one hold: frequency (Hz), amplitude (signal unit)."""
    x = np.asarray(signal, dtype=float)
    window = np.hanning(x.size + 1)[:-1]
    size = PADDING * x.size
    amplitude = 2 * np.abs(np.fft.rfft(x * window, size)) / window.sum()
    return np.fft.rfftfreq(size, 1 / sample_rate), amplitude


def mesh_lines(record, gearset: GearSet, starts: np.ndarray, hold: float) -> dict:
    """For each hold: the kinematic mesh frequency and the strongest signal line near it.

    Parameters
    ----------
    record : Record
        The run.
    gearset : GearSet
    starts : ndarray
        Start of each hold (s).
    hold : float
        Hold length (s).

    Returns
    -------
    dict
        ``start`` (s), ``sun_speed`` (rad/s), ``expected_hz`` (Zr*f_c of the
        hold's speed), ``measured_hz`` (the peak), ``resolution_hz`` (1/hold)
        as arrays over the holds, and ``spectra`` (per hold, the frequency and
        amplitude arrays of :func:`hold_spectrum`).
    """
    g = gearset.geometry
    speeds, expected, measured, spectra = [], [], [], []
    for start in starts:
        inside = (record.time >= start - 1e-12) & (record.time < start + hold - 1e-12)
        speed = float(record.input_speed[inside][0])
        f_mesh = g.ring_teeth * carrier_speed(gearset, speed) / (2 * math.pi)
        frequency, amplitude = hold_spectrum(record.signal[inside], record.sample_rate)
        near = np.abs(frequency - f_mesh) <= BAND * f_mesh
        speeds.append(speed)
        expected.append(f_mesh)
        measured.append(float(frequency[near][np.argmax(amplitude[near])]))
        spectra.append((frequency, amplitude))
    return {
        "start": np.asarray(starts, dtype=float),
        "sun_speed": np.array(speeds),
        "expected_hz": np.array(expected),
        "measured_hz": np.array(measured),
        "resolution_hz": 1.0 / hold,
        "spectra": spectra,
    }


def draw(lines: dict, hold: float, path) -> Path:
    """Write the figure: each hold's spectrum (dB) over time, Zr*f_c and the line found."""
    from matplotlib.figure import Figure  # only the figure needs matplotlib

    frequency = np.linspace(0.0, 1.5 * lines["expected_hz"].max(), 600)
    # On one frequency grid, in case the last hold is shorter than the others.
    amplitude = np.array([np.interp(frequency, f, a) for f, a in lines["spectra"]])
    levels = 20 * np.log10(np.maximum(amplitude / amplitude.max(), 1e-12))
    edges = np.append(lines["start"], lines["start"][-1] + hold)
    centres = lines["start"] + hold / 2
    fig = Figure(figsize=(9.0, 5.0), dpi=120, layout="constrained")
    ax = fig.subplots()
    image = ax.pcolormesh(centres, frequency, levels.T, shading="nearest", cmap="viridis",
                          vmin=-60.0, vmax=0.0)
    ax.step(edges, np.append(lines["expected_hz"], lines["expected_hz"][-1]), where="post", color="white",
            ls="--", lw=1.0, label="Zr f_c of the commanded speed")
    ax.plot(centres, lines["measured_hz"], "o", color="red", ms=4, label="strongest line near it")
    ax.set_xlabel("time (s)")
    ax.set_ylabel("frequency (Hz)")
    ax.set_title("Run-up through the FMUs: the mesh line of the transducer signal follows the speed")
    ax.legend(loc="upper left", fontsize="small")
    fig.colorbar(image, ax=ax, label="amplitude (dB re the largest)")
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path)
    return path


def run(*, start_rpm=1000.0, end_rpm=2183.6, duration=0.4, hold=0.02, fmu_dir=DEFAULT_FMU_DIR, gearset=None,
        figure=None) -> dict:
    """Run the staircase through the FMUs and find the mesh line in every hold.

    Parameters
    ----------
    start_rpm, end_rpm : float
        Sun speed of the first hold and the end of the ramp the holds sample (rpm).
    duration : float
        Record length (s).
    hold : float
        Length of each speed hold (s).
    fmu_dir : str or Path
        Where the FMUs are (built if missing or stale).
    gearset : GearSet, optional
        Default the paper's Table 1.
    figure : str or Path, optional
        Write the figure of :func:`draw` there.

    Returns
    -------
    dict
        ``record``; ``commanded_carrier_speed`` and ``recorded_carrier_speed``
        (from the carrier angle) per sample (rad/s); ``holds`` (:func:`mesh_lines`);
        ``figure`` (Path or None).
    """
    gearset = gearset or GearSet()
    starts = np.arange(0.0, duration - 1e-12, hold)
    rpm = start_rpm + (end_rpm - start_rpm) * starts / duration
    speeds = rpm * 2 * math.pi / 60
    inputs = InputSchedule(starts, speeds, np.full(starts.size, gearset.operation.input_torque))
    record = cosimulate(gearset, fmu_dir=fmu_dir, duration=duration, inputs=inputs)
    recorded = np.gradient(record.carrier_angle, record.time)
    commanded = np.array([carrier_speed(gearset, s) for s in record.input_speed])
    holds = mesh_lines(record, gearset, starts, hold)
    path = draw(holds, hold, figure) if figure is not None else None
    return {
        "record": record,
        "commanded_carrier_speed": commanded,
        "recorded_carrier_speed": recorded,
        "holds": holds,
        "figure": path,
    }


if __name__ == "__main__":
    result = run(figure=sys.argv[1] if len(sys.argv) > 1 else "results/run_up.png")
    holds = result["holds"]
    for start, expected, measured in zip(holds["start"], holds["expected_hz"], holds["measured_hz"]):
        print(f"t = {start:6.3f} s: Zr*f_c = {expected:7.1f} Hz, mesh line at {measured:7.1f} Hz")
    print(f"figure: {result['figure']}")
