"""Run-out and transmission error through the FMUs: which lines they add to the transducer signal.

    python simulations/manufacturing_errors.py [--revolutions R]

The paper's gear set under the fmpy master: healthy, a sun run-out, a carrier
run-out and a transmission error (docs/faults.md, 'Manufacturing errors: run-out
and transmission error').  Cyclic symmetry forbids the even mesh harmonics in
the paper's coupling; both run-outs bring them back, the sun's shifted by its
turn relative to the carrier (k*f_mesh +- (f_sun - f_c)), the carrier's at
k*f_mesh itself.  Prints each case's lines against the healthy mesh line.
"""

from __future__ import annotations

import argparse
import dataclasses

import numpy as np

from planetfmu.config import Errors, GearSet
from planetfmu.dynamics.kinematics import carrier_speed, mesh_frequency
from planetfmu.fmi.build import DEFAULT_FMU_DIR
from planetfmu.masters import cosimulate

CASES = {
    "healthy": Errors(),
    "sun run-out 10 um": Errors(sun_eccentricity=10e-6),
    "carrier run-out 10 um": Errors(carrier_eccentricity=10e-6),
    "transmission error 1 um": Errors(sun_planet_transmission_error=(1e-6,) * 4, ring_planet_transmission_error=(1e-6,) * 4),
}


def line_level(signal: np.ndarray, sample_rate: float, frequency: float) -> float:
    """Amplitude of the line nearest ``frequency`` (Hz) in ``signal``: Hann-windowed, peak within +-2 bins (signal units)."""
    window = np.hanning(signal.size)
    spectrum = np.abs(np.fft.rfft(signal * window)) * 2 / window.sum()
    frequencies = np.fft.rfftfreq(signal.size, 1 / sample_rate)
    k = int(np.argmin(np.abs(frequencies - frequency)))
    return float(spectrum[max(k - 2, 0) : k + 3].max())


def lines(gearset: GearSet) -> dict:
    """The frequencies (Hz) this study measures: f_mesh, 2*f_mesh and 2*f_mesh + (f_sun - f_c)."""
    speed = gearset.operation.input_speed
    omega_c = carrier_speed(gearset, speed)
    f_mesh = mesh_frequency(gearset, omega_c)
    relative = (speed - omega_c) / (2 * np.pi)
    return {"mesh": f_mesh, "second harmonic": 2 * f_mesh, "second harmonic + sun turn": 2 * f_mesh + relative}


def run(*, revolutions: float = 8.0, fmu_dir=DEFAULT_FMU_DIR, gearset: GearSet | None = None, cases=None) -> dict:
    """Run each case through the FMUs and measure its lines.

    Parameters
    ----------
    revolutions : float
        Carrier revolutions per case (-).
    fmu_dir : str or Path
        Where the FMUs are (built if missing or stale).
    gearset : GearSet, optional
        Default the paper's Table 1; each case replaces its errors.
    cases : dict, optional
        Name -> :class:`Errors`; default :data:`CASES`.

    Returns
    -------
    dict
        ``frequencies`` (Hz, :func:`lines`) and, per case, each line's level in dB
        re the healthy case's mesh line.
    """
    gearset = gearset or GearSet()
    cases = CASES if cases is None else cases
    frequencies = lines(gearset)
    levels = {}
    reference = None
    for name, errors in {"healthy": Errors(), **cases}.items():
        record = cosimulate(dataclasses.replace(gearset, errors=errors), fmu_dir=fmu_dir, revolutions=revolutions)
        rate = 1.0 / (record.time[1] - record.time[0])
        amplitudes = {line: line_level(record.signal, rate, f) for line, f in frequencies.items()}
        reference = reference or amplitudes["mesh"]
        levels[name] = {line: 20 * np.log10(a / reference) for line, a in amplitudes.items()}
    return {"frequencies": frequencies, "levels": levels}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--revolutions", type=float, default=8.0, help="carrier revolutions per case (default 8)")
    args = parser.parse_args()
    result = run(revolutions=args.revolutions)
    names = list(result["frequencies"])
    print("case".ljust(26) + "".join(f"{n} ({result['frequencies'][n]:.1f} Hz)".rjust(42) for n in names))
    for case, levels in result["levels"].items():
        print(case.ljust(26) + "".join(f"{levels[n]:8.1f} dB".rjust(42) for n in names))


if __name__ == "__main__":
    main()
