"""Reproduce the paper's figures 2, 5, 7 and 9-15 and its Table 3.

:func:`run_paper` runs the engine once, derives both transducer couplings
(:mod:`planetfmu.signals.sensor`) from the same record and writes PNG figures,
``table3.csv`` and ``report.md`` into one directory.

Levels in dB are 20*log10 of a line's amplitude over the strongest line of
the same coupling at mesh harmonics 1-3, so that a missing harmonic shows as
far below 0 dB instead of being normalised to itself.
"""

from __future__ import annotations

import csv
import math
import sys
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np
from matplotlib.figure import Figure  # renders through Agg, no pyplot global state
from tqdm import tqdm

from ..config import GearSet
from ..dynamics.kinematics import Kinematics, kinematics
from ..dynamics.mesh_schedule import MeshSchedule
from ..signals.sensor import COUPLINGS, attenuation, coupled_vibrations, modulation_functions, sensor_signal
from ..runs.batch import simulate
from ..signals.spectrum import amplitude_spectrum, sideband_lines

__all__ = ["run_paper", "PAPER_TABLE3"]

# The paper's Table 3 (Hz), keyed by (mesh harmonic k, carrier order m).
PAPER_TABLE3 = {
    (k, sign * m): base + sign * shift
    for k, base in ((2, 2000), (3, 3000))
    for m, shift in ((0, 0), (4, 43), (8, 86), (12, 129))
    for sign in (1, -1)
}
_TABLE_HARMONICS = (2, 3)
_ORDERS = 12
_RC_FACTORS = (1.0, 1.1, 1.2, 1.3)  # the paper's Table 2
_RC_COLOURS = ("red", "blue", "magenta", "black")
_DPI = 120
_ANGLE = np.linspace(0.0, 2 * math.pi, 1441)  # one carrier revolution (rad)


@dataclass(frozen=True, eq=False)
class _Run:
    gearset: GearSet
    kin: Kinematics
    sample_rate: float
    revolutions: float
    records: dict  # coupling -> Record
    spectra: dict  # coupling -> Spectrum
    lines: dict  # coupling -> {(k, m): Line}
    reference: dict  # coupling -> strongest line amplitude (m/s^2)
    source: str  # what produced the record

    @property
    def one_revolution(self) -> np.ndarray:
        """Mask of the samples of the first carrier revolution."""
        return self.records["paper"].carrier_angle < 2 * math.pi


def _analyse(gearset: GearSet, sample_rate: float, revolutions: float, progress: bool, runner, source) -> _Run:
    """One engine run; both couplings' records, spectra and lines k*f_mesh + m*f_c."""
    kin = kinematics(gearset)
    base = runner(gearset, revolutions=revolutions, sample_rate=sample_rate, coupling="paper", progress=progress)
    records, spectra, lines, reference = {}, {}, {}, {}
    for coupling in COUPLINGS:
        vibrations = coupled_vibrations(coupling, base.ring_acc_y, base.v)
        records[coupling] = replace(base, signal=sensor_signal(base.mf, vibrations, gearset.sensor))
        spectra[coupling] = amplitude_spectrum(records[coupling].signal, sample_rate, kin.carrier_frequency_hz)
        found = sideband_lines(
            spectra[coupling],
            mesh_frequency=kin.mesh_frequency_hz,
            carrier_frequency=kin.carrier_frequency_hz,
            ring_teeth=gearset.geometry.ring_teeth,
            planets=gearset.geometry.planets,
            harmonics=(1, 2, 3),
            orders=_ORDERS,
        )
        lines[coupling] = {(line.harmonic, line.order): line for line in found}
        reference[coupling] = max(line.amplitude for line in found)
    return _Run(gearset, kin, float(sample_rate), float(revolutions), records, spectra, lines, reference, source)


def _level_db(amplitude: float, reference: float) -> float:
    """20*log10(amplitude/reference) (dB); -inf for a zero amplitude."""
    return 20 * math.log10(amplitude / reference) if amplitude > 0 else float("-inf")


