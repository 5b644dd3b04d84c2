"""Lin & Parker's planar lumped-parameter model of a planetary gear set.

Coordinates, in the frame rotating with the carrier (Lin & Parker 1999,
J. Vib. Acoust. 121:316-321; docs/model.md, 'Dynamics'), three per body, in this
order: carrier (x, y, u), ring (x, y, u), sun (x, y, u), then planet n
(zeta_n radial, eta_n tangential, u_n) for n = 1..N.  u = r*theta, r being the
base radius of a gear or the planet-centre radius of the carrier.  Planet n
sits at psi_n = 2*pi*(n-1)/N.

Equation of motion at carrier speed Omega (rad/s):

    M q'' + (C + Omega*G) q' + (K_b + K_m(t) - Omega^2*K_Omega) q = T

with Rayleigh damping C = a*M + b*K_mean, K_mean = K_b + K_m at the mean mesh
stiffness.  All matrices are in SI units (kg, N*s/m, N/m) and all forces in N.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..config import GearSet

__all__ = ["StructuralModel", "CENTRAL_BODIES", "RIGID_BODY_FRACTION"]

CENTRAL_BODIES = ("carrier", "ring", "sun")
# Generalized eigenvalues omega^2 below this fraction of the largest are rigid-body
# modes: roundoff puts them near eps*max (1e-16), real modes are above 1e-8*max.
RIGID_BODY_FRACTION = 1e-12


@dataclass(frozen=True, eq=False)
class StructuralModel:
    """Matrices of the Lin & Parker model for one gear set.

    Build with :meth:`from_gearset`.  Arrays are read-only.

    Attributes
    ----------
    planets : int
        N.
    mass : ndarray (n, n)
        M (kg).
    gyroscopic : ndarray (n, n)
        G (kg), multiplied by the carrier speed (rad/s) in the equation.
    centripetal : ndarray (n, n)
        K_Omega (kg), multiplied by the carrier speed squared.
    bearing_stiffness : ndarray (n, n)
        K_b: bearings and torsional supports (N/m).
    sun_mesh_vectors, ring_mesh_vectors : ndarray (N, n)
        Row n-1 is the gradient d of planet n's mesh deflection (-): the mesh
        deflection is d @ q (m) and the mesh adds k(t) d d^T to the stiffness.
    mean_sun_stiffness, mean_ring_stiffness : float
        Time-averaged mesh stiffness (N/m).
    load_per_torque : ndarray (n,)
        Generalized force T for 1 N*m on the sun, balanced by the carrier (1/m).
    static_mesh_force_per_torque : float
        Nominal mesh force of each mesh for 1 N*m input torque, 1/(N*r_bs)
        (1/m); equal for sun and ring meshes by the planets' moment balance.
    damping_mass, damping_stiffness : float
        Rayleigh coefficients a (1/s) and b (s).
    """

    planets: int
    mass: np.ndarray
    gyroscopic: np.ndarray
    centripetal: np.ndarray
    bearing_stiffness: np.ndarray
    sun_mesh_vectors: np.ndarray
    ring_mesh_vectors: np.ndarray
    mean_sun_stiffness: float
    mean_ring_stiffness: float
    load_per_torque: np.ndarray
    static_mesh_force_per_torque: float
    damping_mass: float
    damping_stiffness: float

    @property
    def dof(self) -> int:
        """Number of degrees of freedom, 3*(N+3)."""
        return self.mass.shape[0]

    @staticmethod
    def index(body: str, coordinate: int) -> int:
        """Index of ``coordinate`` (0, 1, 2) of ``body`` ("carrier", "ring", "sun",
        or "planet<n>" with n from 1)."""
        if body in CENTRAL_BODIES:
            return 3 * CENTRAL_BODIES.index(body) + coordinate
        if body.startswith("planet"):
            return 9 + 3 * (int(body[6:]) - 1) + coordinate
        raise ValueError(f"unknown body {body!r}")

    def mesh_stiffness_matrix(self, sun_stiffness: np.ndarray, ring_stiffness: np.ndarray) -> np.ndarray:
        """K_m for the given mesh stiffness of each planet's meshes (N/m)."""
        ds, dr = self.sun_mesh_vectors, self.ring_mesh_vectors
        return (ds.T * np.asarray(sun_stiffness)) @ ds + (dr.T * np.asarray(ring_stiffness)) @ dr

    def stiffness(self, sun_stiffness, ring_stiffness, carrier_speed: float = 0.0) -> np.ndarray:
        """Effective stiffness K_b + K_m - Omega^2*K_Omega (N/m)."""
        return (
            self.bearing_stiffness
            + self.mesh_stiffness_matrix(sun_stiffness, ring_stiffness)
            - carrier_speed**2 * self.centripetal
        )

    @property
    def mean_stiffness(self) -> np.ndarray:
        """K_b + K_m at the mean mesh stiffness, zero speed (N/m)."""
        n = self.planets
        return self.stiffness(np.full(n, self.mean_sun_stiffness), np.full(n, self.mean_ring_stiffness))

    @property
    def damping(self) -> np.ndarray:
        """Rayleigh damping matrix a*M + b*K_mean (N*s/m)."""
        return self.damping_mass * self.mass + self.damping_stiffness * self.mean_stiffness

    @classmethod
    def from_gearset(cls, gearset: GearSet) -> "StructuralModel":
        """Assemble the matrices of ``gearset``."""
        g = gearset.geometry
        n_planets = g.planets
        n = 3 * (n_planets + 3)
        alpha = g.pressure_angle
        psi = 2 * math.pi * np.arange(n_planets) / n_planets

        bodies = [("carrier", "carrier"), ("ring", "ring"), ("sun", "sun")]
        bodies += [("planet", f"planet{i + 1}") for i in range(n_planets)]
        mass = np.zeros((n, n))
        gyro = np.zeros((n, n))
        centripetal = np.zeros((n, n))
        bearing = np.zeros((n, n))
        for spec_name, body in bodies:
            spec = getattr(gearset, spec_name)
            i = cls.index(body, 0)
            m = spec.mass
            mass[i, i] = mass[i + 1, i + 1] = m
            mass[i + 2, i + 2] = gearset.equivalent_mass(spec_name)
            gyro[i, i + 1] = -2 * m
            gyro[i + 1, i] = 2 * m
            centripetal[i, i] = centripetal[i + 1, i + 1] = m
            if spec_name != "planet":
                bearing[i, i] += spec.bearing_stiffness
                bearing[i + 1, i + 1] += spec.bearing_stiffness
            bearing[i + 2, i + 2] += spec.torsional_stiffness

        # Carrier-planet bearings couple planet (zeta, eta) to the carrier.
        kp = gearset.planet.bearing_stiffness
        xc, yc, uc = (cls.index("carrier", k) for k in range(3))
        sun_vectors = np.zeros((n_planets, n))
        ring_vectors = np.zeros((n_planets, n))
        xs, ys, us = (cls.index("sun", k) for k in range(3))
        xr, yr, ur = (cls.index("ring", k) for k in range(3))
        for p in range(n_planets):
            zeta, eta, up = (cls.index(f"planet{p + 1}", k) for k in range(3))
            radial = np.zeros(n)
            radial[[zeta, xc, yc]] = [1.0, -math.cos(psi[p]), -math.sin(psi[p])]
            tangential = np.zeros(n)
            tangential[[eta, xc, yc, uc]] = [1.0, math.sin(psi[p]), -math.cos(psi[p]), -1.0]
            bearing += kp * (np.outer(radial, radial) + np.outer(tangential, tangential))

            psi_s = psi[p] - alpha
            d = sun_vectors[p]
            d[[xs, ys, us]] = [-math.sin(psi_s), math.cos(psi_s), 1.0]
            d[[zeta, eta, up]] = [-math.sin(alpha), -math.cos(alpha), 1.0]
            psi_r = psi[p] + alpha
            d = ring_vectors[p]
            d[[xr, yr, ur]] = [-math.sin(psi_r), math.cos(psi_r), 1.0]
            d[[zeta, eta, up]] = [math.sin(alpha), -math.cos(alpha), -1.0]

        def mean_stiffness(mesh_name: str) -> float:
            mesh = getattr(gearset, mesh_name)
            eps = gearset.contact_ratio(mesh_name)
            return mesh.stiffness_min + (eps - 1) * (mesh.stiffness_max - mesh.stiffness_min)

        # Input torque on the sun (u_s = r_bs*theta_s) balanced by the carrier
        # (u_c = r_c*theta_c) at the kinematic ratio (Zs+Zr)/Zs: no net work on
        # the rigid-body rotation, so the static load is a true equilibrium.
        r_bs = g.base_radius(g.sun_pitch_radius)
        load = np.zeros(n)
        load[us] = 1.0 / r_bs
        load[uc] = -(g.sun_teeth + g.ring_teeth) / g.sun_teeth / g.carrier_radius

        arrays = [mass, gyro, centripetal, bearing, sun_vectors, ring_vectors, load]
        for array in arrays:
            array.setflags(write=False)
        return cls(
            planets=n_planets,
            mass=mass,
            gyroscopic=gyro,
            centripetal=centripetal,
            bearing_stiffness=bearing,
            sun_mesh_vectors=sun_vectors,
            ring_mesh_vectors=ring_vectors,
            mean_sun_stiffness=mean_stiffness("sun_planet"),
            mean_ring_stiffness=mean_stiffness("ring_planet"),
            load_per_torque=load,
            static_mesh_force_per_torque=1.0 / (n_planets * r_bs),
            damping_mass=gearset.damping.mass_coefficient,
            damping_stiffness=gearset.damping.stiffness_coefficient,
        )
