"""A run-up through the FMUs: the sun speed ramps, the mesh harmonics sweep across the natural frequencies.

    python simulations/run_up.py [--duration S] [--spectrogram FILE.png] [--order-map FILE.png] ...

The fmpy master drives the frame FMUs (50 samples per 1 ms communication
step: a 50 kHz record) with a sun speed that ramps linearly from 10 % to
100 % of the gear set's operating speed over 10 s, changing at every
communication step.  The script writes two figures:

* a spectrogram of the transducer signal, time against frequency, with the
  natural frequencies (``planetfmu modes``) as horizontal lines and the mesh
  harmonics k*Zr*f_c(t) as rising curves;
* an order map over the carrier's orders against the sun speed, where the
  mesh harmonics are the horizontal lines at orders k*Zr and a natural
  frequency f_n is the curve f_n/f_c, with the tracked mesh orders beneath.

Where a mesh harmonic meets a mode it excites and the sensor sees (the
paper coupling sees the ring's translation: translational modes, excited
by harmonics 1 and 3 of the paper's set), the response peaks.  The script
prints each crossing, the frequency at which the tracked harmonic peaked
and the run time.
"""

from __future__ import annotations

import argparse
import math
import sys
import time as clock
from pathlib import Path

import numpy as np

from planetfmu.config import GearSet
from planetfmu.dynamics.kinematics import carrier_speed
from planetfmu.dynamics.modes import natural_modes
from planetfmu.errors import InputError
from planetfmu.fmi.build import DEFAULT_FMU_DIR
from planetfmu.masters import cosimulate
from planetfmu.runs.inputs import InputSchedule
from planetfmu.signals.orders import parabolic_peak, resample_to_angle, ridge, spectrogram

HARMONICS = (1, 2, 3)
# Segment of the tracked mesh orders, in carrier revolutions.  The paper
# coupling's sidebands sit N = 4 orders from each mesh order (docs/model.md,
# 'Sidebands'); a Hann window of R revolutions has zeros at multiples of 1/R
# from 2/R on, so R = 1/2 rejects the sidebands at +/-4 and +/-8 exactly and
# is the shortest segment (the finest speed resolution) that does.
TRACK_REVOLUTIONS = 0.5
# Order map segments: one revolution resolves every order (1 order apart).
MAP_REVOLUTIONS = 1.0
# Spectrogram window (s): 50 ms is 20 Hz resolution, and long enough that the
# mesh line's sidebands (N*f_c = 43 Hz apart at full speed) separate from it.
WINDOW = 0.05
# A tracked harmonic's peak is searched within +/-5 % of a crossing: wider than
# the half-power bandwidth of the modes (2*zeta = b*omega_n: 1.6 % at 500 Hz,
# 2.8 % at 900 Hz with b = 5e-6 s) and the gyroscopic split (about +/-1 %),
# narrower than the gap to the next mode (the closest visible pairs are 30 % apart).
PEAK_BAND = 0.05


def ramp_schedule(gearset: GearSet, *, start_fraction: float, end_fraction: float, duration: float,
                  step: float) -> InputSchedule:
    """A sun-speed ramp sampled once per communication step.

    Row m starts at the communication point t_m = m*step and holds the
    ramp's speed at the middle of step m, t_m + step/2, so the carrier angle
    follows the continuous ramp to second order in the step.  The master
    samples the schedule at k/fs, an ulp either side of t_m;
    :meth:`~planetfmu.runs.inputs.InputSchedule.at` gives an instant that
    close before a row that row.

    Parameters
    ----------
    gearset : GearSet
        Supplies the operating speed (100 %) and the torque, held.
    start_fraction, end_fraction : float
        Sun speed at t = 0 and t = ``duration`` as fractions of the operating speed (-).
    duration : float
        Ramp length (s).
    step : float
        Communication step (s).

    Returns
    -------
    InputSchedule

    Raises
    ------
    InputError
        If a fraction is negative, the duration or step is not positive, or
        the duration holds fewer than two steps.
    """
    for name, value in (("duration", duration), ("step", step)):
        if not (isinstance(value, (int, float)) and math.isfinite(value) and value > 0):
            raise InputError(f"{name} must be a finite number > 0 s, got {value!r}")
    for name, value in (("start_fraction", start_fraction), ("end_fraction", end_fraction)):
        if not (isinstance(value, (int, float)) and math.isfinite(value) and value >= 0):
            raise InputError(f"{name} must be a finite number >= 0, got {value!r}")
    steps = int(round(duration / step))
    if steps < 2:
        raise InputError(f"duration ({duration!r} s) must hold at least two steps of {step!r} s")
    points = np.arange(steps) * step
    full = gearset.operation.input_speed
    speed = full * (start_fraction + (end_fraction - start_fraction) * (points + step / 2) / duration)
    return InputSchedule(points, speed, np.full(steps, gearset.operation.input_torque))