def _new_figure(rows: int = 1, cols: int = 1, size=(9.0, 4.5), **share):
    fig = Figure(figsize=size, dpi=_DPI, layout="constrained")
    return fig, fig.subplots(rows, cols, squeeze=False, **share)


def _finish(ax, title: str, xlabel: str, ylabel: str, legend: bool = True) -> None:
    ax.set_title(title)
    ax.set_xlabel(xlabel)
    ax.set_ylabel(ylabel)
    ax.grid(True, alpha=0.4)
    if legend:
        ax.legend(loc="best", fontsize="small")


def _fig02_mesh_stiffness(run: _Run) -> Figure:
    n, f_mesh = run.gearset.geometry.planets, run.kin.mesh_frequency_hz
    time = np.linspace(0.0, 3 / f_mesh, 3001)
    k = MeshSchedule.from_gearset(run.gearset).stiffness(f_mesh * time)
    fig, axes = _new_figure(2, 1, size=(9.0, 6.5), sharex=True)
    for ax, first, title, names in (
        (axes[0, 0], 0, "(a) sun-planet meshes", ("sun-planet 1", "sun-planet 2")),
        (axes[1, 0], n, "(b) planet-ring meshes", ("planet 1-ring", "planet 2-ring")),
    ):
        ax.plot(time, k[:, first], "-", color="tab:blue", label=names[0])
        ax.plot(time, k[:, first + 1], "--", color="tab:red", label=names[1])
        _finish(ax, f"Fig. 2 {title}", "time (s)" if first else "", "mesh stiffness (N/m)")
    return fig


def _fig05_mf(run: _Run) -> Figure:
    mf = modulation_functions(_ANGLE, run.gearset.geometry.planets, run.gearset.sensor)[:, 0]
    fig, axes = _new_figure()
    label = f"MF of planet 1, attenuation {100 * attenuation(run.gearset.sensor):.1f} %"
    axes[0, 0].plot(np.degrees(_ANGLE), mf, label=label)
    title = "Fig. 5 Modulation function (eq. 2) over one carrier revolution"
    _finish(axes[0, 0], title, "carrier angle (deg)", "MF (1/m)")
    return fig


def _attenuations(run: _Run) -> list[tuple[float, float, float]]:
    """(factor, R_c in m, attenuation) for the paper's Table 2."""
    rc = run.gearset.sensor.carrier_radius
    return [(f, f * rc, attenuation(replace(run.gearset.sensor, carrier_radius=f * rc))) for f in _RC_FACTORS]


def _radius_factor(run: _Run, share: float) -> float:
    """Factor on R_c (-) at which eq. (2) gives the attenuation ``share`` (-)."""
    sensor = run.gearset.sensor
    return sensor.ring_radius * (1 - share) / ((1 + share) * sensor.carrier_radius)


def _fig07_mf_carrier_radius(run: _Run) -> Figure:
    fig, axes = _new_figure()
    for (factor, rc, att), colour in zip(_attenuations(run), _RC_COLOURS):
        mf = modulation_functions(_ANGLE, 1, replace(run.gearset.sensor, carrier_radius=rc))[:, 0]
        label = f"{factor:.1f} R_c = {rc:.4f} m: attenuation {100 * att:.1f} %"
        axes[0, 0].plot(np.degrees(_ANGLE), mf / mf.max(), color=colour, label=label)
    title = f"Fig. 7 Normalised MF for R_r = {run.gearset.sensor.ring_radius:g} m and four carrier radii"
    _finish(axes[0, 0], title, "carrier angle (deg)", "MF / max(MF) (-)")
    return fig


def _fig09_mf_planets(run: _Run) -> Figure:
    n = run.gearset.geometry.planets
    mf = modulation_functions(_ANGLE, n, run.gearset.sensor)
    fig, axes = _new_figure()
    for i in range(n):
        axes[0, 0].plot(np.degrees(_ANGLE), mf[:, i], label=f"planet {i + 1}")
    _finish(axes[0, 0], f"Fig. 9 MF of the {n} planets", "carrier angle (deg)", "MF (1/m)")
    return fig


