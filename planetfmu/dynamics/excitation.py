"""Displacement excitation of the meshes: eccentricities and static transmission error.

A manufacturing error e_n (m) along mesh n's line of action adds to that
mesh's deflection, so the mesh force becomes k_n(t)*(d_n @ q + e_n) and the
equation of motion gains the force -sum_n k_n(t)*e_n*d_n (docs/faults.md,
'Displacement errors'; the classic transmission-error excitation of gear
dynamics, e.g. Inalpolat & Kahraman 2010 for planetary sets).  Every error
this model knows is a fixed combination e = C @ w of a few *exciter states*
w that depend on the mesh phase phi (cycles) alone:

* static transmission error, one mesh harmonic: (cos 2*pi*phi, sin 2*pi*phi);
  mesh n's own phase phi + offset_n enters through C;
* sun run-out: (cos 2*pi*phi/Zs, sin 2*pi*phi/Zs), the sun's turn relative to
  the carrier (f_mesh = Zs*(f_sun - f_c)); the offset of the sun's pitch
  circle adds d_n[sun x, y] @ offset to each sun mesh's deflection;
* carrier run-out: 1.  The pin circle's offset is fixed in the carrier
  frame, and shifting every planet by it deflects the meshes as shifting
  the sun and the ring by its opposite does.

At a held speed w' = Omega w is linear and time invariant, so the engine
appends w to its state and integrates the augmented system exactly, as it
does the gear set alone (:mod:`.modal`).  The state w itself is never
integrated far: it is reset from the phase whenever the physical state is
set, so it cannot drift from the mesh phase.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import cached_property

import numpy as np
import scipy.linalg

from ..config import GearSet
from .mesh_schedule import mesh_offsets
from .model import StructuralModel

__all__ = ["MeshExcitation"]


@dataclass(frozen=True, eq=False)
class MeshExcitation:
    """The exciter states of a gear set's displacement errors and how they enter the meshes.

    Build with :meth:`from_gearset`.

    Attributes
    ----------
    periods : tuple of int
        Mesh cycles per turn of each exciter block: 1 (transmission error),
        Zs (sun run-out), or 0 for a constant (carrier run-out).  A turning
        block has two states (cos, sin), a constant one.
    coefficients : ndarray (2N, e)
        C (m): the error of each mesh (sun meshes 1..N, then ring meshes)
        per unit of each exciter state.
    """

    periods: tuple
    coefficients: np.ndarray

    @property
    def size(self) -> int:
        """Number of exciter states e."""
        return self.coefficients.shape[1]

    @classmethod
    def from_gearset(cls, gearset: GearSet, model: StructuralModel) -> "MeshExcitation | None":
        """The excitation of ``gearset``'s displacement errors; None when it has none."""
        errors = gearset.errors
        if not errors.displacement:
            return None
        n = model.planets
        periods, columns = [], []
        sun_xy = [StructuralModel.index("sun", c) for c in (0, 1)]
        ring_xy = [StructuralModel.index("ring", c) for c in (0, 1)]
        ds = model.sun_mesh_vectors[:, sun_xy]  # (N, 2): a sun-centre offset's share of each sun mesh
        dr = model.ring_mesh_vectors[:, ring_xy]
        if any(errors.sun_planet_transmission_error) or any(errors.ring_planet_transmission_error):
            amplitude = np.concatenate([
                np.asarray(errors.sun_planet_transmission_error or (0.0,) * n, float),
                np.asarray(errors.ring_planet_transmission_error or (0.0,) * n, float),
            ])
            turn = 2 * np.pi * mesh_offsets(gearset)
            # A*sin(2*pi*(phi + o)) = A*sin(2*pi*o)*cos(2*pi*phi) + A*cos(2*pi*o)*sin(2*pi*phi)
            columns += [amplitude * np.sin(turn), amplitude * np.cos(turn)]
            periods.append(1)
        if errors.sun_eccentricity:
            e, beta = errors.sun_eccentricity, errors.sun_eccentricity_angle
            # Offset e*(cos(theta + beta), sin(theta + beta)), theta = 2*pi*phi/Zs, in (cos theta, sin theta).
            x_part = e * np.array([math.cos(beta), -math.sin(beta)])
            y_part = e * np.array([math.sin(beta), math.cos(beta)])
            sun = ds[:, :1] * x_part + ds[:, 1:] * y_part  # (N, 2)
            block = np.vstack([sun, np.zeros((n, 2))])
            columns += [block[:, 0], block[:, 1]]
            periods.append(gearset.geometry.sun_teeth)
        if errors.carrier_eccentricity:
            e, beta = errors.carrier_eccentricity, errors.carrier_eccentricity_angle
            offset = e * np.array([math.cos(beta), math.sin(beta)])
            columns.append(np.concatenate([-ds @ offset, -dr @ offset]))
            periods.append(0)
        coefficients = np.column_stack(columns)
        coefficients.setflags(write=False)
        return cls(tuple(periods), coefficients)

    @cached_property
    def block_modes(self) -> np.ndarray:
        """Index of the first exciter mode of each block (+i*omega of a turning one), int array.

        A block's real response to a unit-amplitude state is Re(r*exp(i*theta)) for
        that mode's response r, so |r| is its amplitude over the block's phase.
        """
        index, first = 0, []
        for period in self.periods:
            first.append(index)
            index += 1 if period == 0 else 2
        return np.array(first, dtype=int)

    def state(self, phase) -> np.ndarray:
        """Exciter states w (-) at mesh phase ``phase`` (cycles): a float or a compensated pair (value, error)."""
        high, low = phase if isinstance(phase, tuple) else (phase, 0.0)
        w = []
        for period in self.periods:
            if period == 0:
                w.append(1.0)
                continue
            # The phase reduced modulo the block's period before the angle is formed: exact for large phases.
            turns = (math.fmod(high, period) + math.fmod(low, period)) / period
            w += [math.cos(2 * math.pi * turns), math.sin(2 * math.pi * turns)]
        return np.array(w)

    def eigenvalues(self, mesh_frequency: float) -> np.ndarray:
        """mu (1/s) of w' = Omega w at ``mesh_frequency`` (Hz): +-i*omega per turning block, 0 per constant."""
        mu = []
        for period in self.periods:
            if period == 0:
                mu.append(0.0)
            else:
                omega = 2 * math.pi * mesh_frequency / period
                mu += [1j * omega, -1j * omega]
        return np.array(mu, complex)

    @cached_property
    def eigenvectors(self) -> np.ndarray:
        """W (e, e): w = W @ zeta, zeta the exciter's modal coordinates (+i*omega first in each block)."""
        blocks = [np.array([[1.0, 1.0], [-1j, 1j]]) if p else np.ones((1, 1)) for p in self.periods]
        return scipy.linalg.block_diag(*blocks).astype(complex)

    @cached_property
    def eigenvectors_inverse(self) -> np.ndarray:
        """W^-1 (e, e)."""
        blocks = [np.array([[0.5, 0.5j], [0.5, -0.5j]]) if p else np.ones((1, 1)) for p in self.periods]
        return scipy.linalg.block_diag(*blocks).astype(complex)

    def modal_state(self, phase) -> np.ndarray:
        """zeta = W^-1 w at mesh phase ``phase`` (cycles; float or compensated pair)."""
        return self.eigenvectors_inverse @ self.state(phase)