def ramp_carrier_frequency(gearset: GearSet, start_fraction: float, end_fraction: float, duration: float, t):
    """Carrier rotation frequency f_c (Hz) of the continuous ramp at instants ``t`` (s)."""
    sun = gearset.operation.input_speed * (start_fraction + (end_fraction - start_fraction) * np.asarray(t) / duration)
    return carrier_speed(gearset, sun) / (2 * math.pi)


def resonance_peaks(tracks: dict, crossings) -> list[dict]:
    """For each visible crossing: where the tracked harmonic peaked near it.

    Parameters
    ----------
    tracks : dict
        Harmonic k -> OrderTrack of order k*Zr.
    crossings : sequence of Crossing
        :func:`planetfmu.reports.run_up.resonance_crossings`; only the visible ones are looked at.

    Returns
    -------
    list of dict
        ``harmonic``, ``mode`` (Mode), ``natural_hz``, ``peak_hz`` (the
        harmonic's frequency at the largest tracked amplitude within
        +/-PEAK_BAND of the natural frequency, refined by
        :func:`planetfmu.signals.orders.parabolic_peak`), ``peak_amplitude``
        and ``edge_amplitude`` (the largest at the ends of that band), or
        ``peak_hz`` None if the run does not cover the band.
    """
    out = []
    for crossing in crossings:
        if not crossing.visible:
            continue
        track = tracks[crossing.harmonic]
        f = track.frequency
        fn = crossing.mode.frequency_hz
        inside = np.flatnonzero(np.abs(f - fn) <= PEAK_BAND * fn)
        row = {"harmonic": crossing.harmonic, "mode": crossing.mode, "natural_hz": fn, "peak_hz": None,
               "peak_amplitude": None, "edge_amplitude": None}
        a = track.amplitude
        i = int(inside[np.argmax(a[inside])]) if inside.size else 0
        # A maximum only if it is not where the band or the record ends.
        if inside.size >= 3 and inside[0] < i < inside[-1]:
            # Segments are uniform in angle, nearly uniform in frequency over three of them.
            peak = f[i] + parabolic_peak(a, i) * (f[i + 1] - f[i - 1]) / 2
            row.update(peak_hz=float(peak), peak_amplitude=float(a[i]),
                       edge_amplitude=float(max(a[inside[0]], a[inside[-1]])))
        out.append(row)
    return out