def _contributions(run: _Run, coupling: str = "paper") -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """V_i, MF_i and (R_r - R_c)*MF_i*V_i over the first revolution (m/s^2, 1/m, m/s^2)."""
    rec, rev, sensor = run.records[coupling], run.one_revolution, run.gearset.sensor
    v = coupled_vibrations(coupling, rec.ring_acc_y, rec.v)[rev]
    mf = rec.mf[rev]
    return v, mf, (sensor.ring_radius - sensor.carrier_radius) * mf * v


def _fig10_planet_contributions(run: _Run) -> Figure:
    n, time = run.gearset.geometry.planets, run.records["paper"].time[run.one_revolution]
    v, mf, part = _contributions(run)
    fig, axes = _new_figure(3, n, size=(4.0 * n, 8.0), sharex=True, sharey="row")
    rows = (
        (v, "ring y acceleration (m/s^2)", "V = ring y acc. (carrier frame)"),
        (mf, "MF (1/m)", "MF"),
        (part, "contribution (m/s^2)", "(R_r - R_c) MF V"),
    )
    for r, (data, ylabel, what) in enumerate(rows):
        for i in range(n):
            axes[r, i].plot(time, data[:, i], lw=0.6, color=f"C{i}")
            xlabel = "time (s)" if r == 2 else ""
            _finish(axes[r, i], f"{what}, planet {i + 1}", xlabel, ylabel if i == 0 else "", legend=False)
    fig.suptitle("Fig. 10 Contribution of each planet alone (paper coupling, one carrier revolution)")
    return fig


def _fig11_superposition(run: _Run) -> Figure:
    n, time = run.gearset.geometry.planets, run.records["paper"].time[run.one_revolution]
    part = _contributions(run)[2]
    fig, axes = _new_figure(n + 1, 1, size=(10.0, 2.0 * (n + 1)), sharex=True, sharey=True)
    for i in range(n):
        axes[i, 0].plot(time, part[:, i], lw=0.6, color=f"C{i}", label=f"planet {i + 1}")
        axes[n, 0].plot(time, part[:, i], lw=0.6, color=f"C{i}", alpha=0.7, label=f"planet {i + 1}")
        _finish(axes[i, 0], f"planet {i + 1} alone", "", "acc. (m/s^2)")
    _finish(axes[n, 0], "superposition (not summed)", "time (s)", "acc. (m/s^2)")
    fig.suptitle("Fig. 11 Contribution of each planet to the modulation (paper coupling)")
    return fig


def _fig12_signal(run: _Run) -> Figure:
    rec, rev = run.records["paper"], run.one_revolution
    fig, axes = _new_figure(size=(10.0, 4.5))
    axes[0, 0].plot(rec.time[rev], rec.signal[rev], lw=0.6, label="eq. (3), paper coupling")
    title = "Fig. 12 Overall simulated signal on the ring's y axis, one carrier revolution"
    _finish(axes[0, 0], title, "time (s)", "acceleration (m/s^2)")
    return fig


def _fig14_spectrum(run: _Run) -> Figure:
    s = run.spectra["paper"]
    keep = s.frequency <= 25e3
    fig, axes = _new_figure(size=(10.0, 4.5))
    label = f"paper coupling, fs = {run.sample_rate / 1e3:g} kHz"
    axes[0, 0].plot(s.frequency[keep], s.amplitude[keep], lw=0.7, label=label)
    axes[0, 0].set_xlim(0.0, 25e3)
    title = f"Fig. 14 Amplitude spectrum ({s.revolutions} carrier revolutions, Hann window)"
    _finish(axes[0, 0], title, "frequency (Hz)", "amplitude (m/s^2)")
    return fig


