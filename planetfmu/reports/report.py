"""The text outputs of the paper reproduction: ``table3.csv`` and ``report.md``.

Everything shown comes from :mod:`.analysis`; this module only formats it.
"""

from __future__ import annotations

import csv
import math
from dataclasses import asdict, fields
from pathlib import Path

from .analysis import (
    FRAME_HARMONICS,
    ORDERS,
    TABLE_HARMONICS,
    PaperAnalysis,
    Table3Row,
    attenuations,
    harmonic_rows,
    RC_COLOURS,
    level_db,
    mode_family,
    radius_factor,
    strong_orders,
    table3_rows,
)
__all__ = ["write_table3_csv", "markdown_report", "write_report", "markdown_table"]


def write_table3_csv(rows: list[Table3Row], path) -> Path:
    """Write the rows of :func:`~.analysis.table3_rows` as CSV (a line the paper lists not: empty paper column)."""
    path = Path(path)
    with path.open("w", newline="") as stream:
        writer = csv.DictWriter(stream, fieldnames=[f.name for f in fields(Table3Row)])
        writer.writeheader()
        for row in rows:
            values = asdict(row)
            if values["paper_frequency_hz"] is None:
                values["paper_frequency_hz"] = ""
            writer.writerow(values)
    return path


def markdown_table(header: list[str], rows: list[list]) -> str:
    """A GitHub-flavoured markdown table."""
    lines = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    lines += ["| " + " | ".join(str(cell) for cell in row) + " |" for row in rows]
    return "\n".join(lines)


def _line_table(analysis: PaperAnalysis, harmonics) -> str:
    """Lines allowed by either rule or listed by the paper, side by side with Graja et al., Table 3."""
    rows = [
        ["" if r.paper_frequency_hz is None else r.paper_frequency_hz, r.label, f"{r.simulated_frequency_hz:.1f}",
         f"{r.paper_coupling_amplitude:.3g}", f"{r.paper_coupling_level_db:.1f}",
         f"{r.per_planet_amplitude:.3g}", f"{r.per_planet_level_db:.1f}"]
        for r in table3_rows(analysis, harmonics)
        if r.paper_rule or r.per_planet_rule or r.paper_frequency_hz is not None
    ]
    header = ["paper (Hz)", "line", "simulated (Hz)", "paper coupling (m/s^2)", "paper coupling (dB)",
              "per-planet (m/s^2)", "per-planet (dB)"]
    return markdown_table(header, rows)


