"""The gearbox's flanges: the torques it exchanges with the drive train, and its rigid inertia.

The vibration model is driven by the sun's speed (the rigid rotation is
prescribed) and loaded by a static torque.  As a drivetrain component the
gearbox has three flanges (docs/drivetrain.md, "Gearbox flanges"):

- the sun (input) flange: the sun speed comes in, ``sun_torque`` goes out,
  the torque the gearbox takes from the input shaft;
- the carrier (output) flange: ``load_torque`` comes in, the torque with
  which the driven machine resists; the carrier speed and angle go out;
- the housing: ``ring_torque`` goes out, the torque the housing exerts on
  the ring to hold it.

Every torque is positive in the direction of the power flow of a drive
(power into the gearbox at the sun, out of it at the carrier), so in steady
state ``sun_torque * w_sun = load_torque * w_carrier`` and
``sun_torque + ring_torque = load_torque``.  Torques are means over a
communication step: the work a co-simulation exchanges over the step is then
right, and a 1 kHz mesh ripple sampled at 1 kHz does not alias onto the mean.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..config import GearSet
from ..config.checks import number_problem
from ..errors import InputError
from .channels import ChannelLayout

__all__ = ["RigidInertia", "rigid_inertia", "FlangeMap", "sun_side_torque", "load_torque_of"]


@dataclass(frozen=True)
class RigidInertia:
    """Moments of inertia of the rigid rotation, each referred to the sun (kg*m^2).

    With the ring fixed and the sun at w_s, the carrier turns at
    w_c = w_s*Zs/(Zs + Zr) and each planet spins at w_p = -w_c*(Zs + Zp)/Zp
    (rolling on the ring).  The kinetic energy of the gear train is
    (1/2)*J_eq*w_s^2, with J_eq the sum of the attributes.

    Attributes
    ----------
    sun : float
        I_s = m_eq,s * r_bs^2.
    carrier : float
        I_c * (w_c/w_s)^2, I_c = m_eq,c * r_c^2.
    planet_orbit : float
        N * m_p * r_c^2 * (w_c/w_s)^2, the planets' mass on its orbit.
    planet_spin : float
        N * I_p * (w_p/w_s)^2, I_p = m_eq,p * r_bp^2.
    """

    sun: float
    carrier: float
    planet_orbit: float
    planet_spin: float

    @property
    def total(self) -> float:
        """J_eq (kg*m^2)."""
        return self.sun + self.carrier + self.planet_orbit + self.planet_spin


def rigid_inertia(gearset: GearSet) -> RigidInertia:
    """The gear train's rigid-rotation inertia referred to the sun (ring fixed); see :class:`RigidInertia`."""
    g = gearset.geometry
    carrier_ratio = g.sun_teeth / (g.sun_teeth + g.ring_teeth)  # w_c / w_s
    spin_ratio = carrier_ratio * (g.sun_teeth + g.planet_teeth) / g.planet_teeth  # |w_p| / w_s
    r_c = g.carrier_radius
    r_bs = g.base_radius(g.sun_pitch_radius)
    r_bp = g.base_radius(g.planet_pitch_radius)
    n = g.planets
    return RigidInertia(
        sun=gearset.equivalent_mass("sun") * r_bs**2,
        carrier=gearset.equivalent_mass("carrier") * r_c**2 * carrier_ratio**2,
        planet_orbit=n * gearset.planet.mass * r_c**2 * carrier_ratio**2,
        planet_spin=n * gearset.equivalent_mass("planet") * r_bp**2 * spin_ratio**2,
    )


def load_torque_of(gearset: GearSet, sun_torque: float) -> float:
    """The carrier's load torque (N*m) that balances ``sun_torque`` (N*m) in steady state: T_s*(Zs + Zr)/Zs."""
    g = gearset.geometry
    return sun_torque * (g.sun_teeth + g.ring_teeth) / g.sun_teeth


def sun_side_torque(gearset: GearSet, input_torque: float, load_torque: float) -> float:
    """The static torque on the sun (N*m) that loads the meshes, from either flange's torque.

    Parameters
    ----------
    gearset : GearSet
    input_torque : float
        Torque given on the sun (N*m), the vibration observer's input.
    load_torque : float
        Torque with which the driven machine resists at the carrier (N*m),
        the drivetrain's input.  At most one of the two may be non-zero.

    Returns
    -------
    float
        ``input_torque`` as given (the engine checks it) when ``load_torque``
        is 0, else ``load_torque * Zs/(Zs + Zr)``.

    Raises
    ------
    InputError
        If ``load_torque`` is not a finite number, or both are non-zero
        (which one would be the truth?).
    """
    if load_torque == 0:
        return input_torque  # the engine checks it, in the order of its other inputs
    problem = number_problem("load_torque", load_torque)
    if problem:
        raise InputError(problem)
    if input_torque != 0:
        raise InputError(
            f"give the torque on one flange only: input_torque (on the sun) is {input_torque!r} N*m and "
            f"load_torque (on the carrier) is {load_torque!r} N*m; set input_torque = 0 when a load drives the carrier"
        )
    return gearset.geometry.sun_torque_of_load(float(load_torque))


class FlangeMap:
    """Sun and ring torques from the engine's step means of the summed mesh forces.

    sun_torque = r_bs * mean(sum_n F_sun,n) + J_eq * dw_s/dt: the torque at
    the sun's teeth and the rigid train's inertial reaction, which the
    prescribed-speed vibration model does not carry in its mesh forces.
    ring_torque = r_br * mean(sum_n F_ring,n): the ring does not turn.

    Parameters
    ----------
    gearset : GearSet
    """

    def __init__(self, gearset: GearSet):
        g = gearset.geometry
        layout = ChannelLayout(g.planets)
        self._sun, self._ring = layout.sun_mesh_force, layout.ring_mesh_force
        self._weights = np.zeros((layout.count, 2))  # channel -> (sun sum, ring sum)
        self._weights[self._sun, 0] = 1.0
        self._weights[self._ring, 1] = 1.0
        self.sun_base_radius = g.base_radius(g.sun_pitch_radius)  # m
        self.ring_base_radius = g.base_radius(g.ring_pitch_radius)  # m
        self.equivalent_inertia = rigid_inertia(gearset).total  # kg*m^2

    def torques(self, force_sums, sun_acceleration: float) -> tuple[float, float]:
        """(sun_torque, ring_torque) in N*m.

        Parameters
        ----------
        force_sums : array_like (2,)
            Means over the step of the summed sun-mesh forces and of the
            summed ring-mesh forces (N), as the engine gives them
            (``force_sums``), or :meth:`sums` of its output means.
        sun_acceleration : float
            Mean angular acceleration of the sun over the step (rad/s^2).
        """
        sun = self.sun_base_radius * float(force_sums[0]) + self.equivalent_inertia * sun_acceleration
        ring = self.ring_base_radius * float(force_sums[1])
        return sun, ring

    def sums(self, values: np.ndarray) -> np.ndarray:
        """The summed sun-mesh and ring-mesh forces (N) of engine output rows ``values`` (..., channels): (..., 2).

        Columns past the public channels (an engine's internal ones) are ignored.
        """
        return values[..., : self._weights.shape[0]] @ self._weights