def run(*, duration: float = 10.0, start_fraction: float = 0.1, end_fraction: float = 1.0, frame_size: int = 50,
        step: float = 1e-3, fmu_dir=DEFAULT_FMU_DIR, gearset: GearSet | None = None, spectrogram_path=None,
        order_map_path=None, window: float = WINDOW, progress: bool = False, record=None) -> dict:
    """Run the ramp through the FMUs and analyse it.

    Parameters
    ----------
    duration : float
        Ramp and record length (s).
    start_fraction, end_fraction : float
        Sun speed at the start and the end as fractions of the operating speed (-).
    frame_size : int
        Samples per communication step K (-); the record comes at K/step.
    step : float
        Communication step H (s); the speed changes at every one.
    fmu_dir : str or Path
        Where the FMUs are (built if missing or stale).
    gearset : GearSet, optional
        Default the paper's Table 1.
    spectrogram_path, order_map_path : str or Path, optional
        Write the figures there (PNG).
    window : float
        Spectrogram window (s).
    progress : bool
        Show the master's progress bar.
    record : Record, optional
        Analyse this record of the same ramp instead of running the FMUs.

    Returns
    -------
    dict
        ``record``; ``inputs`` (the InputSchedule); ``seconds`` (co-simulation
        wall time, s; None when ``record`` was given); ``modes`` (stationary natural modes); ``spectrogram``;
        ``mesh_ridge`` (the strongest line within +/-10 % of Zr*f_c(t) in each
        spectrogram segment, :class:`~planetfmu.signals.orders.Ridge`);
        ``order_map``; ``tracks`` (harmonic -> OrderTrack of order k*Zr);
        ``crossings`` (:func:`planetfmu.reports.run_up.resonance_crossings`);
        ``peaks`` (:func:`resonance_peaks`); ``figures`` (paths written);
        ``drawn`` (``"spectrogram"``, ``"order_map"`` -> the
        :class:`~planetfmu.reports.figures.PaperFigure` written).
    """
    from planetfmu.reports.run_up import order_map_figure, resonance_crossings, spectrogram_figure

    gearset = gearset or GearSet()
    zr = gearset.geometry.ring_teeth
    inputs = ramp_schedule(gearset, start_fraction=start_fraction, end_fraction=end_fraction, duration=duration,
                           step=step)
    seconds = None
    if record is None:
        started = clock.perf_counter()
        record = cosimulate(gearset, fmu_dir=fmu_dir, duration=duration, inputs=inputs, frame_size=frame_size,
                            step=step, progress=progress)
        seconds = clock.perf_counter() - started
    fs = record.sample_rate
    fc_of = lambda t: ramp_carrier_frequency(gearset, start_fraction, end_fraction, duration, t)  # noqa: E731
    top = 1.15 * max(HARMONICS) * zr * float(fc_of(duration))
    spectra = spectrogram(record.signal, fs, window_duration=window, overlap=0.75, padding=4,
                          max_frequency=min(top, fs / 2), start_time=float(record.time[0]))
    mesh = ridge(spectra, zr * fc_of(spectra.time), band=0.1)
    by_angle = resample_to_angle(record.time, record.carrier_angle, record.signal)  # once for all below
    orders = by_angle.order_map(revolutions=MAP_REVOLUTIONS, overlap=0.9, max_order=1.15 * max(HARMONICS) * zr)
    tracks = {k: by_angle.order_track(k * zr, revolutions=TRACK_REVOLUTIONS, overlap=0.9) for k in HARMONICS}
    modes = natural_modes(gearset)
    crossings = resonance_crossings(gearset, modes, (float(fc_of(0.0)), float(fc_of(duration))), HARMONICS)
    peaks = resonance_peaks(tracks, crossings)
    figures, drawn = [], {}
    if spectrogram_path is not None:
        t_line = np.linspace(record.time[0], record.time[-1], 200)
        figure = spectrogram_figure(spectra, modes=modes, mesh_time=t_line, mesh_frequency=zr * fc_of(t_line),
                                    harmonics=HARMONICS)
        figures.append(_save(figure, spectrogram_path))
        drawn["spectrogram"] = figure
    if order_map_path is not None:
        ratio = gearset.geometry.sun_teeth / (gearset.geometry.sun_teeth + gearset.geometry.ring_teeth)
        figure = order_map_figure(orders, modes=modes, mesh_order=zr, harmonics=HARMONICS,
                                  speed_scale=60 / ratio, speed_label="sun speed (rpm)",
                                  tracks=list(tracks.values()))
        figures.append(_save(figure, order_map_path))
        drawn["order_map"] = figure
    return {
        "record": record,
        "inputs": inputs,
        "seconds": seconds,
        "modes": modes,
        "spectrogram": spectra,
        "mesh_ridge": mesh,
        "order_map": orders,
        "tracks": tracks,
        "crossings": crossings,
        "peaks": peaks,
        "figures": figures,
        "drawn": drawn,
    }


