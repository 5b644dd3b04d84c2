"""The stability chart as a figure: largest Floquet multiplier over sun speed.

One panel: rho (the largest |Floquet multiplier| per mesh cycle) against sun
speed in rpm, the stability limit rho = 1 as a dashed line, unstable speeds
as red dots, the predicted parametric-resonance zones as shaded bands (centre
+- first-order half-width; orange where first-order theory says the damping
does not suppress them, grey otherwise) and the operating point as a dotted
line.  Drawn with matplotlib's object-oriented Figure API (Agg, no pyplot
state).  docs/stability.md explains how to read it.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np
from matplotlib.figure import Figure

from ..config.checks import RPM
from ..dynamics.stability import StabilityChart

__all__ = ["ChartFigure", "draw_stability_chart"]

DPI = 120
_OPEN_COLOUR, _CLOSED_COLOUR = "tab:orange", "0.6"


@dataclass(frozen=True, eq=False)
class ChartFigure:
    """The figure and exactly the data drawn on it.

    Attributes
    ----------
    figure : matplotlib.figure.Figure
    speeds_rpm : ndarray (K,)
        Abscissa of the multiplier curve (rpm).
    multipliers : ndarray (K,)
        Ordinate of the multiplier curve (-).
    zone_bands_rpm : ndarray (Z, 2)
        Low and high edge of each shaded zone band (rpm).
    """

    figure: Figure
    speeds_rpm: np.ndarray
    multipliers: np.ndarray
    zone_bands_rpm: np.ndarray

    def save(self, path) -> Path:
        """Write the figure as PNG (``path``, str or Path) and return the path.

        Raises
        ------
        OSError
            If the file cannot be written.
        """
        path = Path(path)
        self.figure.savefig(path, dpi=DPI, format="png")
        return path


def draw_stability_chart(chart: StabilityChart, *, operating_rpm: float | None = None, title: str | None = None) -> ChartFigure:
    """Draw ``chart``: rho over rpm, the rho = 1 line, unstable speeds and the predicted zones.

    Parameters
    ----------
    chart : StabilityChart
    operating_rpm : float, optional
        Sun speed of the operating point to mark (rpm).
    title : str, optional
        Figure title; default names the speed range and the count of unstable speeds.

    Returns
    -------
    ChartFigure
    """
    rpm = chart.rpm
    rho = chart.multipliers
    fig = Figure(figsize=(9.0, 4.5), dpi=DPI, layout="constrained")
    ax = fig.subplots()
    bands = np.array([[z.input_speed - z.half_width, z.input_speed + z.half_width] for z in chart.zones]) / RPM
    bands = bands.reshape(-1, 2)
    for (low, high), zone in zip(bands, chart.zones):
        ax.axvspan(low, high, color=_OPEN_COLOUR if zone.opens else _CLOSED_COLOUR, alpha=0.25, lw=0)
    ax.plot(rpm, rho, color="tab:blue", lw=1.2, label="largest |Floquet multiplier|")
    ax.axhline(1.0, color="k", ls="--", lw=1.0, label="stability limit (1)")
    unstable = ~chart.stable
    if unstable.any():
        ax.plot(rpm[unstable], rho[unstable], "o", color="tab:red", ms=3, label="unstable (refused)")
    if operating_rpm is not None:
        ax.axvline(operating_rpm, color="k", ls=":", lw=1.0, label=f"operating point ({operating_rpm:.6g} rpm)")
    # Legend proxies for the two kinds of zone band.
    ax.fill_between([], [], color=_OPEN_COLOUR, alpha=0.25, label="predicted zone, opens (first order)")
    ax.fill_between([], [], color=_CLOSED_COLOUR, alpha=0.25, label="predicted zone, damped out")
    ax.set_xlim(rpm[0], rpm[-1])
    ax.set_xlabel("sun speed (rpm)")
    ax.set_ylabel("largest |Floquet multiplier| per mesh cycle (-)")
    count = int(unstable.sum())
    ax.set_title(title or f"Stability of the free vibration, {rpm[0]:.6g}-{rpm[-1]:.6g} rpm: {count} of {rpm.size} speeds unstable")
    ax.grid(True, alpha=0.4)
    ax.legend(loc="best", fontsize="small")
    return ChartFigure(fig, rpm.copy(), rho.copy(), bands)
