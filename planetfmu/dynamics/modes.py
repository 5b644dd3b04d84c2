"""Natural frequencies and mode types at the mean mesh stiffness.

At zero speed (Lin & Parker's setting) the undamped modes solve
K_mean*phi = omega^2*M*phi.  At a carrier speed Omega the gyroscopic and
centripetal terms enter: M s^2 + Omega*G s + (K_mean - Omega^2*K_Omega) = 0,
and the natural frequencies are |Im s| (degenerate pairs split).

With equally spaced planets every mode is one of three types (Lin & Parker
1999): rotational (central members only rotate; multiplicity 1),
translational (central members only translate; multiplicity 2) or planet
(central members still; multiplicity N-3).  Rigid-body rotations appear as
0 Hz rotational modes.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import scipy.linalg

from ..config import GearSet
from ..errors import InputError
from .model import CENTRAL_BODIES, RIGID_BODY_FRACTION, StructuralModel

__all__ = ["Mode", "natural_modes", "MODE_TYPES"]

MODE_TYPES = ("rotational", "translational", "planet")
_SAME_FREQUENCY = 1e-7  # relative spread of one repeated frequency
_STILL = 1e-6  # central-member motion below this share of the mode: still


@dataclass(frozen=True)
class Mode:
    """One distinct natural frequency.

    Attributes
    ----------
    frequency_hz : float
        Natural frequency (Hz); 0 for rigid-body motion.
    type : {"rotational", "translational", "planet"}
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

    Raises
    ------
    InputError
        If ``carrier_speed`` is not finite.
    """
    if not math.isfinite(carrier_speed):
        raise InputError(f"carrier_speed must be finite, got {carrier_speed!r}")
    model = StructuralModel.from_gearset(gearset)
    K = model.mean_stiffness
    if carrier_speed == 0:
        w2, vectors = scipy.linalg.eigh(K, model.mass)
        omega = np.sqrt(np.clip(w2, 0, None))
        omega[w2 < RIGID_BODY_FRACTION * w2.max()] = 0.0
    else:
        n = model.dof
        Keff = K - carrier_speed**2 * model.centripetal
        A = np.zeros((2 * n, 2 * n))
        A[:n, n:] = np.eye(n)
        M_inv = np.linalg.inv(model.mass)
        A[n:, :n] = -M_inv @ Keff
        A[n:, n:] = -carrier_speed * M_inv @ model.gyroscopic
        s, vec = scipy.linalg.eig(A)
        keep = s.imag >= 0
        s, vec = s[keep], vec[:n, keep]
        omega = np.abs(s.imag)
        scale = np.abs(s).max()
        omega[np.abs(s) < math.sqrt(RIGID_BODY_FRACTION) * scale] = 0.0
        order = np.argsort(omega)
        omega, vectors = omega[order], vec[:, order]
        # A double zero (rigid rotation) shows up twice in first-order form.
        zero = np.nonzero(omega == 0)[0]
        if zero.size > 1:
            drop = zero[1::2]
            omega = np.delete(omega, drop)
            vectors = np.delete(vectors, drop, axis=1)
    modes = []
    start = 0
    while start < omega.size:
        stop = start + 1
        tol = _SAME_FREQUENCY * max(omega[start], 1.0)
        while stop < omega.size and omega[stop] - omega[start] <= tol:
            stop += 1
        group = vectors[:, start:stop]
        modes.append(Mode(float(omega[start:stop].mean() / (2 * math.pi)), _classify(group), stop - start))
        start = stop
    return modes
