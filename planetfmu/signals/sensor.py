"""Ring-mounted transducer: the paper's modulation function and eq. (3).

A planet n at carrier angle theta_c (fixed frame) sits at theta_c + psi_n,
psi_n = 2*pi*(n-1)/N.  Its distance to a transducer at angle theta_s on the
ring (law of cosines, the paper's eq. 1, generalised to any transducer angle):

    U_n = sqrt(R_r^2 + R_c^2 - 2*R_r*R_c*cos(theta_c + psi_n - theta_s))

For theta_s = pi/2 this is the paper's sqrt(R_r^2 + R_c^2 - 2 R_r R_c sin(theta_c)).
The modulation function (eq. 2) is MF_n = 1/U_n (1/m).  The recorded signal
(eq. 3) is

    signal = (R_r - R_c) * sum_n MF_n * V_n        (m/s^2)

scaled by (R_r - R_c) so that it stays an acceleration and equals V_n at the
closest approach of planet n.  The paper's eq. (3) writes the phase as
i*2*pi/N for i = 1..N; this module numbers planets like the dynamic model
(planet 1 at psi = 0), which only relabels planets.

The classic window of the paper's Fig. 6 ("hann") is, for comparison,

    w_n = alpha * (1 - beta*(1 - cos(theta_c + psi_n - theta_s))/2)

alpha at closest approach and alpha*(1 - beta) farthest; alpha = beta = 1 is
the Hann window that vanishes when the planet is farthest.  Its MF is
w_n/(R_r - R_c) so that both windows enter eq. (3) alike.

Frames: with ``frame = "carrier"`` (the paper) the transducer reads V_n as it
is.  With ``frame = "fixed"`` it sits on the housing and measures along its
radial axis at theta_s; planet n's ring-mesh force acts on the ring along
the line of action, which turns with the carrier.  A compressive force pushes
the ring along the fixed-frame angle theta_c + psi_n + alpha - pi/2 (minus
the ring part (-sin psi_r, cos psi_r) of the deflection gradient of
planetfmu.dynamics.model, psi_r = psi_n + alpha), so the transducer reads
V_n times the cosine between that direction and its axis:

    p_n = cos(theta_c + psi_n + alpha - pi/2 - theta_s) = sin(theta_c + psi_n - theta_s + alpha)

    signal = (R_r - R_c) * sum_n MF_n * p_n * V_n        (frame = "fixed")

Couplings: ``paper`` uses the ring's y acceleration in the carrier frame for
every V_n, as the paper did; ``per-planet`` uses V_n = v_n, planet n's own
ring-mesh vibration.  :func:`coupling_sources` is the one definition of a
coupling (the gearbox channel feeding each V_n); the batch run
(:func:`coupled_vibrations`), the fmpy master's wiring and the OSP/SSP
connections (:func:`sensor_connections`) all derive from it.
"""

from __future__ import annotations

import math
from functools import lru_cache

import numpy as np

from ..config import Sensor
from ..config.checks import require_finite
from ..dynamics.channels import ChannelLayout
from .couplings import COUPLINGS, coupling_sources, sensor_connections

__all__ = [
    "COUPLINGS",
    "modulation_functions",
    "projections",
    "attenuation",
    "sensor_signal",
    "coupling_sources",
    "sensor_connections",
    "coupled_vibrations",
    "transducer_sample",
    "check_transducer_inputs",
]


@lru_cache(maxsize=None)
def _planet_phases(planets: int) -> tuple[float, ...]:
    # psi_n as plain floats, computed once per N (the FMU's step reads them).
    return tuple(2 * math.pi * n / planets for n in range(planets))


def _modulation(delta, sensor: Sensor, xp):
    """MF (1/m) at relative angle(s) ``delta`` = theta_c + psi_n - theta_s (rad).

    The one formula of eq. (2) and the hann window, written so that ``xp`` may
    be :mod:`math` (a float, for a co-simulation step where numpy's per-call
    overhead would dominate) or :mod:`numpy` (arrays).
    """
    rr, rc = sensor.ring_radius, sensor.carrier_radius
    if sensor.window == "distance":
        return 1.0 / xp.sqrt(rr * rr + rc * rc - 2 * rr * rc * xp.cos(delta))
    if sensor.window == "hann":
        return sensor.hann_alpha * (1 - sensor.hann_beta * (1 - xp.cos(delta)) / 2) / (rr - rc)
    raise ValueError(f"sensor.window must be 'distance' or 'hann', got {sensor.window!r}")


