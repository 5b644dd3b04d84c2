"""Modal precomputation: the reduced model and its eigendecomposition per speed.

The engine (:mod:`.engine`) advances the state exactly in modal coordinates;
this module prepares what it needs, once per gear set (:class:`ReducedModel`)
and once per sun speed (:class:`SpeedDynamics`):

* the rigid-body rotation of sun, planets and carrier (free when the sun and
  carrier have no torsional support) is removed by a mean-axis constraint:
  the state lives in the M-orthogonal complement of the rigid-body mode (see
  docs/model.md, "Rigid-body rotation");
* every constant-stiffness segment of the mesh cycle is diagonalised, the
  transfer of modal coordinates at each switching instant and the map over
  one whole mesh cycle are formed;
* the eigenvalues of that map (the Floquet multipliers) decide whether the
  free vibration decays at this speed; a speed where it does not is refused
  (:mod:`.stability`, docs/stability.md).
"""

from __future__ import annotations

import copy
import math

import numpy as np
import scipy.linalg

from ..config import GearSet
from ..errors import ConfigError
from .channels import RING_MOTION, ChannelLayout
from .excitation import MeshExcitation
from .kinematics import carrier_speed as carrier_speed_of
from .kinematics import mesh_frequency
from .mesh_schedule import MeshSchedule
from .model import StructuralModel
from .stability import Stability, UnstableOperatingPoint, assess

__all__ = ["ReducedModel", "SpeedDynamics", "speed_stability"]


_SAME_SUBSPACE = 1e-8  # rad: largest principal angle between two bases of the free motions
# Samples per segment where SpeedDynamics.separation_torque looks closely (both ends included): 0.5 us
# apart in the paper's 62 us segments (measured: 0.2 % from the finest sampling); a long fault period
# is sampled coarsely first and this many of its worst segments again.
_SEPARATION_SAMPLES = 129
_REFINED_SEGMENTS = 256
#: Mesh cycles one product of SpeedDynamics.cycle_powers advances the cycle-start recurrence.
CYCLE_BLOCK = 32