def _save(figure, path) -> Path:
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    figure.save(path)
    return path


def parse_args(argv=None) -> argparse.Namespace:
    parser = argparse.ArgumentParser(
        prog="run_up.py",
        description="Run-up through the FMUs (fmpy master, frame FMUs): the sun speed ramps linearly and "
        "changes every communication step; writes a spectrogram and an order map with the natural "
        "frequencies and the mesh harmonics drawn over.",
    )
    parser.add_argument("--duration", type=float, default=10.0, help="ramp length in s (default 10)")
    parser.add_argument("--start", type=float, default=0.1, metavar="FRACTION",
                        help="initial sun speed as a fraction of the operating speed (default 0.1)")
    parser.add_argument("--end", type=float, default=1.0, metavar="FRACTION",
                        help="final sun speed as a fraction of the operating speed (default 1.0)")
    parser.add_argument("--frame-size", type=int, default=50, metavar="K",
                        help="samples per communication step (default 50)")
    parser.add_argument("--step", type=float, default=1e-3, metavar="H",
                        help="communication step in s (default 0.001: with K = 50 a 50 kHz record)")
    parser.add_argument("--spectrogram", default="results/run_up_spectrogram.png", metavar="FILE.png",
                        help="spectrogram figure (default results/run_up_spectrogram.png)")
    parser.add_argument("--order-map", default="results/run_up_order_map.png", metavar="FILE.png",
                        help="order map figure (default results/run_up_order_map.png)")
    parser.add_argument("--fmu-dir", default=str(DEFAULT_FMU_DIR), metavar="DIR",
                        help=f"where the FMUs are built (default {DEFAULT_FMU_DIR})")
    parser.add_argument("--no-progress", action="store_true", help="no progress bar")
    return parser.parse_args(argv)


def main(argv=None) -> int:
    args = parse_args(argv)
    try:
        result = run(duration=args.duration, start_fraction=args.start, end_fraction=args.end,
                     frame_size=args.frame_size, step=args.step, fmu_dir=args.fmu_dir,
                     spectrogram_path=args.spectrogram, order_map_path=args.order_map,
                     progress=not args.no_progress)
    except (InputError, ValueError) as error:
        print(f"run_up.py: error: {error}", file=sys.stderr)
        return 2
    record, mesh = result["record"], result["mesh_ridge"]
    steps = int(round(args.duration / args.step))
    print(f"co-simulation: {record.time.size} samples at {record.sample_rate:.0f} Hz, {steps} steps, "
          f"{result['seconds']:.1f} s ({1e3 * result['seconds'] / steps:.1f} ms per step)")
    error = mesh.frequency - mesh.expected
    print(f"mesh line vs Zr*f_c(t): mean {np.mean(error):+.2f} Hz, largest |error| {np.max(np.abs(error)):.2f} Hz "
          f"over {error.size} spectrogram segments")
    for row in result["peaks"]:
        mode = row["mode"]
        if row["peak_hz"] is None:
            print(f"harmonic {row['harmonic']} x {mode.frequency_hz:7.1f} Hz {mode.type}: not covered by the run")
            continue
        print(f"harmonic {row['harmonic']} x {mode.frequency_hz:7.1f} Hz {mode.type}: tracked peak at "
              f"{row['peak_hz']:7.1f} Hz ({100 * (row['peak_hz'] / mode.frequency_hz - 1):+.2f} %), "
              f"{row['peak_amplitude'] / row['edge_amplitude']:.1f} x the band's edges")
    for path in result["figures"]:
        print(f"figure: {path}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
