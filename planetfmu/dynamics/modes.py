"""Natural frequencies and mode types at the mean mesh stiffness.

At zero speed (Lin & Parker's setting) the undamped modes solve
K_mean*phi = omega^2*M*phi.  At a carrier speed Omega the gyroscopic and
centripetal terms enter: M s^2 + Omega*G s + (K_mean - Omega^2*K_Omega) = 0,
and the natural frequencies are |Im s| (degenerate pairs split).

With N >= 3 equally spaced planets every mode is one of three types (Lin &
Parker 1999): rotational (central members only rotate; multiplicity 1),
translational (central members only translate; multiplicity 2) or planet
(central members still; multiplicity N-3).  The classification rests on the
cyclic symmetry of three or more planets; with N = 1 or 2 the central
members' rotation and translation couple in general and the types, their
multiplicities and the frequency formulas do not apply, so every elastic mode
is labelled "coupled".  Rigid-body motions appear as 0 Hz modes: a rigid
rotation as "rotational" (for any N), a free translation as "translational".
The number of rigid-body motions comes from the structure of the stiffness
(:meth:`StructuralModel.free_motions`), not from a threshold on eigenvalues.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import scipy.linalg

from ..config import GearSet
from ..errors import InputError
from .model import CENTRAL_BODIES, StructuralModel

__all__ = ["Mode", "natural_modes", "MODE_TYPES"]

MODE_TYPES = ("rotational", "translational", "planet", "coupled")
_SYMMETRIC_PLANETS = 3  # Lin & Parker's mode types need cyclic symmetry of this many planets
_SAME_FREQUENCY = 1e-7  # relative spread of one repeated frequency
_STILL = 1e-6  # central-member motion below this share of the mode: still


@dataclass(frozen=True)
class Mode:
    """One distinct natural frequency.

    Attributes
    ----------
    frequency_hz : float
        Natural frequency (Hz); 0 for rigid-body motion.
    type : {"rotational", "translational", "planet", "coupled"}
        Lin & Parker's type for N >= 3 planets; "coupled" for an elastic mode
        of N = 1 or 2 planets (no cyclic symmetry).
    multiplicity : int
        Number of independent modes at this frequency.
    """

    frequency_hz: float
    type: str
    multiplicity: int


def _classify(vectors: np.ndarray) -> str:
    central_xy = [StructuralModel.index(b, c) for b in CENTRAL_BODIES for c in (0, 1)]
    central_u = [StructuralModel.index(b, 2) for b in CENTRAL_BODIES]
    total = np.linalg.norm(vectors)
    translation = np.linalg.norm(vectors[central_xy]) / total
    rotation = np.linalg.norm(vectors[central_u]) / total
    if translation < _STILL and rotation < _STILL:
        return "planet"
    if translation < _STILL:
        return "rotational"
    return "translational"


def natural_modes(gearset: GearSet, carrier_speed: float = 0.0) -> list[Mode]:
    """Distinct natural frequencies with type and multiplicity, ascending.

    Parameters
    ----------
    gearset : GearSet
    carrier_speed : float
        Carrier speed Omega (rad/s); 0 for Lin & Parker's stationary modes.

    Returns
    -------
    list of Mode
        Multiplicities add up to the 3*(N+3) degrees of freedom.

    Raises
    ------
    InputError
        If ``carrier_speed`` is not finite.
    """
    if not math.isfinite(carrier_speed):
        raise InputError(f"carrier_speed must be finite, got {carrier_speed!r}")
    model = StructuralModel.from_gearset(gearset)
    free = model.free_motions()
    rigid = free.shape[1]
    K = model.mean_stiffness
    if carrier_speed == 0:
        w2, vectors = scipy.linalg.eigh(K, model.mass)
        omega = np.sqrt(np.clip(w2, 0, None))
        # eigh sorts ascending: the free motions come first.  Their exact vectors
        # replace eigh's, which a very stiff support pollutes (1.7e-5 at 1e20 N/m).
        omega[:rigid] = 0.0
        vectors[:, :rigid] = free
    else:
        n = model.dof
        Keff = K - carrier_speed**2 * model.centripetal
        A = np.zeros((2 * n, 2 * n))
        A[:n, n:] = np.eye(n)
        M_inv = np.linalg.inv(model.mass)
        A[n:, :n] = -M_inv @ Keff
        A[n:, n:] = -carrier_speed * M_inv @ model.gyroscopic
        s, vec = scipy.linalg.eig(A)
        # Each rigid-body motion gives a pair of small eigenvalues (a double zero,
        # or a slow real pair where the centripetal term acts on it): the 2*rigid
        # of smallest modulus; one of each pair is kept.
        by_size = np.argsort(np.abs(s), kind="stable")
        free, elastic = by_size[: 2 * rigid : 2], by_size[2 * rigid :]
        elastic = elastic[s[elastic].imag > 0] if _pairs_up(s[elastic]) else elastic[s[elastic].imag >= 0]
        keep = np.concatenate([free, elastic])
        omega = np.abs(s[keep].imag)
        omega[: free.size] = 0.0
        order = np.argsort(omega, kind="stable")
        omega, vectors = omega[order], vec[:n, keep[order]]
    symmetric = model.planets >= _SYMMETRIC_PLANETS
    modes = []
    start = 0
    while start < omega.size:
        stop = start + 1
        tol = _SAME_FREQUENCY * max(omega[start], 1.0)
        while stop < omega.size and omega[stop] - omega[start] <= tol:
            stop += 1
        group = vectors[:, start:stop]
        kind = _classify(group) if symmetric or omega[start] == 0 else "coupled"
        modes.append(Mode(float(omega[start:stop].mean() / (2 * math.pi)), kind, stop - start))
        start = stop
    return modes


def _pairs_up(s: np.ndarray) -> bool:
    """True if the eigenvalues ``s`` are complex-conjugate pairs only (no real ones)."""
    return np.count_nonzero(s.imag > 0) * 2 == s.size