def _fig15_zoom(run: _Run) -> Figure:
    fig, axes = _new_figure(2, 1, size=(10.0, 7.5), sharex=True)
    for row, (ax, coupling) in enumerate(zip(axes[:, 0], COUPLINGS)):
        s = run.spectra[coupling]
        keep = (s.frequency >= 1800) & (s.frequency <= 3500)
        peak = s.amplitude[keep].max()
        # Exact zeros would vanish from a log axis.
        shown = np.maximum(s.amplitude[keep], peak * 1e-12)
        ax.semilogy(s.frequency[keep], shown, lw=0.7, label=f"{coupling} coupling")
        for j, f in enumerate(sorted(PAPER_TABLE3.values())):
            ax.axvline(f, color="grey", ls=":", lw=0.8, label="paper's Table 3" if j == 0 else None)
        ax.set_xlim(1800, 3500)
        ax.set_ylim(peak * 1e-11, peak * 3)
        title = f"Fig. 15 Zoom 1800-3500 Hz, {coupling} coupling"
        _finish(ax, title, "frequency (Hz)" if row else "", "amplitude (m/s^2)")
    return fig


_FIGURES = (
    ("fig02_mesh_stiffness.png", _fig02_mesh_stiffness),
    ("fig05_mf.png", _fig05_mf),
    ("fig07_mf_carrier_radius.png", _fig07_mf_carrier_radius),
    ("fig09_mf_four_planets.png", _fig09_mf_planets),
    ("fig10_planet_contributions.png", _fig10_planet_contributions),
    ("fig11_superposition.png", _fig11_superposition),
    ("fig12_signal.png", _fig12_signal),
    ("fig14_spectrum.png", _fig14_spectrum),
    ("fig15_zoom.png", _fig15_zoom),
)


def _table_rows(run: _Run, harmonics=_TABLE_HARMONICS) -> list[dict]:
    rows = []
    for k in harmonics:
        for m in range(-_ORDERS, _ORDERS + 1):
            paper, planet = run.lines["paper"][k, m], run.lines["per-planet"][k, m]
            rows.append({
                "paper_frequency_hz": PAPER_TABLE3.get((k, m), ""),
                "simulated_frequency_hz": round(paper.frequency_hz, 3),
                "label": paper.label,
                "paper_coupling_amplitude": paper.amplitude,
                "paper_coupling_level_db": _level_db(paper.amplitude, run.reference["paper"]),
                "per_planet_amplitude": planet.amplitude,
                "per_planet_level_db": _level_db(planet.amplitude, run.reference["per-planet"]),
                "paper_rule": paper.paper_rule,
                "per_planet_rule": paper.per_planet_rule,
            })
    return rows


def _write_table(run: _Run, path: Path) -> Path:
    rows = _table_rows(run)
    with path.open("w", newline="") as stream:
        writer = csv.DictWriter(stream, fieldnames=list(rows[0]))
        writer.writeheader()
        writer.writerows(rows)
    return path


def _markdown_table(header: list[str], rows: list[list]) -> str:
    lines = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    lines += ["| " + " | ".join(str(cell) for cell in row) + " |" for row in rows]
    return "\n".join(lines)


def _line_table(run: _Run, harmonics) -> str:
    """Lines allowed by either rule, side by side with the paper's Table 3."""
    rows = [
        [r["paper_frequency_hz"], r["label"], f"{r['simulated_frequency_hz']:.1f}",
         f"{r['paper_coupling_amplitude']:.3g}", f"{r['paper_coupling_level_db']:.1f}",
         f"{r['per_planet_amplitude']:.3g}", f"{r['per_planet_level_db']:.1f}"]
        for r in _table_rows(run, harmonics)
        if r["paper_rule"] or r["per_planet_rule"] or r["paper_frequency_hz"] != ""
    ]
    header = ["paper (Hz)", "line", "simulated (Hz)", "paper coupling (m/s^2)", "paper coupling (dB)",
              "per-planet (m/s^2)", "per-planet (dB)"]
    return _markdown_table(header, rows)


def _mode_family(harmonic: int, sun_teeth: int, planets: int) -> str:
    """Modes mesh harmonic l excites (Parker 2000, docs/model.md, 'Mesh phasing')."""
    if (harmonic * sun_teeth) % planets == 0:
        return "rotational"
    if (harmonic * sun_teeth + 1) % planets == 0 or (harmonic * sun_teeth - 1) % planets == 0:
        return "translational"
    return "planet"


