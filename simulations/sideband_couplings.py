"""Both sensor couplings through the FMUs: which sideband lines survive, and how far down the rest are.

    python simulations/sideband_couplings.py
"""

from __future__ import annotations

import math

from planetfmu.config import GearSet
from planetfmu.masters import cosimulate
from planetfmu.fmi.build import DEFAULT_FMU_DIR
from planetfmu.dynamics.kinematics import kinematics
from planetfmu.signals.spectrum import amplitude_spectrum, sideband_lines

RULES = {"paper": "paper_rule", "per-planet": "per_planet_rule"}


def run(*, revolutions=16.0, harmonics=(1, 2, 3), orders=12, fmu_dir=DEFAULT_FMU_DIR, gearset=None) -> dict:
    """Run both couplings through the FMUs and measure how far the disallowed sideband lines are down.

    Parameters
    ----------
    revolutions : float
        Record length in carrier revolutions (-); the spectrum uses the whole ones.
    harmonics : tuple of int
        Mesh harmonics k analysed.
    orders : int
        Largest |m| of the lines k*f_mesh + m*f_c.
    fmu_dir : str or Path
        Where the FMUs are (built if missing or stale).
    gearset : GearSet, optional
        Default the paper's Table 1.

    Returns
    -------
    dict
        Per coupling (``paper``, ``per-planet``): ``lines`` (list of
        :class:`~planetfmu.signals.spectrum.Line`) and ``forbidden_margin_db``
        (harmonic -> strongest line the coupling's rule forbids over the
        strongest it allows, dB).
    """
    gearset = gearset or GearSet()
    kin = kinematics(gearset)
    g = gearset.geometry
    out = {}
    for coupling, rule in RULES.items():
        record = cosimulate(gearset, fmu_dir=fmu_dir, revolutions=revolutions, coupling=coupling)
        spectrum = amplitude_spectrum(record.signal, record.sample_rate, kin.carrier_frequency_hz)
        lines = sideband_lines(
            spectrum,
            mesh_frequency=kin.mesh_frequency_hz,
            carrier_frequency=kin.carrier_frequency_hz,
            ring_teeth=g.ring_teeth,
            planets=g.planets,
            harmonics=harmonics,
            orders=orders,
        )
        margins = {}
        for k in harmonics:
            allowed = max(l.amplitude for l in lines if l.harmonic == k and getattr(l, rule))
            other = max(l.amplitude for l in lines if l.harmonic == k and not getattr(l, rule))
            margins[k] = 20 * math.log10(other / allowed)
        out[coupling] = {"lines": lines, "forbidden_margin_db": margins}
    return out


if __name__ == "__main__":
    for coupling, result in run().items():
        print(coupling)
        for line in result["lines"]:
            if line.level_db > -80:
                print(f"  {line.frequency_hz:9.2f} Hz  {line.label:18s} {line.level_db:7.1f} dB")
        print("  worst disallowed line per harmonic (dB):", {k: round(v, 1) for k, v in result["forbidden_margin_db"].items()})
