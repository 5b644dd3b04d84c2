"""Run-up figures: a spectrogram and an order map with the natural frequencies and the mesh harmonics drawn over.

A run-up sweeps the mesh harmonics k*Zr*f_c across the natural frequencies.
Where a harmonic meets a mode it can excite and the sensor can see, the
response peaks (a resonance crossing).  Which modes those are follows from
the cyclic symmetry of equally spaced planets (Parker 2000; docs/model.md,
'Mesh phasing'): :func:`excited_mode_type` gives the type mesh harmonic k
excites, and the ``paper`` coupling, which modulates the ring's translation,
sees only translational modes (rotational and planet modes leave the ring's
centre still).

Each figure function returns a :class:`~.figures.PaperFigure` whose
``curves`` hold every overlay exactly as drawn (like the paper's figures),
so a test can check them against the physics.  Imported only by study
scripts (it needs matplotlib).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from matplotlib.figure import Figure

from ..config import GearSet
from ..dynamics.modes import Mode
from ..errors import InputError
from ..signals.orders import OrderMap, OrderTrack, Spectrogram
from .figures import DPI, Curve, PaperFigure

__all__ = [
    "VISIBLE_TYPES",
    "Crossing",
    "excited_mode_type",
    "resonance_crossings",
    "spectrogram_figure",
    "order_map_figure",
]

# Mode types the paper coupling (the ring's y translation, carrier frame) sees.
VISIBLE_TYPES = ("translational", "coupled")
DYNAMIC_RANGE_DB = 60.0  # colour scale: the strongest value down to this many dB below it
_HIDDEN_STYLE = dict(color="0.75", ls=":", lw=0.9)
_VISIBLE_STYLE = dict(color="tab:red", ls="-", lw=0.9, alpha=0.9)
_MESH_STYLE = dict(color="white", ls="--", lw=0.9)


def excited_mode_type(gearset: GearSet, harmonic: int) -> str:
    """The mode type mesh harmonic ``harmonic`` excites (Parker 2000).

    With N >= 3 equally spaced planets and in-phase sun and ring meshes of
    each planet, harmonic l excites only rotational modes when l*Zs/N is an
    integer, only translational modes when (l*Zs + 1)/N or (l*Zs - 1)/N is,
    and only planet modes otherwise.  With fewer planets there is no such
    selection: ``"coupled"``.

    Parameters
    ----------
    gearset : GearSet
    harmonic : int
        Mesh harmonic l >= 1.

    Returns
    -------
    {"rotational", "translational", "planet", "coupled"}

    Raises
    ------
    InputError
        If ``harmonic`` is not an integer >= 1.
    """
    if isinstance(harmonic, bool) or not isinstance(harmonic, (int, np.integer)) or harmonic < 1:
        raise InputError(f"harmonic must be an integer >= 1, got {harmonic!r}")
    n, zs = gearset.geometry.planets, gearset.geometry.sun_teeth
    if n < 3:
        return "coupled"
    if (harmonic * zs) % n == 0:
        return "rotational"
    if (harmonic * zs + 1) % n == 0 or (harmonic * zs - 1) % n == 0:
        return "translational"
    return "planet"


@dataclass(frozen=True)
class Crossing:
    """A mesh harmonic passing a natural frequency during a run.

    Attributes
    ----------
    harmonic : int
        Mesh harmonic k (-).
    mode : Mode
        The natural mode crossed.
    carrier_frequency : float
        f_c (Hz) at which k*Zr*f_c equals the natural frequency.
    excited : bool
        Whether harmonic k excites the mode's type (:func:`excited_mode_type`).
    visible : bool
        Whether it is excited and of a type in :data:`VISIBLE_TYPES`, so that
        the paper coupling shows a resonance.
    """

    harmonic: int
    mode: Mode
    carrier_frequency: float
    excited: bool
    visible: bool


def resonance_crossings(
    gearset: GearSet, modes: Sequence[Mode], carrier_range: tuple[float, float], harmonics: Sequence[int] = (1, 2, 3),
) -> list[Crossing]:
    """Every crossing of a mesh harmonic with an elastic natural frequency within a carrier-speed range.

    Parameters
    ----------
    gearset : GearSet
    modes : sequence of Mode
        Natural modes (e.g. :func:`planetfmu.natural_modes`); 0 Hz modes are skipped.
    carrier_range : (float, float)
        Lowest and highest carrier rotation frequency of the run (Hz), > 0.
    harmonics : sequence of int
        Mesh harmonics k >= 1.

    Returns
    -------
    list of Crossing
        Ordered by carrier frequency.

    Raises
    ------
    InputError
        If the range is not two finite frequencies 0 < low <= high, or a harmonic is invalid.
    """
    low, high = (float(v) for v in carrier_range)
    if not (math.isfinite(low) and math.isfinite(high) and 0 < low <= high):
        raise InputError(f"carrier_range must be two frequencies 0 < low <= high (Hz), got {carrier_range!r}")
    zr = gearset.geometry.ring_teeth
    crossings = []
    for k in harmonics:
        kind = excited_mode_type(gearset, k)
        for mode in modes:
            if mode.frequency_hz <= 0:
                continue
            fc = mode.frequency_hz / (k * zr)
            if low <= fc <= high:
                excited = kind == "coupled" or mode.type == kind
                crossings.append(Crossing(int(k), mode, fc, excited, excited and mode.type in VISIBLE_TYPES))
    return sorted(crossings, key=lambda c: c.carrier_frequency)


def _levels(amplitude: np.ndarray) -> np.ndarray:
    peak = float(np.max(amplitude)) if amplitude.size else 0.0
    if not peak > 0:
        return np.full(amplitude.shape, -DYNAMIC_RANGE_DB)
    return 20 * np.log10(np.maximum(amplitude / peak, 10 ** (-DYNAMIC_RANGE_DB / 20)))


def _mode_label(mode: Mode, visible: bool) -> str:
    seen = "seen" if visible else "not seen"
    return f"{mode.frequency_hz:.0f} Hz {mode.type} ({seen})"


def _check_modes(modes) -> list[Mode]:
    modes = list(modes)
    if not all(isinstance(m, Mode) for m in modes):
        raise InputError("modes must be planetfmu Mode objects (planetfmu.natural_modes)")
    return [m for m in modes if m.frequency_hz > 0]


def spectrogram_figure(
    spectra: Spectrogram, *, modes: Sequence[Mode], mesh_time, mesh_frequency, harmonics: Sequence[int] = (1, 2, 3),
    title: str = "Run-up: spectrogram of the transducer signal",
) -> PaperFigure:
    """Spectrogram (dB re its largest value) over time with natural frequencies and mesh harmonics.

    Parameters
    ----------
    spectra : Spectrogram
        E.g. :func:`planetfmu.signals.orders.spectrogram` of ``record.signal``.
    modes : sequence of Mode
        Natural modes drawn as horizontal lines (solid red: types in
        :data:`VISIBLE_TYPES`; dotted grey: the others) up to the top frequency.
    mesh_time, mesh_frequency : array_like (M,)
        Instants (s) and the kinematic mesh frequency Zr*f_c there (Hz);
        harmonic k is drawn at k times it.
    harmonics : sequence of int
        Mesh harmonics drawn.
    title : str

    Returns
    -------
    PaperFigure
        ``run_up_spectrogram.png``; curves ``mode <f> Hz`` (time, constant
        f_n) and ``mesh harmonic k`` (time, k*f_mesh).

    Raises
    ------
    InputError
        If the mesh arrays differ in length or ``modes`` holds something else than Modes.
    """
    t_mesh, f_mesh = np.asarray(mesh_time, dtype=float), np.asarray(mesh_frequency, dtype=float)
    if t_mesh.shape != f_mesh.shape or t_mesh.ndim != 1:
        raise InputError("mesh_time and mesh_frequency must be 1-D arrays of one length")
    elastic = _check_modes(modes)
    fig = Figure(figsize=(10.0, 5.5), dpi=DPI, layout="constrained")
    ax = fig.subplots()
    image = ax.pcolormesh(spectra.time, spectra.frequency, _levels(spectra.amplitude).T, shading="nearest",
                          cmap="viridis", vmin=-DYNAMIC_RANGE_DB, vmax=0.0, rasterized=True)
    curves: dict = {}
    top = float(spectra.frequency[-1])
    span = np.array([spectra.time[0], spectra.time[-1]])
    labelled = set()
    for mode in elastic:
        if mode.frequency_hz > top:
            continue
        visible = mode.type in VISIBLE_TYPES
        key = f"mode {mode.frequency_hz:.1f} Hz"
        curves[key] = Curve(span, np.full(2, mode.frequency_hz))
        group = "natural frequency, translational (seen by the sensor)" if visible else "natural frequency, rotational or planet (not seen)"
        ax.plot(span, [mode.frequency_hz] * 2, label=None if group in labelled else group,
                **(_VISIBLE_STYLE if visible else _HIDDEN_STYLE))
        labelled.add(group)
    for k in harmonics:
        key = f"mesh harmonic {k}"
        curves[key] = Curve(t_mesh, k * f_mesh)
        ax.plot(t_mesh, k * f_mesh, label="mesh harmonics k Zr f_c" if k == harmonics[0] else None, **_MESH_STYLE)
        inside = k * f_mesh <= top
        if inside.any():
            i = int(np.flatnonzero(inside)[-1])
            ax.annotate(f"{k}x", (t_mesh[i], k * f_mesh[i]), color="white", fontsize="small",
                        xytext=(3, 3), textcoords="offset points")
    ax.set_ylim(0.0, top)
    ax.set_xlim(spectra.time[0], spectra.time[-1])
    ax.set_xlabel("time (s)")
    ax.set_ylabel("frequency (Hz)")
    ax.set_title(f"{title} ({1e3 * spectra.window_duration:.0f} ms Hann windows)")
    ax.legend(loc="upper left", fontsize="small", facecolor="0.15", labelcolor="white", framealpha=0.8)
    fig.colorbar(image, ax=ax, label="amplitude (dB re the largest)")
    return PaperFigure("run_up_spectrogram.png", fig, curves)


def order_map_figure(
    orders: OrderMap, *, modes: Sequence[Mode], mesh_order: float, harmonics: Sequence[int] = (1, 2, 3),
    speed_scale: float = 1.0, speed_label: str = "rotation frequency (Hz)", reference: str = "carrier",
    tracks: Sequence[OrderTrack] = (), title: str = "Run-up: order map of the transducer signal",
) -> PaperFigure:
    """Order map (dB re its largest value) over speed, with natural frequencies as curves order = f_n/f_rot.

    Parameters
    ----------
    orders : OrderMap
        E.g. :func:`planetfmu.signals.orders.order_map` of the record's
        carrier angle and signal.
    modes : sequence of Mode
        Natural modes, drawn at order f_n/f_rot (solid red: types in
        :data:`VISIBLE_TYPES`; dotted grey: the others).
    mesh_order : float
        Order of the mesh fundamental in the map's rotation (Zr for the carrier).
    harmonics : sequence of int
        Mesh harmonics drawn (horizontal lines at k*mesh_order).
    speed_scale : float
        The abscissa is ``speed_scale`` times the rotation frequency (default
        1: Hz); e.g. 60*(Zs + Zr)/Zs for the sun speed in rpm from carrier orders.
    speed_label : str
        Label of that abscissa.
    reference : str
        Name of the rotation the orders count (for the axis label).
    tracks : sequence of OrderTrack
        Tracked orders drawn as amplitude curves in a lower panel (dB re the
        largest of them), against ``speed_scale`` times their rotation frequency.
    title : str

    Returns
    -------
    PaperFigure
        ``run_up_order_map.png``; curves ``mode <f> Hz`` (abscissa,
        f_n/f_rot), ``mesh harmonic k`` and ``track <order>`` (abscissa, dB).

    Raises
    ------
    InputError
        If ``speed_scale`` is not a finite number > 0, or ``modes`` holds something else than Modes.
    """
    if isinstance(speed_scale, bool) or not isinstance(speed_scale, (int, float)) or not (
        math.isfinite(speed_scale) and speed_scale > 0
    ):
        raise InputError(f"speed_scale must be a finite number > 0, got {speed_scale!r}")
    f_rot = orders.rotation_frequency
    x = speed_scale * f_rot
    elastic = _check_modes(modes)
    fig = Figure(figsize=(10.0, 7.5 if tracks else 5.5), dpi=DPI, layout="constrained")
    if tracks:
        ax, lower = fig.subplots(2, 1, sharex=True, height_ratios=(3, 1.3))
    else:
        ax, lower = fig.subplots(), None
    image = ax.pcolormesh(x, orders.order, _levels(orders.amplitude).T, shading="nearest", cmap="viridis",
                          vmin=-DYNAMIC_RANGE_DB, vmax=0.0, rasterized=True)
    curves: dict = {}
    top = float(orders.order[-1])
    labelled = set()
    for mode in elastic:
        order = mode.frequency_hz / f_rot
        if order.min() > top:
            continue
        visible = mode.type in VISIBLE_TYPES
        curves[f"mode {mode.frequency_hz:.1f} Hz"] = Curve(x, order)
        group = "f_n / f_rot, translational (seen by the sensor)" if visible else "f_n / f_rot, rotational or planet (not seen)"
        ax.plot(x, order, label=None if group in labelled else group, **(_VISIBLE_STYLE if visible else _HIDDEN_STYLE))
        labelled.add(group)
    span = np.array([x[0], x[-1]])
    for k in harmonics:
        curves[f"mesh harmonic {k}"] = Curve(span, np.full(2, k * mesh_order))
        ax.plot(span, [k * mesh_order] * 2, label="mesh harmonics k Zr" if k == harmonics[0] else None, **_MESH_STYLE)
    ax.set_ylim(0.0, top)
    ax.set_xlim(min(x[0], *(speed_scale * t.rotation_frequency[0] for t in tracks)),
                max(x[-1], *(speed_scale * t.rotation_frequency[-1] for t in tracks)))
    ax.set_ylabel(f"order of the {reference} rotation (-)")
    ax.set_title(f"{title} ({orders.revolutions:g}-revolution Hann segments)")
    ax.legend(loc="upper right", fontsize="small", facecolor="0.15", labelcolor="white", framealpha=0.8)
    fig.colorbar(image, ax=ax, label="amplitude (dB re the largest)")
    if lower is not None:
        largest = max(float(np.max(t.amplitude)) for t in tracks)
        for track in tracks:
            xt = speed_scale * track.rotation_frequency
            level = 20 * np.log10(np.maximum(track.amplitude / largest, 1e-6))
            curves[f"track {track.order:g}"] = Curve(xt, level)
            hidden = " (below the scale)" if level.max() < -DYNAMIC_RANGE_DB else ""
            lower.plot(xt, level, lw=0.9, label=f"order {track.order:g}{hidden}")
        lower.set_ylim(-DYNAMIC_RANGE_DB, 3.0)
        lower.set_ylabel("tracked order (dB)")
        lower.grid(True, alpha=0.4)
        lower.legend(loc="lower right", fontsize="small")
        lower.set_xlabel(speed_label)
    else:
        ax.set_xlabel(speed_label)
    return PaperFigure("run_up_order_map.png", fig, curves)