def _physics_section(analysis: PaperAnalysis) -> str:
    g, kin = analysis.gearset.geometry, analysis.kin
    harmonics = harmonic_rows(analysis)
    rows = [[h.harmonic, h.harmonic * h.sun_teeth - 1, h.harmonic * h.sun_teeth, h.harmonic * h.sun_teeth + 1,
             h.family, f"{h.ring:.3g}", f"{h.planet1:.3g}", f"{h.signal:.3g}"] for h in harmonics]
    table = markdown_table(["l", "l*Zs-1", "l*Zs", "l*Zs+1", "modes excited", "ring y acc. (m/s^2)",
                            "v_1 (m/s^2)", "paper-coupling signal (m/s^2)"], rows)
    family = mode_family(2, g.sun_teeth, g.planets)
    f2, f3 = 2 * kin.mesh_frequency_hz, 3 * kin.mesh_frequency_hz
    strongest2 = max(analysis.lines["paper"][2, m].amplitude for m in range(-ORDERS, ORDERS + 1))
    line3 = analysis.lines["paper"][3, 0].amplitude
    pp = analysis.lines["per-planet"]
    pp_orders = strong_orders(analysis, "per-planet", 2)
    reaching = ", ".join(str(h.harmonic) for h in harmonics if h.family == "translational")
    pp_text = ", ".join(f"{m:+d} f_c: {pp[2, m].amplitude:.3g} m/s^2" for m in pp_orders)
    if family == "planet":
        finding = f"""The 2nd harmonic excites only planet modes, so the ring's translation holds essentially no
{f2:.0f} Hz component. The `paper` coupling modulates the ring's y acceleration, so it shows the
Table 3 family (+/-4, 8, 12 f_c) around {kin.mesh_frequency_hz:.0f} Hz and {f3:.0f} Hz, but around {f2:.0f} Hz the
strongest line of m = -{ORDERS}..{ORDERS} is {strongest2:.3g} m/s^2, {level_db(strongest2, line3):.0f} dB below the
{f3:.0f} Hz line ({line3:.3g} m/s^2): numerical noise. The paper's 2000 Hz lines must come from a
mesh phasing in its model that does not satisfy this symmetry (phases that do not follow the tooth
counts, for instance); the paper does not give enough detail to tell which.

A planet position error is the manufacturing error that breaks this symmetry (docs/faults.md,
'Manufacturing errors'): moving one planet by 0.1 deg brings the family back at about 30 dB
below the 1000 Hz line and 35 dB below the 3000 Hz line, growing in proportion to the error up
to about 0.5 deg; beyond, it saturates near 21 dB below the 3000 Hz line (0.75-1.5 deg) and falls
again. No single planet's error makes the 2000 Hz family as strong as the paper's Fig. 15 shows
it beside the 3000 Hz family, so a position error alone does not reproduce Table 3's 2000 Hz
lines either (`tests/test_errors.py` checks the 0.1 deg level and the proportionality).
A carrier run-out brings back the family at its own frequencies, 33 dB below the 1000 Hz line
per 10 um and in proportion to the run-out; matching the paper would take about 0.8 mm, twenty
times the run-out at which the teeth would separate at this torque (the engine refuses it).
A sun run-out brings it back shifted by f_sun - f_c (docs/faults.md, 'run-out and transmission
error'; `tests/test_simulations.py`)."""
    else:
        finding = f"For this gear set the 2nd harmonic excites {family} modes, so no line family is missing."
    return f"""## The {f2:.0f} Hz family

Parker (2000, JSV 236; docs/model.md, 'Mesh phasing'): with N = {g.planets} equally spaced planets, mesh
harmonic l excites only rotational modes when l*Zs/N is an integer, only translational modes when
(l*Zs +/- 1)/N is, and otherwise only planet modes, in which the central members (sun, ring,
carrier) do not move. The ring's translation is zero in the rotational modes too, so only
harmonics that excite translational modes reach the ring's y acceleration. For Zs = {g.sun_teeth},
N = {g.planets}, amplitudes at l*f_mesh in this run (ring and v_1 in the carrier frame):

{table}

{finding} Of l = 1..6 only l = {reaching} reach the ring, which is why Fig. 14 shows only those harmonics.

The planets' own mesh forces do hold the 2nd harmonic (v_1 column) and the `per-planet` coupling
shows it at {f2:.0f} Hz {pp_text}; {f2:.0f} Hz itself is at {pp[2, 0].amplitude:.3g} m/s^2.
"""


