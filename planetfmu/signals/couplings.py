"""Which carrier-frame vibration eq. (3) modulates for each planet: the couplings.

One definition serves the library (:func:`planetfmu.signals.sensor.coupled_vibrations`),
the fmpy master's wiring and the OSP/SSP connections.  Plain Python: the
command line reads :data:`COUPLINGS` without loading numpy.
"""

from __future__ import annotations

__all__ = ["COUPLINGS", "coupling_sources", "sensor_connections"]

COUPLINGS = ("paper", "per-planet")


def coupling_sources(coupling: str, planets: int) -> list[str]:
    """The gearbox channel feeding each sensor input V_1..V_N under ``coupling``.

    Parameters
    ----------
    coupling : {"paper", "per-planet"}
        ``paper``: ``ring_acc_y`` for every planet; ``per-planet``: ``v_n`` for planet n.
    planets : int
        Number of planets N.

    Returns
    -------
    list of str, length N
        Channel names of :class:`planetfmu.dynamics.channels.ChannelLayout`,
        which are also the gearbox FMU's output names.

    Raises
    ------
    ValueError
        If ``coupling`` is not one of :data:`COUPLINGS`.
    """
    if coupling == "paper":
        return ["ring_acc_y"] * planets
    if coupling == "per-planet":
        return [f"v_{n}" for n in range(1, planets + 1)]
    raise ValueError(f"coupling must be one of {', '.join(COUPLINGS)}, got {coupling!r}")


def sensor_connections(coupling: str, planets: int) -> list[tuple[str, str]]:
    """(gearbox output, sensor input) pairs that wire the FMU chain under ``coupling``.

    The carrier angle first, then the source of every ``v_n`` from
    :func:`coupling_sources`.

    Parameters
    ----------
    coupling : {"paper", "per-planet"}
    planets : int
        Number of planets N.

    Returns
    -------
    list of (str, str), length N + 1

    Raises
    ------
    ValueError
        If ``coupling`` is not one of :data:`COUPLINGS`.
    """
    sources = coupling_sources(coupling, planets)
    return [("carrier_angle", "carrier_angle")] + [(source, f"v_{n}") for n, source in enumerate(sources, start=1)]