class ReducedModel:
    """The Lin & Parker matrices in the coordinates that exclude free rigid-body motion.

    Parameters
    ----------
    gearset : GearSet
    model : StructuralModel, optional
        The full model of ``gearset`` (built if not given).

    ring_motion : bool
        Append the internal channels of :attr:`ChannelLayout.ring_motion`
        (the ring's carrier-frame displacement and velocity, which the
        fixed-frame acceleration needs: :mod:`.housing`) behind the public
        channels; default False, the outputs of before bit for bit.

    Raises
    ------
    ConfigError
        If the gear set can move freely in a way the model does not support.
    """

    def __init__(self, gearset: GearSet, model: StructuralModel | None = None, *, ring_motion: bool = False):
        self.gearset = gearset
        self.model = model or StructuralModel.from_gearset(gearset)
        self.ring_motion = bool(ring_motion)
        self._reduce()

    @property
    def basis(self) -> np.ndarray:
        """Map P from reduced coordinates r to all coordinates q = P r (-)."""
        return self._basis

    def reduce_matrix(self, matrix: np.ndarray) -> np.ndarray:
        """P^T matrix P: ``matrix`` in reduced coordinates."""
        return self._basis.T @ matrix @ self._basis

    def _reduce(self) -> None:
        model = self.model
        # Free motions from the structure of K (scale-free, model.free_motions),
        # not from an eigenvalue threshold: stiffness values span 15 decades.
        rigid = model.free_motions()
        if rigid.shape[1]:
            problems = model.free_motion_problems(rigid)
            if problems:
                raise ConfigError(problems)
            # eigh's lowest eigenvectors span the same motions up to round-off
            # amplified by the stiffness spread (1.6e-10 rad for the paper's 1e15 N/m
            # ring support, 1.7e-5 for 1e20).  Where they agree to 1e-8 they are
            # kept, so results stay those of the golden records (tests/golden);
            # otherwise the exact null space is used.
            w2, modes = scipy.linalg.eigh(model.mean_stiffness, model.mass)
            lowest = modes[:, : rigid.shape[1]]
            if scipy.linalg.subspace_angles(lowest, rigid).max() < _SAME_SUBSPACE:
                rigid = lowest
            basis = _constraint_basis(rigid.T @ model.mass)
        else:
            basis = np.eye(model.dof)
        self._basis = basis
        self.rigid_modes = rigid.shape[1]
        self._mass = self.reduce_matrix(model.mass)
        self._mass_inv = np.linalg.inv(self._mass)
        self._gyro = self.reduce_matrix(model.gyroscopic)
        self._damping = self.reduce_matrix(model.damping)
        self._centripetal = self.reduce_matrix(model.centripetal)
        self._bearing = self.reduce_matrix(model.bearing_stiffness)
        self._load = basis.T @ model.load_per_torque
        self._sun_vectors = model.sun_mesh_vectors @ basis
        self._ring_vectors = model.ring_mesh_vectors @ basis
        ring = [StructuralModel.index("ring", k) for k in (0, 1)]
        self._ring_xy = basis[ring]
        self.state_size = 2 * basis.shape[1]
        # Velocities scaled by a typical natural frequency (rad/s) for eigensolves.
        omega = np.sqrt(np.abs(scipy.linalg.eigvalsh(self.reduce_matrix(model.mean_stiffness), self._mass)))
        self._state_scale = np.concatenate([np.ones(basis.shape[1]), np.full(basis.shape[1], 1 / np.median(omega))])
        self.layout = ChannelLayout(model.planets)
        self.output_count = self.layout.count + (len(RING_MOTION) if self.ring_motion else 0)
        self.output_names = self.layout.names + (list(RING_MOTION) if self.ring_motion else [])
        # Displacement errors (eccentricities, transmission error): exciter states appended to the
        # modal state (.excitation); the physical state [r, r'] keeps its size.
        self.excitation = MeshExcitation.from_gearset(self.gearset, model)
        self.exciter_count = 0 if self.excitation is None else self.excitation.size
        self.modal_size = self.state_size + self.exciter_count

    def exciter_forcing(self, mesh_stiffness: np.ndarray) -> np.ndarray:
        """B (m, e): the state derivative per unit exciter state, x' = A x + B w (1/s^2 in the velocity rows).

        The errors e = C w load each mesh with -k_n e_n along its direction
        d_n (.excitation).
        """
        nr = self.state_size // 2
        directions = np.vstack([self._sun_vectors, self._ring_vectors])  # (2N, nr)
        force = -(directions.T * mesh_stiffness) @ self.excitation.coefficients  # (nr, e), N per unit state
        forcing = np.zeros((self.state_size, self.exciter_count))
        forcing[nr:] = self._mass_inv @ force
        return forcing

    def exciter_output_map(self, mesh_stiffness: np.ndarray, forcing: np.ndarray) -> np.ndarray:
        """He (outputs, e): the outputs per unit exciter state, y = H x + He w + h*torque.

        ``forcing`` is :meth:`exciter_forcing` of the same stiffness.  A mesh's
        force includes k_n e_n, its error's share of the deflection.
        """
        n = self.model.planets
        nr = self.state_size // 2
        C = self.excitation.coefficients
        He = np.zeros((self.output_count, self.exciter_count))
        He[0:2] = self._ring_xy @ forcing[nr:]
        He[2 : 2 + n] = mesh_stiffness[:n, None] * C[:n]
        He[2 + n : 2 + 2 * n] = mesh_stiffness[n:, None] * C[n:]
        ring = StructuralModel.index("ring", 0)
        He[2 + 2 * n : 2 + 3 * n] = He[2 + n : 2 + 2 * n] / self.model.mass[ring, ring]
        return He

    def state_matrix(self, mesh_stiffness: np.ndarray, carrier_speed: float, damping: np.ndarray):
        """First-order matrix A of x' = A x + b*torque, and the effective stiffness (N/m), of one segment."""
        n = self.model.planets
        ks, kr = mesh_stiffness[:n], mesh_stiffness[n:]
        stiffness = (
            self._bearing
            + (self._sun_vectors.T * ks) @ self._sun_vectors
            + (self._ring_vectors.T * kr) @ self._ring_vectors
            - carrier_speed**2 * self._centripetal
        )
        nr = stiffness.shape[0]
        A = np.zeros((2 * nr, 2 * nr))
        A[:nr, nr:] = np.eye(nr)
        A[nr:, :nr] = -self._mass_inv @ stiffness
        A[nr:, nr:] = -self._mass_inv @ damping
        return A, stiffness

    def output_map(self, mesh_stiffness: np.ndarray, A: np.ndarray):
        """Outputs y = H x + h*torque for one segment's state matrix ``A``."""
        n = self.model.planets
        nr = self.state_size // 2
        H = np.zeros((self.output_count, self.state_size))
        h = np.zeros(self.output_count)
        H[0:2] = self._ring_xy @ A[nr:]
        h[0:2] = self._ring_xy @ (self._mass_inv @ self._load)
        H[2 : 2 + n, :nr] = self._sun_vectors * mesh_stiffness[:n, None]
        H[2 + n : 2 + 2 * n, :nr] = self._ring_vectors * mesh_stiffness[n:, None]
        ring = StructuralModel.index("ring", 0)
        ring_mass = self.model.mass[ring, ring]
        H[2 + 2 * n : 2 + 3 * n] = H[2 + n : 2 + 2 * n] / ring_mass
        h[2 + 2 * n : 2 + 3 * n] = -self.model.static_mesh_force_per_torque / ring_mass
        if self.ring_motion:  # the ring's x, y and their rates in the carrier frame (the exciters add none)
            motion = self.layout.ring_motion
            H[motion.start : motion.start + 2, :nr] = self._ring_xy
            H[motion.start + 2 : motion.stop, nr:] = self._ring_xy
        return H, h


class BySegment:
    """Per-segment access to per-state data: ``view[k]`` is ``data[index[k]]``, with no per-segment copy.

    A fault's period has many segments but few distinct stiffness states
    (docs/faults.md), so the large arrays (eigenvectors, transfers, output
    maps) are kept once per state or state pair and looked up per segment.
    """

    __slots__ = ("data", "index")

    def __init__(self, data: np.ndarray, index: np.ndarray):
        self.data, self.index = data, index

    def __getitem__(self, k):
        return self.data[self.index[k]]

    def __len__(self) -> int:
        return len(self.index)

    @property
    def shape(self) -> tuple:
        return (len(self.index),) + self.data.shape[1:]