def _projection(delta, pressure_angle, xp):
    """p_n at relative angle(s) ``delta`` = theta_c + psi_n - theta_s (rad): sin(delta + alpha) (-)."""
    return xp.sin(delta + pressure_angle)


def _phases(planets) -> tuple[float, ...]:
    """psi_n (rad) from a planet count (equally spaced) or the planets' own angles."""
    if isinstance(planets, (int, np.integer)):
        return _planet_phases(int(planets))
    return tuple(float(angle) for angle in planets)


def modulation_functions(carrier_angle, planets, sensor: Sensor) -> np.ndarray:
    """MF of every planet at the given carrier angle(s) (1/m).

    Parameters
    ----------
    carrier_angle : array_like
        Carrier angle(s) theta_c in the fixed frame (rad).
    planets : int or sequence of float
        Number of planets N (equally spaced), or each planet's angle psi_n
        on the carrier (rad), e.g. ``GearSet.planet_angles()`` with
        position errors.
    sensor : Sensor
        Radii (m), transducer angle (rad), window and its parameters.

    Returns
    -------
    ndarray, shape ``carrier_angle.shape + (N,)``

    Raises
    ------
    ValueError
        If ``sensor.window`` is neither "distance" nor "hann".
    """
    delta = np.asarray(carrier_angle, dtype=float)[..., None] + np.array(_phases(planets)) - sensor.angle
    return _modulation(delta, sensor, np)


def projections(carrier_angle, planets, sensor: Sensor, pressure_angle: float) -> np.ndarray | None:
    """What a fixed-frame transducer reads of each planet's vibration: p_n (-), or None in the carrier frame.

    p_n = sin(theta_c + psi_n - theta_s + alpha), the cosine between the
    direction in which planet n's compressive ring-mesh force pushes the ring
    (fixed-frame angle theta_c + psi_n + alpha - pi/2) and the transducer's
    radial axis at theta_s (docs/model.md, 'Sensor').

    Parameters
    ----------
    carrier_angle : array_like
        theta_c in the fixed frame (rad).
    planets : int or sequence of float
        N (equally spaced) or each planet's psi_n (rad), as for
        :func:`modulation_functions`.
    sensor : Sensor
        Its ``frame`` and ``angle`` theta_s (rad).
    pressure_angle : float
        alpha (rad), the gear set's ``geometry.pressure_angle``.

    Returns
    -------
    ndarray, shape ``carrier_angle.shape + (N,)``, or None for ``frame = "carrier"``

    Raises
    ------
    ValueError
        If ``sensor.frame`` is neither "carrier" nor "fixed".
    """
    if _reads_fixed_frame(sensor):
        delta = np.asarray(carrier_angle, dtype=float)[..., None] + np.array(_phases(planets)) - sensor.angle
        return _projection(delta, pressure_angle, np)
    return None


def _reads_fixed_frame(sensor: Sensor) -> bool:
    if sensor.frame == "fixed":
        return True
    if sensor.frame == "carrier":
        return False
    raise ValueError(f"sensor.frame must be 'carrier' or 'fixed', got {sensor.frame!r}")


def attenuation(sensor: Sensor) -> float:
    """Farthest over closest MF value (-): (R_r - R_c)/(R_r + R_c) for eq. (2).

    The share of a planet's vibration the transducer still records when the
    planet is farthest (the paper's "about 18 %" for Table 1).

    Parameters
    ----------
    sensor : Sensor

    Returns
    -------
    float
    """
    angles = np.array([sensor.angle, sensor.angle + math.pi])
    mf = modulation_functions(angles, 1, sensor)[:, 0]
    return float(mf[1] / mf[0])