def _strong_orders(run: _Run, coupling: str, k: int, floor_db: float = -80.0) -> list[int]:
    return [m for m in range(-_ORDERS, _ORDERS + 1)
            if _level_db(run.lines[coupling][k, m].amplitude, run.reference[coupling]) > floor_db]


def _physics_section(run: _Run) -> str:
    g, kin, rec = run.gearset.geometry, run.kin, run.records["paper"]
    ring = amplitude_spectrum(rec.ring_acc_y, run.sample_rate, kin.carrier_frequency_hz)
    planet1 = amplitude_spectrum(rec.v[:, 0], run.sample_rate, kin.carrier_frequency_hz)
    rows = [[l, l * g.sun_teeth - 1, l * g.sun_teeth, l * g.sun_teeth + 1, _mode_family(l, g.sun_teeth, g.planets)]
            + [f"{s.amplitude_at(l * kin.mesh_frequency_hz):.3g}" for s in (ring, planet1, run.spectra["paper"])]
            for l in range(1, 7)]
    table = _markdown_table(["l", "l*Zs-1", "l*Zs", "l*Zs+1", "modes excited", "ring y acc. (m/s^2)",
                             "v_1 (m/s^2)", "paper-coupling signal (m/s^2)"], rows)
    family = _mode_family(2, g.sun_teeth, g.planets)
    f2, f3 = 2 * kin.mesh_frequency_hz, 3 * kin.mesh_frequency_hz
    strongest2 = max(run.lines["paper"][2, m].amplitude for m in range(-_ORDERS, _ORDERS + 1))
    line3 = run.lines["paper"][3, 0].amplitude
    pp = run.lines["per-planet"]
    pp_orders = _strong_orders(run, "per-planet", 2)
    reaching = ", ".join(str(r[0]) for r in rows if r[4] == "translational")
    pp_text = ", ".join(f"{m:+d} f_c: {pp[2, m].amplitude:.3g} m/s^2" for m in pp_orders)
    if family == "planet":
        finding = f"""The 2nd harmonic excites only planet modes, so the ring's translation holds essentially no
{f2:.0f} Hz component. The `paper` coupling modulates the ring's y acceleration, so it shows the
Table 3 family (+/-4, 8, 12 f_c) around {kin.mesh_frequency_hz:.0f} Hz and {f3:.0f} Hz, but around {f2:.0f} Hz the
strongest line of m = -{_ORDERS}..{_ORDERS} is {strongest2:.3g} m/s^2, {_level_db(strongest2, line3):.0f} dB below the
{f3:.0f} Hz line ({line3:.3g} m/s^2): numerical noise. The paper's 2000 Hz lines must come from a
mesh phasing in its model that does not satisfy this symmetry (phases that do not follow the tooth
counts, for instance); the paper does not give enough detail to tell which."""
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