def _frames_section(analysis: PaperAnalysis) -> str:
    """Fig. 16 in words: what moved where between the carrier and the fixed frame, with the measured lines."""
    frames, kin = analysis.frames, analysis.kin
    fc, f_mesh, alpha = kin.carrier_frequency_hz, kin.mesh_frequency_hz, analysis.gearset.geometry.pressure_angle

    def at(spectrum, l, m):
        return spectrum.amplitude_at(l * f_mesh + m * fc)

    ring_rows, sentences = [], []
    for l in FRAME_HARMONICS:
        sign, f = frames.whirl[l], l * f_mesh
        carrier, fixed = frames.ring["carrier"], frames.ring["fixed"]
        ring_rows.append([l, f"{f:.2f}", {1: "forward", -1: "backward"}.get(sign, "none"), f"{at(carrier, l, 0):.3g}",
                          f"{at(fixed, l, -1):.3g}", f"{at(fixed, l, 0):.2g}", f"{at(fixed, l, 1):.3g}"])
        if sign:
            moved = at(fixed, l, sign) / at(carrier, l, 0)
            sentences.append(
                f"- l = {l}: the ring's line at {f:.2f} Hz ({at(carrier, l, 0):.3g} m/s^2) moved to "
                f"{f + sign * fc:.2f} Hz ({at(fixed, l, sign):.3g} m/s^2, x{moved:.4f}; ((f {'+' if sign > 0 else '-'} f_c)/f)^2 = "
                f"{((f + sign * fc) / f) ** 2:.4f}), nothing to {f - sign * fc:.2f} Hz ({at(fixed, l, -sign):.2g} m/s^2).")
    paper_c, paper_x = frames.signal["carrier", "paper"], frames.signal["fixed", "paper"]
    ring_table = markdown_table(["l", "f (Hz)", "whirl", "ring_acc_y at f", "fixed x at f - f_c", "fixed x at f",
                                 "fixed x at f + f_c"], ring_rows)
    orders = {"paper": (-4, -1, 0, 1, 4), "per-planet": (-5, -3, -1, 1, 3, 5)}
    signal_tables = "\n\n".join(markdown_table(
        ["l", f"`{coupling}`: m ="] + [f"{m:+d} (carrier / fixed)" for m in orders[coupling]],
        [[l, ""] + [f"{at(frames.signal['carrier', coupling], l, m):.3g} / {at(frames.signal['fixed', coupling], l, m):.3g}"
                    for m in orders[coupling]] for l in FRAME_HARMONICS])
        for coupling in orders)
    return f"""## Carrier frame and fixed frame (Fig. 16, beyond the paper)

The paper takes each V_i in the carrier frame. Seen from the housing, the ring's acceleration
(`ring_acc_fixed_x`, docs/model.md 'Fixed-frame acceleration') moves each line by one f_c = {fc:.4f} Hz,
the way its whirl turns (Parker's rule), with amplitude ((f +/- f_c)/f)^2:

{ring_table}

{chr(10).join(sentences)}

A transducer on the housing (`[sensor] frame = "fixed"`, docs/model.md 'Sensor') reads planet i's
V_i times p_i = sin(theta_c + psi_i - theta_s + alpha), the cosine between its ring-mesh line of action
and the transducer's radial axis. For one planet p_i moves every line to both sides, f - f_c and f + f_c
(weights e^(+/-i alpha)/2i); summed over the equally spaced planets, those sides cancel wherever the
coupling's selection rule forbids them, so the signal keeps the lines it had and only their levels change
(lines l*f_mesh + m*f_c, m/s^2):

{signal_tables}

- `paper` coupling, l = 1: the mesh line falls from {at(paper_c, 1, 0):.3g} to {at(paper_x, 1, 0):.3g} m/s^2
  (b_1 sin(alpha)/b_0 of eq. 2's Fourier coefficients, alpha = {math.degrees(alpha):g} deg); f -/+ f_c stay empty
  ({at(paper_x, 1, -1):.2g} and {at(paper_x, 1, 1):.2g} m/s^2); the +/-4 f_c sidebands go from {at(paper_c, 1, 4):.3g} to {at(paper_x, 1, 4):.3g} m/s^2.
- `per-planet` coupling: the allowed orders are the same in both frames; the line on the side of the ring's
  whirl grows (l = 1, f - f_c: {at(frames.signal['carrier', 'per-planet'], 1, -1):.3g} -> {at(frames.signal['fixed', 'per-planet'], 1, -1):.3g} m/s^2;
  l = 3, f + f_c: {at(frames.signal['carrier', 'per-planet'], 3, 1):.3g} -> {at(frames.signal['fixed', 'per-planet'], 3, 1):.3g} m/s^2), the others shrink.
"""


