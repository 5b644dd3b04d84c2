"""An independent reference integrator for the engine tests.

It rebuilds the equations of motion from the public model matrices, finds the
switching instants from the mesh-phase definition (not from the engine's
segment table), and advances each constant-stiffness interval with
scipy.linalg.expm of the augmented first-order system.  Slow, simple, exact.
"""

from __future__ import annotations

import numpy as np
import scipy.linalg

from planetfmu.dynamics.kinematics import carrier_speed
from planetfmu.dynamics.mesh_schedule import MeshSchedule
from planetfmu.dynamics.model import StructuralModel


def switching_times(schedule: MeshSchedule, phase0: float, f_mesh: float, duration: float) -> np.ndarray:
    """Instants in (0, duration] where some mesh changes its number of tooth pairs."""
    times = []
    for offset, double in zip(schedule.offsets, schedule.double_contact):
        for edge in (0.0, double):
            # mesh phase phi + offset crosses edge (mod 1)
            first = np.ceil(phase0 + offset - edge)
            n = np.arange(first, first + f_mesh * duration + 2)
            t = (n + edge - offset - phase0) / f_mesh
            times.extend(t[(t > 0) & (t <= duration)])
    return np.unique(np.array(times))


def mesh_errors(gearset, model, schedule, phase, *, include_carrier=True):
    """Displacement error of every mesh (m; sun meshes, then ring meshes) at mesh phase ``phase``.

    From the definitions (docs/faults.md, 'Displacement errors'): each mesh's
    transmission error A*sin(2*pi*(phi + its offset)); the sun's pitch-circle
    offset, turning with the sun relative to the carrier (2*pi*phi/Zs), seen
    by each sun mesh along its direction; the carrier's pin-circle offset,
    which shifts every planet, i.e. the sun and ring by its opposite.
    """
    err = gearset.errors
    n = model.planets
    e = np.zeros(2 * n)
    e[:n] += np.asarray(err.sun_planet_transmission_error or (0.0,) * n) * np.sin(2 * np.pi * (phase + schedule.offsets[:n]))
    e[n:] += np.asarray(err.ring_planet_transmission_error or (0.0,) * n) * np.sin(2 * np.pi * (phase + schedule.offsets[n:]))
    sx, sy = StructuralModel.index("sun", 0), StructuralModel.index("sun", 1)
    rx, ry = StructuralModel.index("ring", 0), StructuralModel.index("ring", 1)
    turn = 2 * np.pi * phase / gearset.geometry.sun_teeth + err.sun_eccentricity_angle
    sun_offset = err.sun_eccentricity * np.array([np.cos(turn), np.sin(turn)])
    e[:n] += model.sun_mesh_vectors[:, [sx, sy]] @ sun_offset
    if include_carrier:
        pin = err.carrier_eccentricity * np.array([np.cos(err.carrier_eccentricity_angle), np.sin(err.carrier_eccentricity_angle)])
        e[:n] -= model.sun_mesh_vectors[:, [sx, sy]] @ pin
        e[n:] -= model.ring_mesh_vectors[:, [rx, ry]] @ pin
    return e


def _error_basis(gearset, model, schedule, include_carrier):
    """Coefficients (2N, 5) of the errors on cos, sin of 2*pi*phi and of 2*pi*phi/Zs, and 1: by least squares.

    Fitted to :func:`mesh_errors` at many phases, so the reference needs no
    closed form of its own.
    """
    zs = gearset.geometry.sun_teeth
    phases = np.linspace(0.0, zs, 8 * zs + 3)
    basis = np.column_stack([np.cos(2 * np.pi * phases), np.sin(2 * np.pi * phases),
                             np.cos(2 * np.pi * phases / zs), np.sin(2 * np.pi * phases / zs), np.ones_like(phases)])
    values = np.array([mesh_errors(gearset, model, schedule, p, include_carrier=include_carrier) for p in phases])
    coefficients, *_ = np.linalg.lstsq(basis, values, rcond=None)
    return coefficients.T


def _planet_bearing_vectors(gearset, model):
    """(radial, tangential) deflection directions of each carrier-planet bearing (as in model.from_gearset)."""
    psi = np.array(gearset.planet_angles())
    xc, yc, uc = (StructuralModel.index("carrier", k) for k in range(3))
    pairs = []
    for p in range(model.planets):
        zeta, eta = StructuralModel.index(f"planet{p + 1}", 0), StructuralModel.index(f"planet{p + 1}", 1)
        radial = np.zeros(model.dof)
        radial[[zeta, xc, yc]] = [1.0, -np.cos(psi[p]), -np.sin(psi[p])]
        tangential = np.zeros(model.dof)
        tangential[[eta, xc, yc, uc]] = [1.0, np.sin(psi[p]), -np.cos(psi[p]), -1.0]
        pairs.append((radial, tangential))
    return pairs


def pin_offset_shift(gearset):
    """Generalized displacement (m) that moves every planet by the carrier's pin-circle offset."""
    err = gearset.errors
    pin = err.carrier_eccentricity * np.array([np.cos(err.carrier_eccentricity_angle), np.sin(err.carrier_eccentricity_angle)])
    shift = np.zeros(StructuralModel.from_gearset(gearset).dof)
    for p, psi in enumerate(gearset.planet_angles()):
        shift[StructuralModel.index(f"planet{p + 1}", 0)] = pin @ [np.cos(psi), np.sin(psi)]
        shift[StructuralModel.index(f"planet{p + 1}", 1)] = pin @ [-np.sin(psi), np.cos(psi)]
    return shift