def _report(run: _Run, figures: list[Path], path: Path) -> Path:
    kin, g = run.kin, run.gearset.geometry
    images = "\n\n".join(f"![{p.stem}]({p.name})" for p in figures)
    att = "\n".join(f"- {f:.1f} R_c = {rc:.4f} m ({c}): {100 * a:.1f} %"
                    for (f, rc, a), c in zip(_attenuations(run), _RC_COLOURS))
    strong = "\n".join(
        f"- k = {k}: `paper` m = {_strong_orders(run, 'paper', k)}; "
        f"`per-planet` m = {_strong_orders(run, 'per-planet', k)}"
        for k in (1, 2, 3))
    allowed = ", ".join(f"{m:+d}" for m in sorted(range(-7, 8), key=abs) if (g.ring_teeth + m) % g.planets == 0)
    spectrum = run.spectra["paper"]
    text = f"""# Graja et al.: simulated figures and Table 3

## Run parameters

- Gear set: Zs = {g.sun_teeth}, Zp = {g.planet_teeth}, Zr = {g.ring_teeth}, N = {g.planets},
  module {g.module * 1e3:g} mm
- Kinematics: f_sun = {kin.sun_frequency_hz:.4f} Hz, f_c = {kin.carrier_frequency_hz:.4f} Hz,
  f_mesh = {kin.mesh_frequency_hz:.3f} Hz, N*f_c = {kin.planet_pass_frequency_hz:.3f} Hz, ratio = {kin.ratio:.5f}
- Sample rate {run.sample_rate:g} Hz, {run.revolutions:g} carrier revolutions
  ({run.records['paper'].time.size} samples), anti-aliasing on, periodic start; one run,
  both couplings derived from the same record
- Produced by: {run.source}
- Spectrum: Hann window over {spectrum.revolutions} whole revolutions, resolution {spectrum.resolution:.4f} Hz
- Levels (dB) are relative to the strongest line of the same coupling at mesh harmonics 1-3
  (`paper`: {run.reference['paper']:.3g} m/s^2, `per-planet`: {run.reference['per-planet']:.3g} m/s^2)

## Figures

{images}

## Modulation function (Fig. 7)

Attenuation (farthest over closest MF) with R_r = {run.gearset.sensor.ring_radius:g} m fixed:

{att}

The paper reads about 18 % for the red curve and 7 % for the black one. Eq. (2) gives
(R_r - R_c)/(R_r + R_c): 18 % would need {_radius_factor(run, 0.18):.3f} R_c and 7 % would need
{_radius_factor(run, 0.07):.3f} R_c, so the paper's black value does not fit 1.3 R_c.

## Table 3: lines around {2 * kin.mesh_frequency_hz:.0f} Hz and {3 * kin.mesh_frequency_hz:.0f} Hz

Lines allowed by either rule or listed by the paper (all m = -12..12 are in `table3.csv`):

{_line_table(run, _TABLE_HARMONICS)}

## Lines around {kin.mesh_frequency_hz:.0f} Hz

{_line_table(run, (1,))}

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

{_physics_section(run)}"""
    path.write_text(text)
    return path


def run_paper(
    out_dir,
    gearset=None,
    *,
    progress=True,
    sample_rate=50e3,
    revolutions=16.0,
    runner=None,
    source="the planetfmu library (planetfmu.simulate)",
) -> dict:
    """Simulate the paper's gear set and write its figures, Table 3 and a report.

    Parameters
    ----------
    out_dir : str or Path
        Output directory (created if missing).
    gearset : GearSet, optional
        Gear set; default the paper's Table 1 (``GearSet()``).
    progress : bool
        Show a tqdm progress bar over the steps on stderr.
    sample_rate : float
        Output sample rate (Hz), default the paper's 50 kHz.
    revolutions : float
        Record length in carrier revolutions (-); the spectrum uses the whole ones.
    runner : callable, optional
        ``runner(gearset, revolutions=, sample_rate=, coupling=, progress=)``
        returning a :class:`~planetfmu.runs.batch.Record`; default
        :func:`~planetfmu.runs.batch.simulate`.  The CLI passes the FMU master.
    source : str
        What ``runner`` is, for the report.

    Returns
    -------
    dict
        ``figures`` (list of Path), ``table`` and ``report`` (Path), ``lines``
        (coupling -> list of :class:`~planetfmu.signals.spectrum.Line`, harmonics 1-3,
        m = -12..12) and ``records`` (coupling -> :class:`~planetfmu.runs.batch.Record`).
    """
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    gearset = GearSet() if gearset is None else gearset
    figures: list[Path] = []
    with tqdm(total=len(_FIGURES) + 3, desc="paper", unit="step", file=sys.stderr, disable=not progress) as bar:
        bar.set_postfix_str("simulate")
        run = _analyse(gearset, sample_rate, revolutions, progress, runner or simulate, source)
        bar.update()
        for name, draw in _FIGURES:
            bar.set_postfix_str(name)
            draw(run).savefig(out / name, dpi=_DPI)
            figures.append(out / name)
            bar.update()
        bar.set_postfix_str("table3.csv")
        table = _write_table(run, out / "table3.csv")
        bar.update()
        bar.set_postfix_str("report.md")
        report = _report(run, figures, out / "report.md")
        bar.update()
    return {
        "figures": figures,
        "table": table,
        "report": report,
        "lines": {c: list(run.lines[c].values()) for c in COUPLINGS},
        "records": dict(run.records),
    }