class _SegmentMaps:
    """``maps[k]``: the map from the cycle start to segment k's start (m, m), read from the flat form."""

    __slots__ = ("flat", "segments", "size")

    def __init__(self, flat: np.ndarray, segments: int, size: int):
        self.flat, self.segments, self.size = flat, segments, size

    def __getitem__(self, k) -> np.ndarray:
        return np.ascontiguousarray(self.flat.reshape(self.size, self.segments, self.size)[:, k, :].T)


def _segment_maps(trans, trans_offset, lam, durations) -> tuple:
    """The maps of one schedule cycle at these segment durations (s).

    Returns (maps to each segment start, their offsets per unit torque (S, m),
    the same maps as one flat (m, S*m) matrix, the cycle map (m, m), its
    offset (m,)).  The maps from the cycle start to segment k's start,
    P_k = step_{k-1} ... step_0 with step_k = trans_k exp(lam_k d_k), are
    written straight into the flat form, element [i, k*m + j] = P_k[j, i]
    (states at every segment start of many cycles in one 2-D product), the
    only copy kept: a fault's period has many segments.
    """
    S, m = trans.shape[0], trans.shape[1]
    full = np.exp(lam * durations[:, None])
    flat = np.empty((m, S, m), complex)
    p = np.empty((S + 1, m), complex)
    P = np.eye(m, dtype=complex)
    p[0] = 0.0
    for k in range(S):
        flat[:, k, :] = P.T
        step = trans[k] * full[k][None, :]
        P = step @ P
        p[k + 1] = step @ p[k] + trans_offset[k]
    flat = flat.reshape(m, S * m)
    return _SegmentMaps(flat, S, m), p[:S].copy(), flat, P, p[S].copy()


class _CycleData:
    """Each segment's eigendecomposition and the mesh-cycle map at one sun speed.

    What both the engine (:class:`SpeedDynamics`) and the stability check
    (:func:`speed_stability`) need, computed in one place so that both judge
    the same numbers.
    """

    def __init__(self, reduced: "ReducedModel", schedule: MeshSchedule, input_speed: float):
        self.input_speed = input_speed
        self.carrier_speed = carrier_speed_of(reduced.gearset, input_speed)
        self.mesh_frequency = mesh_frequency(reduced.gearset, self.carrier_speed)
        U = schedule.state_stiffness.shape[0]  # distinct stiffness states (as many as segments when healthy)
        m = reduced.state_size
        nr = m // 2
        damping = reduced._damping + self.carrier_speed * reduced._gyro
        scale = reduced._state_scale
        lam = np.empty((U, m), complex)
        V = np.empty((U, m, m), complex)
        Vinv = np.empty((U, m, m), complex)
        xeq = np.zeros((U, m))
        self.state_matrices = []
        for k in range(U):
            A, stiffness = reduced.state_matrix(schedule.state_stiffness[k], self.carrier_speed, damping)
            self.state_matrices.append(A)
            xeq[k, :nr] = np.linalg.solve(stiffness, reduced._load)
            # Eigenvectors of the velocity-scaled matrix are well conditioned
            # (cond ~ 20 instead of ~ 5e5), which keeps switching exact to 1e-13.
            w, vec = scipy.linalg.eig(A * scale[:, None] / scale[None, :])
            lam[k] = w
            V[k] = vec / scale[:, None]
            Vinv[k] = np.linalg.inv(vec) * scale[None, :]
        self.state_lam = lam
        state = schedule.segment_state
        nxt_state = np.roll(state, -1)
        # z in segment k+1 coordinates = trans[k] @ z_k + trans_offset[k]*torque, once per distinct
        # (state, next state) pair: a fault's period has many segments but few such pairs.
        pairs, pair_of = np.unique(np.stack([state, nxt_state], axis=1), axis=0, return_inverse=True)
        pair_of = pair_of.ravel()
        trans = np.einsum("kij,kjl->kil", Vinv[pairs[:, 1]], V[pairs[:, 0]])
        trans_offset = np.einsum("kij,kj->ki", Vinv[pairs[:, 1]], xeq[pairs[:, 0]] - xeq[pairs[:, 1]])
        self.state_xeq = xeq
        self.lam, self.xeq = lam[state], xeq[state]
        self.V, self.Vinv = BySegment(V, state), BySegment(Vinv, state)
        self.pairs, self.pair_trans, self.pair_trans_offset = pairs, trans, trans_offset
        self.trans, self.trans_offset = BySegment(trans, pair_of), trans_offset[pair_of]
        multipliers = None
        if self.mesh_frequency > 0:
            durations = schedule.segment_lengths / self.mesh_frequency
            self.durations = durations
            self.maps = _segment_maps(self.trans, self.trans_offset, self.lam, durations)
            # The cycle map in modal coordinates is similar to the monodromy
            # matrix, so its eigenvalues are the Floquet multipliers (~1 ms of
            # the ~15 ms this constructor takes); over a fault's period of
            # several mesh cycles, their root per mesh cycle.
            multipliers = np.linalg.eigvals(self.maps[3])
            if schedule.period > 1:
                multipliers = np.abs(multipliers) ** (1.0 / schedule.period)
        self.stability = assess(
            self.state_lam,
            multipliers,
            mesh_frequency=self.mesh_frequency,
            input_speed=input_speed,
            carrier_speed=self.carrier_speed,
        )