def reference_outputs(gearset, q0, dq0, phase0, sample_times, *, basis=None, torque=None, input_speed=None,
                      carrier_pin_offset=False):
    """Ring acceleration (x, y) and sun/ring mesh forces at ``sample_times``.

    ``basis`` (optional) restricts the motion to q = basis @ r, like the
    engine's rigid-body constraint; without it the full model is integrated.
    Displacement errors of ``gearset`` enter as mesh errors (:func:`mesh_errors`);
    with ``carrier_pin_offset`` the carrier's run-out is instead an offset of
    the carrier-planet bearings' rest positions (a second formulation of it).
    """
    model = StructuralModel.from_gearset(gearset)
    schedule = MeshSchedule.from_gearset(gearset)
    speed = gearset.operation.input_speed if input_speed is None else input_speed
    torque = gearset.operation.input_torque if torque is None else torque
    omega = carrier_speed(gearset, speed)
    f_mesh = gearset.geometry.ring_teeth * omega / (2 * np.pi)
    P = np.eye(model.dof) if basis is None else basis
    M = P.T @ model.mass @ P
    D = P.T @ (model.damping + omega * model.gyroscopic) @ P
    F = P.T @ model.load_per_torque * torque
    n = model.planets
    nr = P.shape[1]
    M_inv = np.linalg.inv(M)

    def stiffness(phase):
        k = schedule.stiffness(phase)
        K = model.stiffness(k[:n], k[n:], omega)
        return P.T @ K @ P, k

    errors = _error_basis(gearset, model, schedule, include_carrier=not carrier_pin_offset)  # (2N, 5)
    directions = np.vstack([model.sun_mesh_vectors, model.ring_mesh_vectors])
    pin_force = np.zeros(model.dof)
    if carrier_pin_offset and gearset.errors.carrier_eccentricity:
        shift = pin_offset_shift(gearset)
        kp = gearset.planet.bearing_stiffness
        for radial, tangential in _planet_bearing_vectors(gearset, model):
            # The bearing's rest deflection is the pin's offset in the planet's radial and tangential directions.
            pin_force += kp * ((radial @ shift) * radial + (tangential @ shift) * tangential)
        # The model leaves out the centrifugal force of the shifted planets (docs/faults.md): so does this.
        pin_force -= omega**2 * model.centripetal @ shift
    zs = gearset.geometry.sun_teeth
    w_mesh, w_sun = 2 * np.pi * f_mesh, 2 * np.pi * f_mesh / zs

    def exciters(phase):
        return np.array([np.cos(2 * np.pi * phase), np.sin(2 * np.pi * phase),
                         np.cos(2 * np.pi * phase / zs), np.sin(2 * np.pi * phase / zs)])

    def forcing(k):
        """Generalized force per exciter state (nr, 5); the last column (constant) includes torque and pins."""
        G = -P.T @ ((directions.T * k) @ errors)
        G[:, 4] += F + P.T @ pin_force
        return G

    def propagator(phase, dt):
        K, k = stiffness(phase)
        Z = np.zeros((2 * nr + 5, 2 * nr + 5))
        Z[:nr, nr:2 * nr] = np.eye(nr)
        Z[nr:2 * nr, :nr] = -M_inv @ K
        Z[nr:2 * nr, nr:2 * nr] = -M_inv @ D
        Z[nr:2 * nr, 2 * nr:] = M_inv @ forcing(k)
        Z[2 * nr, 2 * nr + 1] = -w_mesh
        Z[2 * nr + 1, 2 * nr] = w_mesh
        Z[2 * nr + 2, 2 * nr + 3] = -w_sun
        Z[2 * nr + 3, 2 * nr + 2] = w_sun
        return scipy.linalg.expm(Z * dt)

    r0 = np.linalg.lstsq(P, q0, rcond=None)[0]
    dr0 = np.linalg.lstsq(P, dq0, rcond=None)[0]
    x = np.concatenate([r0, dr0, exciters(phase0), [1.0]])
    sample_times = np.asarray(sample_times, dtype=float)
    cuts = np.union1d(switching_times(schedule, phase0, f_mesh, sample_times[-1]), sample_times)
    t = 0.0
    ring = [StructuralModel.index("ring", 0), StructuralModel.index("ring", 1)]
    out = {}
    for cut in cuts:
        if cut > t:
            mid_phase = phase0 + f_mesh * (t + cut) / 2
            x = propagator(mid_phase, cut - t) @ x
            t = cut
        if cut in sample_times:
            # Outputs just before the next switch: the stiffness of the interval that ended here.
            phase = phase0 + f_mesh * t
            K, k = stiffness(phase - 1e-9)
            r, dr, w = x[:nr], x[nr:2 * nr], x[2 * nr:]
            ddr = M_inv @ (forcing(k) @ w - K @ r - D @ dr)
            q = P @ r
            e = errors @ w
            values = np.concatenate([
                (P @ ddr)[ring],
                k[:n] * (model.sun_mesh_vectors @ q + e[:n]),
                k[n:] * (model.ring_mesh_vectors @ q + e[n:]),
            ])
            out[float(cut)] = values
    return np.array([out[float(s)] for s in sample_times])
