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

Couplings: ``paper`` uses the ring's y acceleration in the carrier frame for
every V_n, as the paper did; ``per-planet`` uses V_n = v_n, planet n's own
ring-mesh vibration.
"""

from __future__ import annotations

import math

import numpy as np

from ..config import Sensor

__all__ = [
    "COUPLINGS",
    "modulation_functions",
    "attenuation",
    "sensor_signal",
    "coupled_vibrations",
    "transducer_sample",
]

COUPLINGS = ("paper", "per-planet")


def _relative_angles(carrier_angle, planets: int, sensor_angle: float) -> np.ndarray:
    psi = 2 * math.pi * np.arange(planets) / planets
    return np.asarray(carrier_angle, dtype=float)[..., None] + psi - sensor_angle


def modulation_functions(carrier_angle, planets: int, sensor: Sensor) -> np.ndarray:
    """MF of every planet at the given carrier angle(s) (1/m).

    Parameters
    ----------
    carrier_angle : array_like
        Carrier angle(s) theta_c in the fixed frame (rad).
    planets : int
        Number of planets N.
    sensor : Sensor
        Radii (m), transducer angle (rad), window and its parameters.

    Returns
    -------
    ndarray, shape ``carrier_angle.shape + (N,)``
    """
    delta = _relative_angles(carrier_angle, planets, sensor.angle)
    rr, rc = sensor.ring_radius, sensor.carrier_radius
    if sensor.window == "distance":
        return 1.0 / np.sqrt(rr**2 + rc**2 - 2 * rr * rc * np.cos(delta))
    if sensor.window == "hann":
        window = sensor.hann_alpha * (1 - sensor.hann_beta * (1 - np.cos(delta)) / 2)
        return window / (rr - rc)
    raise ValueError(f"sensor.window must be 'distance' or 'hann', got {sensor.window!r}")


def attenuation(sensor: Sensor) -> float:
    """Farthest over closest MF value (-): (R_r - R_c)/(R_r + R_c) for eq. (2).

    The share of a planet's vibration the transducer still records when the
    planet is farthest (the paper's "about 18 %" for Table 1).
    """
    angles = np.array([sensor.angle, sensor.angle + math.pi])
    mf = modulation_functions(angles, 1, sensor)[:, 0]
    return float(mf[1] / mf[0])


def coupled_vibrations(coupling: str, ring_acc_y, planet_vibrations) -> np.ndarray:
    """The carrier-frame vibrations V_n that eq. (3) modulates (m/s^2).

    Parameters
    ----------
    coupling : {"paper", "per-planet"}
    ring_acc_y : array_like, shape (K,)
        Ring y acceleration in the carrier frame (m/s^2).
    planet_vibrations : array_like, shape (K, N)
        v_n of every planet (m/s^2).
    """
    v = np.asarray(planet_vibrations, dtype=float)
    if coupling == "paper":
        return np.repeat(np.asarray(ring_acc_y, dtype=float)[:, None], v.shape[1], axis=1)
    if coupling == "per-planet":
        return v
    raise ValueError(f"coupling must be one of {', '.join(COUPLINGS)}, got {coupling!r}")


def sensor_signal(modulation, vibrations, sensor: Sensor) -> np.ndarray:
    """Eq. (3) scaled by (R_r - R_c): the transducer's acceleration (m/s^2).

    Parameters
    ----------
    modulation : array_like, shape (K, N)
        MF of every planet (1/m), from :func:`modulation_functions`.
    vibrations : array_like, shape (K, N)
        V_n (m/s^2), from :func:`coupled_vibrations`.
    """
    return (sensor.ring_radius - sensor.carrier_radius) * np.sum(
        np.asarray(modulation) * np.asarray(vibrations), axis=-1
    )


def transducer_sample(carrier_angle: float, vibrations, sensor: Sensor) -> tuple[float, list[float]]:
    """Signal (m/s^2) and every planet's MF (1/m) at one instant.

    The scalar form of :func:`modulation_functions` and :func:`sensor_signal`
    in plain Python floats, for a co-simulation step where numpy's per-call
    overhead would dominate.  ``vibrations`` holds V_1..V_N (m/s^2).
    """
    planets = len(vibrations)
    rr, rc = sensor.ring_radius, sensor.carrier_radius
    base = carrier_angle - sensor.angle
    step = 2 * math.pi / planets
    mf = []
    for n in range(planets):
        cosine = math.cos(base + n * step)
        if sensor.window == "distance":
            mf.append(1.0 / math.sqrt(rr * rr + rc * rc - 2 * rr * rc * cosine))
        elif sensor.window == "hann":
            mf.append(sensor.hann_alpha * (1 - sensor.hann_beta * (1 - cosine) / 2) / (rr - rc))
        else:
            raise ValueError(f"sensor.window must be 'distance' or 'hann', got {sensor.window!r}")
    signal = (rr - rc) * math.fsum(m * v for m, v in zip(mf, vibrations))
    return signal, mf
