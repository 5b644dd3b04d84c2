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


def reference_outputs(gearset, q0, dq0, phase0, sample_times, *, basis=None, torque=None, input_speed=None):
    """Ring acceleration (x, y) and sun/ring mesh forces at ``sample_times``.

    ``basis`` (optional) restricts the motion to q = basis @ r, like the
    engine's rigid-body constraint; without it the full model is integrated.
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

    def propagator(phase, dt):
        K, _ = stiffness(phase)
        Z = np.zeros((2 * nr + 1, 2 * nr + 1))
        Z[:nr, nr:2 * nr] = np.eye(nr)
        Z[nr:2 * nr, :nr] = -M_inv @ K
        Z[nr:2 * nr, nr:2 * nr] = -M_inv @ D
        Z[nr:2 * nr, -1] = M_inv @ F
        return scipy.linalg.expm(Z * dt)

    r0 = np.linalg.lstsq(P, q0, rcond=None)[0]
    dr0 = np.linalg.lstsq(P, dq0, rcond=None)[0]
    x = np.concatenate([r0, dr0, [1.0]])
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
            r, dr = x[:nr], x[nr:2 * nr]
            ddr = M_inv @ (F - K @ r - D @ dr)
            q = P @ r
            values = np.concatenate([
                (P @ ddr)[ring],
                k[:n] * (model.sun_mesh_vectors @ q),
                k[n:] * (model.ring_mesh_vectors @ q),
            ])
            out[float(cut)] = values
    return np.array([out[float(s)] for s in sample_times])
