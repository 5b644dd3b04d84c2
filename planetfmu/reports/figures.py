"""The paper's figures 2, 5, 7 and 9-15 (and Fig. 16, carrier and fixed frame, beyond the paper) from a :class:`~.analysis.PaperAnalysis`.

Each ``figNN_*`` function returns a :class:`PaperFigure`: the matplotlib
figure (the object-oriented Figure API, rendered through Agg; no pyplot
global state) and every curve it plots, recorded by the same call that draws
it, so a test can check the plotted data against the physics.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace

import numpy as np
from matplotlib.figure import Figure

from ..dynamics.mesh_schedule import MeshSchedule
from ..signals.sensor import COUPLINGS, attenuation, modulation_functions
from .analysis import FRAME_HARMONICS, PAPER_TABLE3, RC_COLOURS, PaperAnalysis, attenuations, contributions

__all__ = ["DPI", "ANGLE", "Curve", "PaperFigure", "FIGURES", "draw_all"] + [
    "fig02_mesh_stiffness",
    "fig05_mf",
    "fig07_mf_carrier_radius",
    "fig09_mf_planets",
    "fig10_planet_contributions",
    "fig11_superposition",
    "fig12_signal",
    "fig14_spectrum",
    "fig15_zoom",
    "fig16_frames",
]

DPI = 120
ANGLE = np.linspace(0.0, 2 * math.pi, 1441)  # one carrier revolution (rad), 0.25 deg steps


@dataclass(frozen=True, eq=False)
class Curve:
    """One plotted curve: the arrays handed to matplotlib.

    Attributes
    ----------
    x, y : ndarray
        Abscissa and ordinate in the units of the figure's axes.
    """

    x: np.ndarray
    y: np.ndarray


@dataclass(frozen=True, eq=False)
class PaperFigure:
    """A figure and the data it shows.

    Attributes
    ----------
    name : str
        File name (``fig02_mesh_stiffness.png``, ...).
    figure : matplotlib.figure.Figure
    curves : dict
        Curve key -> :class:`Curve`, every line drawn, in drawing order.
    markers : dict
        Key -> frequencies (Hz) of vertical marker lines (Fig. 15: the paper's Table 3).
    """

    name: str
    figure: Figure
    curves: dict = field(default_factory=dict)
    markers: dict = field(default_factory=dict)

    def save(self, path) -> None:
        """Write the figure as PNG at :data:`DPI`."""
        self.figure.savefig(path, dpi=DPI)


def _new_figure(rows: int = 1, cols: int = 1, size=(9.0, 4.5), **share):
    fig = Figure(figsize=size, dpi=DPI, layout="constrained")
    return fig, fig.subplots(rows, cols, squeeze=False, **share)


def _plot(curves: dict, key: str, ax, x, y, *fmt, semilogy: bool = False, **style) -> None:
    """Draw ``y`` over ``x`` on ``ax`` and record exactly those arrays as ``curves[key]``."""
    curves[key] = Curve(np.asarray(x), np.asarray(y))
    (ax.semilogy if semilogy else ax.plot)(x, y, *fmt, **style)


def _finish(ax, title: str, xlabel: str, ylabel: str, legend: bool = True) -> None:
    ax.set_title(title)
    ax.set_xlabel(xlabel)
    ax.set_ylabel(ylabel)
    ax.grid(True, alpha=0.4)
    if legend:
        ax.legend(loc="best", fontsize="small")


def fig02_mesh_stiffness(analysis: PaperAnalysis) -> PaperFigure:
    """Graja et al., Fig. 2: mesh stiffness (N/m) of the first two planets' meshes over three mesh periods (s).

    Curves ``sun-planet 1``, ``sun-planet 2``, ``planet 1-ring``, ``planet 2-ring``.
    """
    n, f_mesh = analysis.gearset.geometry.planets, analysis.kin.mesh_frequency_hz
    time = np.linspace(0.0, 3 / f_mesh, 3001)
    k = MeshSchedule.from_gearset(analysis.gearset).stiffness(f_mesh * time)
    fig, axes = _new_figure(2, 1, size=(9.0, 6.5), sharex=True)
    curves: dict = {}
    for ax, first, title, names in (
        (axes[0, 0], 0, "(a) sun-planet meshes", ("sun-planet 1", "sun-planet 2")),
        (axes[1, 0], n, "(b) planet-ring meshes", ("planet 1-ring", "planet 2-ring")),
    ):
        _plot(curves, names[0], ax, time, k[:, first], "-", color="tab:blue", label=names[0])
        _plot(curves, names[1], ax, time, k[:, first + 1], "--", color="tab:red", label=names[1])
        _finish(ax, f"Fig. 2 {title}", "time (s)" if first else "", "mesh stiffness (N/m)")
    return PaperFigure("fig02_mesh_stiffness.png", fig, curves)


def fig05_mf(analysis: PaperAnalysis) -> PaperFigure:
    """Graja et al., Fig. 5: eq. (2) for planet 1 (1/m) over one carrier revolution (deg).

    Curve ``planet 1``.
    """
    mf = modulation_functions(ANGLE, analysis.gearset.geometry.planets, analysis.gearset.sensor)[:, 0]
    fig, axes = _new_figure()
    curves: dict = {}
    label = f"MF of planet 1, attenuation {100 * attenuation(analysis.gearset.sensor):.1f} %"
    _plot(curves, "planet 1", axes[0, 0], np.degrees(ANGLE), mf, label=label)
    title = "Fig. 5 Modulation function (eq. 2) over one carrier revolution"
    _finish(axes[0, 0], title, "carrier angle (deg)", "MF (1/m)")
    return PaperFigure("fig05_mf.png", fig, curves)


def fig07_mf_carrier_radius(analysis: PaperAnalysis) -> PaperFigure:
    """Graja et al., Fig. 7: eq. (2) normalised to its maximum (-) for the four carrier radii of Table 2.

    Curves ``1.0 R_c``, ``1.1 R_c``, ``1.2 R_c``, ``1.3 R_c`` over the carrier angle (deg).
    """
    fig, axes = _new_figure()
    curves: dict = {}
    for att, colour in zip(attenuations(analysis.gearset), RC_COLOURS):
        sensor = replace(analysis.gearset.sensor, carrier_radius=att.carrier_radius)
        mf = modulation_functions(ANGLE, 1, sensor)[:, 0]
        label = f"{att.factor:.1f} R_c = {att.carrier_radius:.4f} m: attenuation {100 * att.share:.1f} %"
        _plot(curves, f"{att.factor:.1f} R_c", axes[0, 0], np.degrees(ANGLE), mf / mf.max(), color=colour, label=label)
    title = f"Fig. 7 Normalised MF for R_r = {analysis.gearset.sensor.ring_radius:g} m and four carrier radii"
    _finish(axes[0, 0], title, "carrier angle (deg)", "MF / max(MF) (-)")
    return PaperFigure("fig07_mf_carrier_radius.png", fig, curves)


def fig09_mf_planets(analysis: PaperAnalysis) -> PaperFigure:
    """Graja et al., Fig. 9: eq. (2) of each planet (1/m) over the carrier angle (deg).

    Curves ``planet 1`` .. ``planet N``.
    """
    n = analysis.gearset.geometry.planets
    mf = modulation_functions(ANGLE, n, analysis.gearset.sensor)
    fig, axes = _new_figure()
    curves: dict = {}
    for i in range(n):
        _plot(curves, f"planet {i + 1}", axes[0, 0], np.degrees(ANGLE), mf[:, i], label=f"planet {i + 1}")
    _finish(axes[0, 0], f"Fig. 9 MF of the {n} planets", "carrier angle (deg)", "MF (1/m)")
    return PaperFigure("fig09_mf_four_planets.png", fig, curves)


def fig10_planet_contributions(analysis: PaperAnalysis) -> PaperFigure:
    """Graja et al., Fig. 10: V, MF and (R_r - R_c) MF V of each planet over the first revolution (s).

    Curves ``V, planet i`` (m/s^2), ``MF, planet i`` (1/m) and
    ``contribution, planet i`` (m/s^2), paper coupling.
    """
    n, time = analysis.gearset.geometry.planets, analysis.records["paper"].time[analysis.one_revolution]
    v, mf, part = contributions(analysis)
    fig, axes = _new_figure(3, n, size=(4.0 * n, 8.0), sharex=True, sharey="row")
    curves: dict = {}
    rows = (
        (v, "V", "ring y acceleration (m/s^2)", "V = ring y acc. (carrier frame)"),
        (mf, "MF", "MF (1/m)", "MF"),
        (part, "contribution", "contribution (m/s^2)", "(R_r - R_c) MF V"),
    )
    for r, (data, key, ylabel, what) in enumerate(rows):
        for i in range(n):
            _plot(curves, f"{key}, planet {i + 1}", axes[r, i], time, data[:, i], lw=0.6, color=f"C{i}")
            xlabel = "time (s)" if r == 2 else ""
            _finish(axes[r, i], f"{what}, planet {i + 1}", xlabel, ylabel if i == 0 else "", legend=False)
    fig.suptitle("Fig. 10 Contribution of each planet alone (paper coupling, one carrier revolution)")
    return PaperFigure("fig10_planet_contributions.png", fig, curves)


def fig11_superposition(analysis: PaperAnalysis) -> PaperFigure:
    """Graja et al., Fig. 11: each planet's contribution (m/s^2) alone and superposed, not summed.

    Curves ``planet i alone`` and ``superposition, planet i`` over time (s).
    """
    n, time = analysis.gearset.geometry.planets, analysis.records["paper"].time[analysis.one_revolution]
    part = contributions(analysis)[2]
    fig, axes = _new_figure(n + 1, 1, size=(10.0, 2.0 * (n + 1)), sharex=True, sharey=True)
    curves: dict = {}
    for i in range(n):
        label = f"planet {i + 1}"
        _plot(curves, f"{label} alone", axes[i, 0], time, part[:, i], lw=0.6, color=f"C{i}", label=label)
        _plot(curves, f"superposition, {label}", axes[n, 0], time, part[:, i], lw=0.6, color=f"C{i}", alpha=0.7,
              label=label)
        _finish(axes[i, 0], f"planet {i + 1} alone", "", "acc. (m/s^2)")
    _finish(axes[n, 0], "superposition (not summed)", "time (s)", "acc. (m/s^2)")
    fig.suptitle("Fig. 11 Contribution of each planet to the modulation (paper coupling)")
    return PaperFigure("fig11_superposition.png", fig, curves)


def fig12_signal(analysis: PaperAnalysis) -> PaperFigure:
    """Graja et al., Fig. 12: the transducer signal, eq. (3) (m/s^2), over the first revolution (s).

    Curve ``signal`` (paper coupling).
    """
    rec, rev = analysis.records["paper"], analysis.one_revolution
    fig, axes = _new_figure(size=(10.0, 4.5))
    curves: dict = {}
    _plot(curves, "signal", axes[0, 0], rec.time[rev], rec.signal[rev], lw=0.6, label="eq. (3), paper coupling")
    title = "Fig. 12 Overall simulated signal on the ring's y axis, one carrier revolution"
    _finish(axes[0, 0], title, "time (s)", "acceleration (m/s^2)")
    return PaperFigure("fig12_signal.png", fig, curves)


def fig14_spectrum(analysis: PaperAnalysis) -> PaperFigure:
    """Graja et al., Fig. 14: amplitude spectrum (m/s^2) of the signal up to 25 kHz.

    Curve ``paper coupling`` over frequency (Hz).
    """
    s = analysis.spectra["paper"]
    keep = s.frequency <= 25e3
    fig, axes = _new_figure(size=(10.0, 4.5))
    curves: dict = {}
    label = f"paper coupling, fs = {analysis.sample_rate / 1e3:g} kHz"
    _plot(curves, "paper coupling", axes[0, 0], s.frequency[keep], s.amplitude[keep], lw=0.7, label=label)
    axes[0, 0].set_xlim(0.0, 25e3)
    title = f"Fig. 14 Amplitude spectrum ({s.revolutions} carrier revolutions, Hann window)"
    _finish(axes[0, 0], title, "frequency (Hz)", "amplitude (m/s^2)")
    return PaperFigure("fig14_spectrum.png", fig, curves)


def fig15_zoom(analysis: PaperAnalysis) -> PaperFigure:
    """Graja et al., Fig. 15: the spectrum from 1800 to 3500 Hz on a log scale, both couplings.

    Curves ``paper coupling`` and ``per-planet coupling`` (m/s^2 over Hz,
    floored at 1e-12 of the panel's peak); marker ``paper's Table 3`` (Hz).
    """
    fig, axes = _new_figure(2, 1, size=(10.0, 7.5), sharex=True)
    curves: dict = {}
    table3 = np.array(sorted(PAPER_TABLE3.values()), dtype=float)
    for row, (ax, coupling) in enumerate(zip(axes[:, 0], COUPLINGS)):
        s = analysis.spectra[coupling]
        keep = (s.frequency >= 1800) & (s.frequency <= 3500)
        peak = s.amplitude[keep].max()
        # Exact zeros would vanish from a log axis.
        shown = np.maximum(s.amplitude[keep], peak * 1e-12)
        key = f"{coupling} coupling"
        _plot(curves, key, ax, s.frequency[keep], shown, semilogy=True, lw=0.7, label=key)
        for j, f in enumerate(table3):
            ax.axvline(f, color="grey", ls=":", lw=0.8, label="paper's Table 3" if j == 0 else None)
        ax.set_xlim(1800, 3500)
        ax.set_ylim(peak * 1e-11, peak * 3)
        title = f"Fig. 15 Zoom 1800-3500 Hz, {coupling} coupling"
        _finish(ax, title, "frequency (Hz)" if row else "", "amplitude (m/s^2)")
    return PaperFigure("fig15_zoom.png", fig, curves, {"paper's Table 3": table3})


def fig16_frames(analysis: PaperAnalysis) -> PaperFigure:
    """Beyond the paper: the spectrum near mesh harmonics 1 and 3 in the carrier frame and in the fixed frame.

    Top row: the ring's ``ring_acc_y`` (carrier frame) and ``ring_acc_fixed_x``
    (fixed frame), curves ``ring carrier, l`` and ``ring fixed, l``; bottom
    row: the paper-coupling signal with ``Sensor.frame`` carrier and fixed,
    curves ``signal carrier, l`` and ``signal fixed, l`` (m/s^2 over Hz,
    floored at 1e-9 of the panel's peak).  Markers ``f, l``, ``f - f_c, l``
    and ``f + f_c, l`` (Hz).
    """
    frames, fc, f_mesh = analysis.frames, analysis.kin.carrier_frequency_hz, analysis.kin.mesh_frequency_hz
    fig, axes = _new_figure(2, len(FRAME_HARMONICS), size=(11.0, 7.5), sharey="row")
    curves: dict = {}
    markers: dict = {}
    rows = (
        ("ring", (frames.ring["carrier"], frames.ring["fixed"]), ("ring_acc_y, carrier frame", "ring_acc_fixed_x")),
        ("signal", (frames.signal["carrier", "paper"], frames.signal["fixed", "paper"]),
         ("signal, frame = carrier", "signal, frame = fixed")),
    )
    for col, l in enumerate(FRAME_HARMONICS):
        f = l * f_mesh
        markers.update({f"f, {l}": f, f"f - f_c, {l}": f - fc, f"f + f_c, {l}": f + fc})
        for row, (key, (carrier, fixed_frame), labels) in enumerate(rows):
            ax = axes[row, col]
            keep = np.abs(carrier.frequency - f) <= 6.5 * fc
            peak = max(carrier.amplitude[keep].max(), fixed_frame.amplitude[keep].max())
            for frame, spectrum, label, style in (("carrier", carrier, labels[0], dict(color="tab:blue", lw=1.2)),
                                                  ("fixed", fixed_frame, labels[1], dict(color="tab:red", lw=0.9, ls="--"))):
                shown = np.maximum(spectrum.amplitude[keep], peak * 1e-9)
                _plot(curves, f"{key} {frame}, {l}", ax, spectrum.frequency[keep], shown, semilogy=True, label=label,
                      **style)
            for j, shift in enumerate((-1, 1)):
                ax.axvline(f + shift * fc, color="grey", ls=":", lw=0.9, label="f -/+ f_c" if j == 0 else None)
            ax.set_ylim(peak * 1e-9, peak * 3)
            whirl = {1: "forward", -1: "backward"}.get(frames.whirl[l], "no")
            what = f"ring, l = {l} ({whirl} whirl)" if key == "ring" else f"transducer signal, l = {l} (paper coupling)"
            _finish(ax, what, "frequency (Hz)" if row else "", "amplitude (m/s^2)" if col == 0 else "")
    fig.suptitle("Fig. 16 Carrier frame and fixed frame near mesh harmonics 1 and 3 (beyond the paper)")
    return PaperFigure("fig16_frames.png", fig, curves, markers)


FIGURES = (
    fig02_mesh_stiffness,
    fig05_mf,
    fig07_mf_carrier_radius,
    fig09_mf_planets,
    fig10_planet_contributions,
    fig11_superposition,
    fig12_signal,
    fig14_spectrum,
    fig15_zoom,
    fig16_frames,
)


def draw_all(analysis: PaperAnalysis) -> list[PaperFigure]:
    """Every figure of :data:`FIGURES`, in order."""
    return [draw(analysis) for draw in FIGURES]