def speed_stability(reduced: "ReducedModel", schedule: MeshSchedule, input_speed: float) -> Stability:
    """Stability of the free vibration at sun speed ``input_speed`` (rad/s), without refusing.

    The numbers the engine's check (:class:`SpeedDynamics`) judges.

    Parameters
    ----------
    reduced : ReducedModel
    schedule : MeshSchedule
    input_speed : float
        Sun speed (rad/s), >= 0.

    Returns
    -------
    Stability
    """
    return _CycleData(reduced, schedule, input_speed).stability


class SpeedDynamics:
    """Modal data of every stiffness segment at one sun speed.

    Parameters
    ----------
    reduced : ReducedModel
    schedule : MeshSchedule
    input_speed : float
        Sun speed (rad/s).

    Attributes
    ----------
    lam, V, Vinv : ndarray
        Eigenvalues (1/s) and eigenvectors of each segment's state matrix.
    xeq : ndarray (S, m)
        Static state per unit torque of each segment.
    cycle_map, cycle_offset : ndarray
        The mesh-cycle map in modal coordinates of segment 0: z(T) =
        cycle_map @ z(0) + cycle_offset*torque (only when the mesh turns).
    stability : Stability
        The Floquet verdict (:mod:`.stability`); always stable, since an
        unstable speed is refused.

    Raises
    ------
    InputError
        If the free vibration does not decay at this speed (parametric
        resonance, no damping, or centripetal softening): the message names
        the speed, the largest Floquet multiplier and what to change.
    """

    def __init__(self, reduced: "ReducedModel", schedule: MeshSchedule, input_speed: float):
        data = _CycleData(reduced, schedule, input_speed)
        # Refuse before anything else is built: nothing of an unstable speed is kept.
        if not data.stability.stable:
            raise UnstableOperatingPoint(data.stability, reduced.gearset)
        self.stability = data.stability
        self._planets = reduced.model.planets
        self.public_outputs = reduced.layout.count  # the channels before the internal ones (output_product)
        self.input_speed = input_speed
        self.carrier_speed = data.carrier_speed
        self.mesh_frequency = data.mesh_frequency
        state = schedule.segment_state
        U = schedule.state_stiffness.shape[0]
        # Per distinct state (data.V.data, data.state_*), then looked up per segment.
        out_modal = np.empty((U, reduced.output_count, reduced.state_size), complex)
        out_eq = np.empty((U, reduced.output_count))
        for u in range(U):
            H, h = reduced.output_map(schedule.state_stiffness[u], data.state_matrices[u])
            # The public rows as one product, the internal ones (ring_motion) apart, so that the
            # public channels are bit for bit those of an engine without them.
            public = reduced.layout.count
            out_modal[u, :public] = H[:public] @ data.V.data[u]
            out_modal[u, public:] = H[public:] @ data.V.data[u]
            out_eq[u, :public] = H[:public] @ data.state_xeq[u] + h[:public]
            out_eq[u, public:] = H[public:] @ data.state_xeq[u] + h[public:]
        data.state_matrices = None  # only needed here
        self.segment_state = state
        self._segment_lengths = schedule.segment_lengths
        self._pair_of = data.trans.index
        self._structural = (data.state_lam, data.V.data, data.Vinv.data, data.state_xeq, data.pairs,
                            data.pair_trans, data.pair_trans_offset, out_modal)
        self.out_eq = out_eq[state]
        self._excitation = reduced.excitation
        self._half_structural = None  # the structural modes' half and padded forms (_half_modes), formed once
        if self._excitation is not None:
            # What the exciter modes need from each state, independent of the mesh frequency:
            # Vinv B W (modal forcing per exciter mode) and He W (outputs per exciter mode).
            W = self._excitation.eigenvectors
            forcing, direct = [], []
            for u in range(U):
                B = reduced.exciter_forcing(schedule.state_stiffness[u])
                forcing.append(data.Vinv.data[u] @ (B @ W))
                direct_map = reduced.exciter_output_map(schedule.state_stiffness[u], B)
                public = reduced.layout.count  # the public rows apart, as for out_modal
                direct.append(np.concatenate([direct_map[:public] @ W, direct_map[public:] @ W]))
            self._exciter_parts = (np.array(forcing), np.array(direct))
        self._assemble()
        self._cycle_maps = None
        if self.mesh_frequency > 0:
            self.durations = data.durations
            if self._excitation is None:
                self._cycle_maps = data.maps  # the exciters' maps are formed on first use (_maps)

    def _assemble(self) -> None:
        """The modal data the tracks use, at :attr:`mesh_frequency`, and fresh caches of their kernels.

        Without displacement errors these are the structural data.  With them
        the state is augmented by the exciter states w (.excitation): the
        system [[A, B], [0, Omega]] of each segment is block triangular, so its
        modes are the structural ones plus, for each exciter mode mu, the
        steady response g = Vinv B W / (mu - lambda) carried with it:
        V' = [[V, V g], [0, W]], V'^-1 = [[Vinv, -g W^-1], [0, W^-1]].  Only g
        and the mu depend on the mesh frequency, so a retimed copy re-forms
        only the exciters' parts; V' and V'^-1 are formed per segment on use.
        """
        lam, V, Vinv, xeq, pairs, trans, trans_offset, out_modal = self._structural
        state = self.segment_state
        exc = self._excitation
        if self._half_structural is None:
            self._half_structural = _half_modes(lam, out_modal)
        half = self._half_structural
        if exc is not None:
            forcing, direct = self._exciter_parts
            U, m = lam.shape
            e = exc.size
            mu = exc.eigenvalues(self.mesh_frequency)
            W, W_inv = exc.eigenvectors, exc.eigenvectors_inverse
            g = forcing / (mu[None, None, :] - lam[:, :, None])  # (U, m, e)
            aug_trans = np.zeros((trans.shape[0], m + e, m + e), complex)
            aug_trans[:, :m, :m] = trans
            aug_trans[:, :m, m:] = trans @ g[pairs[:, 0]] - g[pairs[:, 1]]
            aug_trans[:, m:, m:] = np.eye(e)
            trans_offset = np.concatenate([trans_offset, np.zeros((trans.shape[0], e))], axis=1)
            # (U, outputs, e): the public rows apart from the internal ones, as for out_modal above
            # (a product over all rows may round the public ones differently).
            p = self.public_outputs
            exciter_out = np.concatenate([out_modal[:, :p] @ g, out_modal[:, p:] @ g], axis=1) + direct
            out_modal = np.concatenate([out_modal, exciter_out], axis=2)
            exciter_lam = np.broadcast_to(mu, (U, e))
            half = _joined(half, _exciter_half_modes(mu, exciter_out), m)
            lam = np.concatenate([lam, exciter_lam], axis=1)
            xeq = np.concatenate([xeq, np.zeros((U, e))], axis=1)
            V = _Augmented(V, V @ g, W, state)
            Vinv = _Augmented(Vinv, -g @ W_inv, W_inv, state)
            trans = aug_trans
            self.exciter_response = BySegment(g, state)  # g per segment: structural modal state per exciter mode
        else:
            V, Vinv = BySegment(V, state), BySegment(Vinv, state)
        self.state_lam = lam
        self.lam, self.xeq = lam[state], xeq[state]
        self.V, self.Vinv = V, Vinv
        self.trans, self.trans_offset = BySegment(trans, self._pair_of), trans_offset[self._pair_of]
        self.step_growth: dict[tuple[int, float], np.ndarray] = {}  # exp(lam*h) per (segment, step)
        # Caches built from lam and the output maps (the flanges' force sums, .track): rebuilt with them.
        for name in ("_force_sum_rows", "_sum_rows_over_lam"):
            self.__dict__.pop(name, None)
        self.mean_kernels: dict[tuple[int, float, int], tuple] = {}  # interval-mean kernels per step
        self.grid_tables: dict[tuple[str, float], np.ndarray] = {}  # uniform-grid kernels (.grid_outputs)
        self.out_modal = BySegment(out_modal, state)
        half_modes, half_lam, half_out, pad_lam, pad_index, pad_weight, pad_out = half
        self.half_modes = BySegment(half_modes, state)
        self.half_lam = BySegment(half_lam, state)
        self.half_out = BySegment(half_out, state)
        self.state_pad_lam, self.state_pad_out = pad_lam, pad_out
        self.pad_lam, self.pad_index, self.pad_weight = pad_lam[state], pad_index[state], pad_weight[state]
        self.pad_out = BySegment(pad_out, state)

    def force_sum_rows(self) -> tuple[BySegment, np.ndarray]:
        """Output maps of the summed sun-mesh forces and the summed ring-mesh forces (N), built once.

        Returns
        -------
        (BySegment, ndarray)
            Per segment the (2, modal) rows of the two sums, and (S, 2) their
            static parts per unit torque: the flanges' torques need only these
            (:mod:`.flanges`).
        """
        cached = self.__dict__.get("_force_sum_rows")
        if cached is None:
            n = self._planets  # not from out_eq: an engine with ring_motion has more channels
            sun, ring = slice(2, 2 + n), slice(2 + n, 2 + 2 * n)
            data = self.out_modal.data
            rows = np.stack([data[:, sun].sum(axis=1), data[:, ring].sum(axis=1)], axis=1)
            static = np.stack([self.out_eq[:, sun].sum(axis=1), self.out_eq[:, ring].sum(axis=1)], axis=1)
            cached = (BySegment(rows, self.out_modal.index), static)
            self._force_sum_rows = cached
        return cached

    def retimed(self, mesh_frequency: float) -> "SpeedDynamics":
        """These modal data with the mesh turning at ``mesh_frequency`` (Hz) instead.

        The structural part (eigenvalues, eigenvectors, transfers, outputs;
        gyroscopic and centripetal terms at this object's speed) is shared,
        and only the segment durations change; the mesh-cycle maps are
        formed on first use.  :attr:`stability` stays the verdict at this
        object's own speed.  Used to interpolate between speeds
        (:mod:`.speed_interpolation`).
        """
        view = copy.copy(self)
        view.mesh_frequency = float(mesh_frequency)
        view._cycle_maps = None
        if mesh_frequency > 0:
            view.durations = self._segment_lengths / mesh_frequency
        if self._excitation is not None:
            view._assemble()  # the exciters turn at the new mesh frequency: their modes and kernels change
        return view

    def _maps(self) -> tuple:
        if self._cycle_maps is None:
            if not self.mesh_frequency > 0:
                raise RuntimeError("no mesh cycle at zero mesh frequency")
            self._cycle_maps = _segment_maps(self.trans, self.trans_offset, self.lam, self.durations)
        return self._cycle_maps

    @property
    def from_cycle_start(self) -> "_SegmentMaps":
        """Maps of modal state from the start of segment 0 to the start of each segment: ``[k]`` is (m, m)."""
        return self._maps()[0]

    @property
    def from_cycle_start_offset(self) -> np.ndarray:
        """Offsets per unit torque of :attr:`from_cycle_start` (S, m)."""
        return self._maps()[1]

    @property
    def from_cycle_start_flat(self) -> np.ndarray:
        """:attr:`from_cycle_start` as one (m, S*m) matrix: row states times it give every segment's start state.

        Element [i, k*m + j] is from_cycle_start[k][j, i]; kept, since a
        fault's period has so many segments that forming it per call would
        cost more than the product.
        """
        return self._maps()[2]

    @property
    def cycle_map(self) -> np.ndarray:
        """The mesh-cycle map in modal coordinates of segment 0 (m, m)."""
        return self._maps()[3]

    @property
    def cycle_offset(self) -> np.ndarray:
        """Offset per unit torque of :attr:`cycle_map` (m,)."""
        return self._maps()[4]

    def has_cycle_powers(self) -> bool:
        """Whether :meth:`cycle_powers` holds the powers of the current cycle map (no products to form)."""
        cached = self.__dict__.get("_cycle_powers")
        return cached is not None and self._cycle_maps is not None and cached[0] is self._cycle_maps[3]

    def cycle_powers(self) -> tuple[np.ndarray, np.ndarray]:
        """The maps over 1..B mesh cycles, B = ``CYCLE_BLOCK``, for the cycle-start recurrence.

        Returns (P, s): P (B*m, m) stacks M^1..M^B (M = :attr:`cycle_map`),
        so that ``(P @ z).reshape(B, m)`` are the B next cycle starts from
        ``z`` without torque, and s (B, m) are their offsets per unit torque,
        s_j = sum_{l<j} M^l c (c = :attr:`cycle_offset`).  Kept until the
        cycle map changes.
        """
        if not self.has_cycle_powers():
            M, c = self.cycle_map, self.cycle_offset
            powers, offsets = [M], [c]
            for _ in range(CYCLE_BLOCK - 1):
                powers.append(M @ powers[-1])
                offsets.append(M @ offsets[-1] + c)
            self._cycle_powers = (M, np.concatenate(powers), np.array(offsets))
        return self._cycle_powers[1], self._cycle_powers[2]

    def periodic_start(self, torque: float, exciter: np.ndarray | None = None) -> np.ndarray:
        """Modal state at the start of segment 0 on the steady state.

        Parameters
        ----------
        torque : float
            Sun torque (N*m).
        exciter : ndarray (e,), optional
            The exciter's modal state zeta at that instant (with displacement
            errors: ``excitation.modal_state`` of its mesh phase).

        Notes
        -----
        Without exciters the steady state is periodic: z = cycle_map z +
        offset*torque.  The exciter modes turn by E = exp(mu*T) over a cycle
        (T its duration), so the steady state is z_s = z_torque + X zeta with
        (E_j I - Phi) X_j = Gamma_j, Phi and Gamma the structural and coupling
        blocks of the cycle map: periodic for the transmission error and the
        carrier run-out (E = 1), quasi-periodic for the sun's run-out.
        """
        M = self.cycle_map
        if self._excitation is None:
            return np.linalg.solve(np.eye(M.shape[0]) - M, self.cycle_offset * torque)
        e = self._excitation.size
        m = M.shape[0] - e
        phi, gamma = M[:m, :m], M[:m, m:]
        turn = np.diag(M[m:, m:])  # exactly diagonal: the exciter block of every transfer is I
        z = np.linalg.solve(np.eye(m) - phi, self.cycle_offset[:m] * torque)
        for j in range(e):
            z = z + np.linalg.solve(turn[j] * np.eye(m) - phi, gamma[:, j]) * exciter[j]
        return np.concatenate([z, exciter])


    def separation_torque(self) -> tuple[float, str]:
        """The input torque (N*m) below which the displacement errors would unload a mesh at this speed.

        From the steady state at this speed, sampled through one schedule
        cycle: the mesh forces per unit torque f_tau(t) (the healthy part,
        with its stiffness variation) and, for each exciter block, the
        amplitude A_j(t) of its mesh forces over the block's phase (the errors
        align in the worst way: the amplitudes are added).  A mesh keeps its
        teeth in contact while |torque| f_tau(t) > sum_j A_j(t); the torque
        needed is the largest ratio.  Below it the linear model would go on
        with a negative (pulling) mesh force, which real teeth cannot carry
        (docs/faults.md, 'Displacement errors').  Transients of a start away
        from the steady state come on top.

        Returns
        -------
        (float, str)
            The torque (N*m; 0 without displacement errors) and the mesh
            whose teeth separate first ("ring mesh of planet 3").
        """
        exc = self._excitation
        if exc is None:
            return 0.0, ""
        n = self._planets  # not from out_eq: an engine with ring_motion has more channels
        rows = slice(2, 2 + 2 * n)
        m = self.lam.shape[1] - exc.size
        representatives = exc.block_modes  # the +i*omega mode of each turning block, each constant
        static = self.out_eq[:, rows]  # (S, 2N) per unit torque
        if self.mesh_frequency == 0:
            # At rest the steady state is the exciter modes alone (mu = 0): z = [0, zeta].
            out = self.out_modal.data[self.segment_state][:, rows]
            forces = static
            errors = np.abs(out[:, :, m + representatives]).sum(axis=2)
        else:
            units = np.zeros((1 + representatives.size, exc.size), complex)
            units[np.arange(1, units.shape[0]), representatives] = 1.0
            starts = np.array([self.periodic_start(1.0 if b == 0 else 0.0, units[b]) for b in range(units.shape[0])])
            S = self.lam.shape[0]
            # Coarse samples of every segment, then the segments that come near the worst (or whose
            # torque share comes near zero) again, 0.5 us apart or finer.
            coarse = int(max(3, min(_SEPARATION_SAMPLES, 16384 // S)))
            forces, errors = self._separation_samples(starts, np.arange(S), coarse, rows)
            if coarse < _SEPARATION_SAMPLES:
                ratio = (errors / np.where(forces > 0, forces, np.inf)).reshape(S, coarse, -1).max(axis=(1, 2))
                lowest = forces.reshape(S, coarse, -1).min(axis=(1, 2))
                ahead = np.union1d(np.argsort(-ratio)[:_REFINED_SEGMENTS], np.argsort(lowest)[: _REFINED_SEGMENTS // 4])
                fine_forces, fine_errors = self._separation_samples(starts, ahead, _SEPARATION_SAMPLES, rows)
                forces, errors = np.concatenate([forces, fine_forces]), np.concatenate([errors, fine_errors])
        if np.any(forces <= 0):
            # The torque's own share of some mesh force is not positive: the gear set unloads that mesh
            # whatever the torque (its faults, position errors or dynamics), and the errors add to it.
            worst = int(np.argmin(forces.min(axis=0)))
            return math.inf, f"{'sun' if worst < n else 'ring'} mesh of planet {worst % n + 1}"
        ratio = errors / forces
        worst = int(np.argmax(ratio.max(axis=0)))
        mesh = f"{'sun' if worst < n else 'ring'} mesh of planet {worst % n + 1}"
        return float(ratio.max()), mesh

    def _separation_samples(self, starts: np.ndarray, segments: np.ndarray, q: int, rows: slice) -> tuple:
        """Mesh forces per unit torque and summed error amplitudes at ``q`` samples of each of ``segments``.

        ``starts``: the modal states at the cycle start of the torque response
        and of each exciter block's unit response.  Returns two (samples, 2N)
        arrays; segments are handled in chunks so memory stays bounded.
        """
        S = self.lam.shape[0]
        M = self.lam.shape[1]
        flat = self.from_cycle_start_flat.reshape(M, S, M)
        forces, errors = [], []
        step = max(1, 65536 // q)
        for first in range(0, segments.size, step):
            chunk = segments[first : first + step]
            states = np.tensordot(starts, flat[:, chunk, :], axes=(1, 0))  # (blocks, chunk, M)
            states[0] += self.from_cycle_start_offset[chunk]  # per unit torque, on the torque response only
            out = self.out_modal.data[self.segment_state[chunk]][:, rows]  # (chunk, 2N, M)
            t = self.durations[chunk, None] * np.linspace(0.0, 1.0, q)
            grow_t = np.exp(self.lam[chunk, :, None] * t[:, None, :])  # (chunk, M, q)
            response = [np.matmul(out * states[b][:, None, :], grow_t) for b in range(starts.shape[0])]  # (chunk, 2N, q)
            force = response[0].real + self.out_eq[chunk, rows][:, :, None]
            error = sum(np.abs(r) for r in response[1:])
            forces.append(force.transpose(0, 2, 1).reshape(-1, force.shape[1]))
            errors.append(error.transpose(0, 2, 1).reshape(-1, error.shape[1]))
        return np.concatenate(forces), np.concatenate(errors)


def _half_modes(lam: np.ndarray, out_modal: np.ndarray) -> tuple:
    """Per state: the modes the outputs need, and the same padded to one width.

    The state is real, so its modal coordinates come in conjugate pairs:
    outputs need one mode of each pair, counted twice, and the real modes.
    Returns (modes, lambdas, weighted output maps (modes, outputs)) as lists
    over the U states, then the padded arrays (padding: lambda 1, weight 0,
    so it adds nothing): lambda (U, w), mode index (U, w), weight (U, w),
    output map (U, w, outputs).
    """
    U = lam.shape[0]
    half_modes, half_lam, half_out = [], [], []
    for u in range(U):
        imag = lam[u].imag
        keep = np.nonzero(imag >= 0)[0]
        if np.count_nonzero(imag > 0) != np.count_nonzero(imag < 0):
            raise RuntimeError("eigenvalues of a real state matrix must pair up")
        half_modes.append(keep)
        half_lam.append(lam[u][keep])
        half_out.append(np.ascontiguousarray((out_modal[u][:, keep] * np.where(imag[keep] > 0, 2.0, 1.0)).T))
    width = max(len(h) for h in half_modes)
    pad_lam = np.ones((U, width), complex)
    pad_index = np.zeros((U, width), int)
    pad_weight = np.zeros((U, width))
    pad_out = np.zeros((U, width, out_modal.shape[1]), complex)
    for u in range(U):
        used = len(half_modes[u])
        pad_lam[u, :used] = half_lam[u]
        pad_index[u, :used] = half_modes[u]
        pad_weight[u, :used] = 1.0
        pad_out[u, :used] = half_out[u]
    return half_modes, half_lam, half_out, pad_lam, pad_index, pad_weight, pad_out


def _exciter_half_modes(mu: np.ndarray, exciter_out: np.ndarray) -> tuple:
    """:func:`_half_modes` of the exciter modes, the same in every state (``mu`` (e,), ``exciter_out`` (U, outputs, e))."""
    U = exciter_out.shape[0]
    keep = np.nonzero(mu.imag >= 0)[0]
    if np.count_nonzero(mu.imag > 0) != np.count_nonzero(mu.imag < 0):
        raise RuntimeError("exciter eigenvalues must pair up")
    weight = np.where(mu.imag[keep] > 0, 2.0, 1.0)
    out = np.ascontiguousarray((exciter_out[:, :, keep] * weight).transpose(0, 2, 1))  # (U, kept, outputs)
    lam = np.broadcast_to(mu[keep], (U, keep.size))
    return ([keep] * U, [mu[keep]] * U, list(out), np.array(lam), np.broadcast_to(keep, (U, keep.size)).copy(),
            np.ones((U, keep.size)), out)


def _joined(structural: tuple, exciters: tuple, m: int) -> tuple:
    """:func:`_half_modes` of the structural modes and of the exciter modes (numbered from ``m``), side by side."""
    modes = [np.concatenate([a, m + b]) for a, b in zip(structural[0], exciters[0])]
    lams = [np.concatenate([a, b]) for a, b in zip(structural[1], exciters[1])]
    outs = [np.concatenate([a, b]) for a, b in zip(structural[2], exciters[2])]
    pads = [np.concatenate([a, b], axis=1) for a, b in zip(structural[3:], (exciters[3], m + exciters[4], *exciters[5:]))]
    return (modes, lams, outs, *pads)


class _Augmented:
    """``view[k]``: the augmented matrix [[top_left, top_right], [0, bottom]] of segment k, formed on access.

    The eigenvector matrices with exciters (V', V'^-1 of :meth:`SpeedDynamics._assemble`)
    are used one segment at a time (setting or reading a physical state), so
    they are not stored per state.
    """

    __slots__ = ("top_left", "top_right", "bottom", "index")

    def __init__(self, top_left: np.ndarray, top_right: np.ndarray, bottom: np.ndarray, index: np.ndarray):
        self.top_left, self.top_right, self.bottom, self.index = top_left, top_right, bottom, index

    def __getitem__(self, k) -> np.ndarray:
        u = self.index[k]
        m, e = self.top_right.shape[1:]
        matrix = np.zeros((m + e, m + e), complex)
        matrix[:m, :m] = self.top_left[u]
        matrix[:m, m:] = self.top_right[u]
        matrix[m:, m:] = self.bottom
        return matrix


def _constraint_basis(constraint: np.ndarray) -> np.ndarray:
    """Basis P of {q : constraint @ q = 0} that keeps most coordinates as they are.

    One coordinate per constraint row (chosen by pivoted QR) is expressed in
    the others; every other coordinate maps to itself.  A dense orthonormal
    basis would mix the ring's 1e15 N/m torsional stiffness into every
    coordinate and ruin the ring acceleration by cancellation.
    """
    rows, n = constraint.shape
    _, _, pivots = scipy.linalg.qr(constraint, pivoting=True, mode="economic")
    eliminated = np.sort(pivots[:rows])
    kept = np.setdiff1d(np.arange(n), eliminated)
    basis = np.zeros((n, kept.size))
    basis[kept, np.arange(kept.size)] = 1.0
    basis[eliminated] = -np.linalg.solve(constraint[:, eliminated], constraint[:, kept])
    return basis