def markdown_report(analysis: PaperAnalysis, figures: list[Path]) -> str:
    """The text of ``report.md``: run parameters, the figures, Fig. 7's attenuations, Table 3 and the findings.

    Parameters
    ----------
    analysis : PaperAnalysis
    figures : list of Path
        The PNG files, linked by file name (the report sits beside them).
    """
    kin, g = analysis.kin, analysis.gearset.geometry
    images = "\n\n".join(f"![{p.stem}]({p.name})" for p in figures)
    att = "\n".join(f"- {a.factor:.1f} R_c = {a.carrier_radius:.4f} m ({c}): {100 * a.share:.1f} %"
                    for a, c in zip(attenuations(analysis.gearset), RC_COLOURS))
    strong = "\n".join(
        f"- k = {k}: `paper` m = {strong_orders(analysis, 'paper', k)}; "
        f"`per-planet` m = {strong_orders(analysis, 'per-planet', k)}"
        for k in (1, 2, 3))
    allowed = ", ".join(f"{m:+d}" for m in sorted(range(-7, 8), key=abs) if (g.ring_teeth + m) % g.planets == 0)
    spectrum = analysis.spectra["paper"]
    return f"""# Graja et al.: simulated figures and Table 3

## Run parameters

- Gear set: Zs = {g.sun_teeth}, Zp = {g.planet_teeth}, Zr = {g.ring_teeth}, N = {g.planets},
  module {g.module * 1e3:g} mm
- Kinematics: f_sun = {kin.sun_frequency_hz:.4f} Hz, f_c = {kin.carrier_frequency_hz:.4f} Hz,
  f_mesh = {kin.mesh_frequency_hz:.3f} Hz, N*f_c = {kin.planet_pass_frequency_hz:.3f} Hz, ratio = {kin.ratio:.5f}
- Sample rate {analysis.sample_rate:g} Hz, {analysis.revolutions:g} carrier revolutions
  ({analysis.records['paper'].time.size} samples), anti-aliasing on, periodic start; one run,
  both couplings derived from the same record
- Produced by: {analysis.source}
- Spectrum: Hann window over {spectrum.revolutions} whole revolutions, resolution {spectrum.resolution:.4f} Hz
- Levels (dB) are relative to the strongest line of the same coupling at mesh harmonics 1-3
  (`paper`: {analysis.reference['paper']:.3g} m/s^2, `per-planet`: {analysis.reference['per-planet']:.3g} m/s^2)

## Figures

{images}

## Modulation function (Fig. 7)

Attenuation (farthest over closest MF) with R_r = {analysis.gearset.sensor.ring_radius:g} m fixed:

{att}

The paper reads about 18 % for the red curve and 7 % for the black one. Eq. (2) gives
(R_r - R_c)/(R_r + R_c): 18 % would need {radius_factor(analysis.gearset, 0.18):.3f} R_c and 7 % would need
{radius_factor(analysis.gearset, 0.07):.3f} R_c, so the paper's black value does not fit 1.3 R_c.

## Table 3: lines around {2 * kin.mesh_frequency_hz:.0f} Hz and {3 * kin.mesh_frequency_hz:.0f} Hz

Lines allowed by either rule or listed by the paper (all m = -12..12 are in `table3.csv`):

{_line_table(analysis, TABLE_HARMONICS)}

## Lines around {kin.mesh_frequency_hz:.0f} Hz

{_line_table(analysis, (1,))}

## Why the two couplings differ

Lines above -80 dB in this run:

{strong}

- `paper` coupling: every V_i is the same ring signal, so eq. (3) multiplies it by the sum of the
  N shifted MFs, which holds only harmonics of N*f_c: lines only at k*f_mesh + m*f_c with m a
  multiple of N, symmetric about each mesh harmonic, as in the paper's Table 3.
- `per-planet` coupling: V_i is planet i's own ring-mesh vibration, a function of
  Zr*(theta_c + psi_i); the planets' phases cancel every line except those with (k*Zr + m) a
  multiple of N (McFadden & Smith 1985; Inalpolat & Kahraman 2009). For Zr = {g.ring_teeth}, k = 1 that
  is m = {allowed}, ...: asymmetric sidebands and a suppressed mesh frequency, as measured on
  real epicyclic gearboxes.

{_physics_section(analysis)}
{_frames_section(analysis) if analysis.frames is not None else ""}"""


def write_report(analysis: PaperAnalysis, figures: list[Path], path) -> Path:
    """Write :func:`markdown_report` to ``path``."""
    path = Path(path)
    path.write_text(markdown_report(analysis, figures))
    return path
