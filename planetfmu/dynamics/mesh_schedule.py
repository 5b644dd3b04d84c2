"""Square-wave mesh stiffness with mesh phasing.

All meshes of a ring-fixed planetary gear set advance with one mesh phase
phi(t) (in mesh cycles), phi = Zr*theta_c/(2*pi), theta_c being the carrier
angle in the fixed frame.  Planet n's meshes are offset from planet 1's
(Parker & Lin 2004; docs/model.md, 'Mesh phasing'):

* ring-planet n meets ring teeth as a function of Zr*(theta_c + psi_n): it
  leads by gamma_rn = Zr*psi_n/(2*pi) (mod 1);
* sun-planet n: the sun turns faster than the carrier, so it meets planet n
  later: it lags by gamma_sn = Zs*psi_n/(2*pi) (mod 1).

Within its own cycle a mesh has two tooth pairs in contact (stiffness_max)
for the first ``contact_ratio - 1`` of the cycle and one pair (stiffness_min)
for the rest.  The relative phase between a planet's sun and ring meshes is
taken as zero (it depends on tooth thickness details not in Table 1).

Because every switching instant is a fixed value of phi modulo 1, one mesh
cycle splits into at most 4N segments of constant stiffness, the same in every
cycle whatever the speed history: :class:`MeshSchedule` lists them.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..config import GearSet

__all__ = ["MeshSchedule"]

# Switching phases closer than this (mesh cycles) are one switching instant.
_SAME_PHASE = 1e-12


@dataclass(frozen=True, eq=False)
class MeshSchedule:
    """Piecewise-constant mesh stiffness over one mesh cycle.

    Attributes
    ----------
    offsets : ndarray (2N,)
        Phase of each mesh relative to phi, in cycles in [0, 1): sun meshes
        1..N first, then ring meshes 1..N.
    double_contact : ndarray (2N,)
        contact_ratio - 1 of each mesh (-).
    stiffness_max, stiffness_min : ndarray (2N,)
        Two-pair and one-pair stiffness of each mesh (N/m).
    boundaries : ndarray (S,)
        Sorted switching phases in [0, 1) (cycles).  Segment k spans
        [boundaries[k], boundaries[k+1]) and the last one wraps to
        boundaries[0] + 1.
    segment_stiffness : ndarray (S, 2N)
        Stiffness of every mesh in each segment (N/m).
    """

    offsets: np.ndarray
    double_contact: np.ndarray
    stiffness_max: np.ndarray
    stiffness_min: np.ndarray
    boundaries: np.ndarray
    segment_stiffness: np.ndarray

    @property
    def planets(self) -> int:
        return self.offsets.size // 2

    @property
    def segments(self) -> int:
        return self.boundaries.size

    @property
    def segment_lengths(self) -> np.ndarray:
        """Length of each segment in mesh cycles (-)."""
        return np.diff(np.append(self.boundaries, self.boundaries[0] + 1.0))

    def stiffness(self, phase) -> np.ndarray:
        """Stiffness of every mesh at mesh phase(s) ``phase`` (cycles) (N/m).

        Returns an array of shape ``phase.shape + (2N,)``; sun meshes first.
        """
        phase = np.asarray(phase, dtype=float)
        local = np.mod(phase[..., None] + self.offsets, 1.0)
        return np.where(local < self.double_contact, self.stiffness_max, self.stiffness_min)

    def segment_of(self, phase):
        """Segment index (0..S-1) and its start phase (cycles) for ``phase``.

        The start phase is the largest switching phase <= ``phase``, so it is
        the global phase at which the current segment began.
        """
        phase = np.asarray(phase, dtype=float)
        b0 = self.boundaries[0]
        cycle = np.floor(phase - b0)
        within = phase - cycle
        k = np.searchsorted(self.boundaries, within, side="right") - 1
        return k, cycle + self.boundaries[k]

    @classmethod
    def from_gearset(cls, gearset: GearSet) -> "MeshSchedule":
        g = gearset.geometry
        n = g.planets
        planet = np.arange(n)
        # Exact rational offsets, then one division, so equal phases compare equal.
        sun_offsets = np.mod(-g.sun_teeth * planet, n) / n
        ring_offsets = np.mod(g.ring_teeth * planet, n) / n
        offsets = np.concatenate([sun_offsets, ring_offsets])
        eps = np.repeat([gearset.contact_ratio("sun_planet"), gearset.contact_ratio("ring_planet")], n)
        double = eps - 1.0
        kmax = np.repeat([gearset.sun_planet.stiffness_max, gearset.ring_planet.stiffness_max], n)
        kmin = np.repeat([gearset.sun_planet.stiffness_min, gearset.ring_planet.stiffness_min], n)

        candidates = np.mod(np.concatenate([-offsets, double - offsets]), 1.0)
        candidates = np.sort(np.where(candidates > 1.0 - _SAME_PHASE, 0.0, candidates))
        keep = np.concatenate([[True], np.diff(candidates) > _SAME_PHASE])
        boundaries = candidates[keep]
        schedule = cls(offsets, double, kmax, kmin, boundaries, np.empty((0, 2 * n)))
        midpoints = boundaries + schedule.segment_lengths / 2
        stiffness = schedule.stiffness(midpoints)
        for array in (offsets, double, kmax, kmin, boundaries, stiffness):
            array.setflags(write=False)
        return cls(offsets, double, kmax, kmin, boundaries, stiffness)