def coupled_vibrations(coupling: str, ring_acc_y, planet_vibrations) -> np.ndarray:
    """The carrier-frame vibrations V_n that eq. (3) modulates (m/s^2).

    Parameters
    ----------
    coupling : {"paper", "per-planet"}
        Which channel feeds each V_n (:func:`coupling_sources`).
    ring_acc_y : array_like, shape (K,)
        Ring y acceleration in the carrier frame (m/s^2).
    planet_vibrations : array_like, shape (K, N)
        v_n of every planet (m/s^2).

    Returns
    -------
    ndarray, shape (K, N)

    Raises
    ------
    ValueError
        If ``coupling`` is not one of :data:`COUPLINGS`.
    """
    v = np.asarray(planet_vibrations, dtype=float)
    layout = ChannelLayout(v.shape[-1])
    names = layout.names
    channels = {names[layout.ring_acc_y]: np.asarray(ring_acc_y, dtype=float)}
    channels.update(zip(names[layout.v], np.moveaxis(v, -1, 0)))
    return np.stack([channels[name] for name in coupling_sources(coupling, layout.planets)], axis=-1)


def sensor_signal(modulation, vibrations, sensor: Sensor, projection=None) -> np.ndarray:
    """Eq. (3) scaled by (R_r - R_c): the transducer's acceleration (m/s^2).

    Parameters
    ----------
    modulation : array_like, shape (K, N)
        MF of every planet (1/m), from :func:`modulation_functions`.
    vibrations : array_like, shape (K, N)
        V_n (m/s^2), from :func:`coupled_vibrations`.
    sensor : Sensor
    projection : array_like, shape (K, N), optional
        p_n from :func:`projections`; required for ``sensor.frame = "fixed"``,
        not used in the carrier frame.

    Returns
    -------
    ndarray, shape (K,)

    Raises
    ------
    ValueError
        If ``sensor.frame`` is "fixed" and no ``projection`` is given, or
        neither "carrier" nor "fixed".
    """
    weights = np.asarray(modulation)
    if _reads_fixed_frame(sensor):
        if projection is None:
            raise ValueError("sensor.frame = 'fixed' needs each planet's projection p_n (signals.sensor.projections)")
        weights = weights * np.asarray(projection)
    return (sensor.ring_radius - sensor.carrier_radius) * np.sum(weights * np.asarray(vibrations), axis=-1)


def transducer_sample(
    carrier_angle: float, vibrations, sensor: Sensor, planet_angles=None, pressure_angle: float | None = None,
) -> tuple[float, list[float]]:
    """Signal (m/s^2) and every planet's MF (1/m) at one instant.

    :func:`modulation_functions` and :func:`sensor_signal` for one carrier
    angle, in plain Python floats through the same formula, for a
    co-simulation step.

    Parameters
    ----------
    carrier_angle : float
        theta_c (rad).
    vibrations : sequence of float
        V_1..V_N (m/s^2).
    sensor : Sensor
    planet_angles : sequence of float, optional
        psi_n of each planet (rad); default equally spaced.
    pressure_angle : float, optional
        alpha (rad); required for ``sensor.frame = "fixed"`` (:func:`projections`).

    Returns
    -------
    signal : float
    mf : list of float, length N

    Raises
    ------
    ValueError
        If ``sensor.window`` is neither "distance" nor "hann", ``sensor.frame``
        neither "carrier" nor "fixed", or "fixed" without ``pressure_angle``.
    """
    angle = sensor.angle
    phases = _planet_phases(len(vibrations)) if planet_angles is None else planet_angles
    mf = [_modulation(carrier_angle + psi - angle, sensor, math) for psi in phases]
    if _reads_fixed_frame(sensor):
        if pressure_angle is None:
            raise ValueError("sensor.frame = 'fixed' needs the gear set's pressure angle")
        weights = [m * _projection(carrier_angle + psi - angle, pressure_angle, math) for m, psi in zip(mf, phases)]
    else:
        weights = mf
    signal = (sensor.ring_radius - sensor.carrier_radius) * math.fsum(m * v for m, v in zip(weights, vibrations))
    return signal, mf


def check_transducer_inputs(carrier_angle: float, vibrations) -> None:
    """Refuse a transducer sample from inputs that are not finite numbers.

    Parameters
    ----------
    carrier_angle : float
        Carrier angle (rad).
    vibrations : sequence of float
        V_1..V_N (m/s^2).

    Raises
    ------
    InputError
        Naming the first input that is not a finite number (``carrier_angle``
        or ``v_n``, as the sensor FMU's inputs are named).
    """
    require_finite("carrier_angle", carrier_angle)
    for n, value in enumerate(vibrations, start=1):
        require_finite(f"v_{n}", value)
