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

Local tooth faults (:class:`planetfmu.config.ToothFault`) lower a mesh's
stiffness while the faulty tooth is in contact, which happens once every Z
mesh cycles of that mesh (Z the faulty gear's tooth count).  The stiffness
then repeats after ``period`` = lcm of those Z mesh cycles, the schedule's
cycle, and the segments cover that whole period; segments whose stiffness
is the same share one *state* (:attr:`MeshSchedule.segment_state`), so the
engine decomposes each distinct stiffness once (docs/faults.md).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..config import GearSet
from ..config.faults import fault_period

__all__ = ["MeshSchedule", "FaultWindow", "fault_windows", "mesh_offsets"]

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
    period : int
        Mesh cycles of the schedule's cycle (-): 1 for a healthy gear set,
        the lcm of the faulty gears' tooth counts with faults.  Boundaries
        then lie in [0, period).
    windows : tuple of FaultWindow
        Where each fault acts on each of its meshes.
    segment_state : ndarray (S,) int
        Index of each segment's stiffness in :attr:`state_stiffness`.
    state_stiffness : ndarray (U, 2N)
        The distinct stiffness vectors (N/m); U = S for a healthy gear set.
    """

    offsets: np.ndarray
    double_contact: np.ndarray
    stiffness_max: np.ndarray
    stiffness_min: np.ndarray
    boundaries: np.ndarray
    segment_stiffness: np.ndarray
    period: int = 1
    windows: tuple = ()
    segment_state: np.ndarray | None = None
    state_stiffness: np.ndarray | None = None

    @property
    def planets(self) -> int:
        return self.offsets.size // 2

    @property
    def segments(self) -> int:
        return self.boundaries.size

    @property
    def segment_lengths(self) -> np.ndarray:
        """Length of each segment in mesh cycles (-)."""
        return np.diff(np.append(self.boundaries, self.boundaries[0] + self.period))

    def stiffness(self, phase) -> np.ndarray:
        """Stiffness of every mesh at mesh phase(s) ``phase`` (cycles) (N/m).

        Returns an array of shape ``phase.shape + (2N,)``; sun meshes first.
        """
        phase = np.asarray(phase, dtype=float)
        local = np.mod(phase[..., None] + self.offsets, 1.0)
        double = local < self.double_contact
        stiffness = np.where(double, self.stiffness_max, self.stiffness_min)
        if not self.windows:
            return stiffness
        # A broken tooth removes its pair's share (one pair, stiffness_min) once, however many of the
        # pair's teeth are broken (a sun and a planet tooth can meet), and no more pairs than are in contact.
        broken_pairs = [[] for _ in range(self.offsets.size)]  # per mesh: (entry cycle of the pair, inside)
        for window in self.windows:
            m = window.mesh
            since = np.mod(phase + self.offsets[m] - window.start, window.teeth)
            inside = (since >= window.begin) & (since < window.end)
            if window.breakage:
                entry = np.round(phase + self.offsets[m] - since)  # the local cycle the pair entered
                for other_entry, other_inside in broken_pairs[m]:
                    inside = inside & ~(other_inside & (other_entry == entry))  # the same pair, already counted
                broken_pairs[m].append((entry, inside))
            else:
                stiffness[..., m] = np.where(inside, stiffness[..., m] * (1.0 - window.loss), stiffness[..., m])
        for m, pairs in enumerate(broken_pairs):
            if not pairs:
                continue
            count = sum(inside.astype(int) for _, inside in pairs)
            in_contact = np.where(double[..., m], 2, 1)
            lost = np.minimum(count, in_contact) * self.stiffness_min[m]
            # Cracks scaled the whole mesh above; a broken pair takes its share of what is left.
            healthy = np.where(double[..., m], self.stiffness_max[m], self.stiffness_min[m])
            stiffness[..., m] = np.maximum(stiffness[..., m] - lost * stiffness[..., m] / healthy, 0.0)
        return stiffness

    def segment_of(self, phase):
        """Segment index (0..S-1) and its start phase (cycles) for ``phase``.

        The start phase is the largest switching phase <= ``phase``, so it is
        the global phase at which the current segment began.
        """
        phase = np.asarray(phase, dtype=float)
        b0 = self.boundaries[0]
        cycle = np.floor((phase - b0) / self.period)
        start = cycle * self.period
        within = phase - start
        k = np.searchsorted(self.boundaries, within, side="right") - 1
        return k, start + self.boundaries[k]

    @classmethod
    def from_gearset(cls, gearset: GearSet) -> "MeshSchedule":
        g = gearset.geometry
        n = g.planets
        offsets = mesh_offsets(gearset)
        eps = np.repeat([gearset.contact_ratio("sun_planet"), gearset.contact_ratio("ring_planet")], n)
        double = eps - 1.0
        kmax = np.repeat([gearset.sun_planet.stiffness_max, gearset.ring_planet.stiffness_max], n)
        kmin = np.repeat([gearset.sun_planet.stiffness_min, gearset.ring_planet.stiffness_min], n)

        candidates = np.mod(np.concatenate([-offsets, double - offsets]), 1.0)
        windows = fault_windows(gearset, offsets, double)
        period = fault_period(gearset.faults, g)  # 1 without an active fault
        # Every healthy switch in each mesh cycle of the period, and both edges of every fault window.
        healthy = (candidates[None, :] + np.arange(period)[:, None]).ravel()
        edges = [window.start - offsets[window.mesh] + edge + window.teeth * np.arange(period // window.teeth)
                 for window in windows for edge in (window.begin, window.end)]
        candidates = np.mod(np.concatenate([healthy, *edges]), period)
        candidates = np.sort(np.where(candidates > period - _SAME_PHASE, 0.0, candidates))
        keep = np.concatenate([[True], np.diff(candidates) > _SAME_PHASE])
        boundaries = candidates[keep]
        schedule = cls(offsets, double, kmax, kmin, boundaries, np.empty((0, 2 * n)), period, windows)
        midpoints = boundaries + schedule.segment_lengths / 2
        stiffness = schedule.stiffness(midpoints)
        if windows:  # a fault's period: segments share the distinct stiffness vectors
            distinct, states = np.unique(stiffness, axis=0, return_inverse=True)
            states = states.ravel()
        else:  # healthy: one state per segment, in segment order
            distinct, states = stiffness, np.arange(boundaries.size)
        for array in (offsets, double, kmax, kmin, boundaries, stiffness, states, distinct):
            array.setflags(write=False)
        return cls(offsets, double, kmax, kmin, boundaries, stiffness, period, windows, states, distinct)


def mesh_offsets(gearset: GearSet) -> np.ndarray:
    """Phase of each mesh relative to phi (cycles, in [0, 1)): sun meshes 1..N, then ring meshes 1..N.

    Planet n at psi_n: its sun mesh lags by Zs*psi_n/(2*pi) and its ring mesh
    leads by Zr*psi_n/(2*pi) cycles (Parker & Lin 2004, for any planet angles).
    """
    g = gearset.geometry
    n = g.planets
    planet = np.arange(n)
    # Exact rational offsets, then one division, so equal phases compare equal.
    sun_offsets = np.mod(-g.sun_teeth * planet, n) / n
    ring_offsets = np.mod(g.ring_teeth * planet, n) / n
    if not gearset.errors.symmetric:  # planet position errors
        turns = np.array(gearset.planet_angles()) / (2 * np.pi)
        sun_offsets = np.mod(-g.sun_teeth * turns, 1.0)
        ring_offsets = np.mod(g.ring_teeth * turns, 1.0)
    return np.concatenate([sun_offsets, ring_offsets])


@dataclass(frozen=True)
class FaultWindow:
    """Where one fault lowers one mesh's stiffness.

    Attributes
    ----------
    mesh : int
        The mesh (0..2N-1; sun meshes first).
    start : int
        Local mesh phase (cycles; the mesh's phase phi + offset) at which the
        faulty tooth enters this mesh, modulo ``teeth``.
    teeth : int
        Mesh cycles between two contacts of that tooth: its gear's tooth count.
    begin, end : float
        The part of each contact the fault acts in, in mesh cycles after the
        tooth enters: [0, contact ratio) for a crack or a breakage, the
        middle ``extent`` of it for a spall.
    loss : float
        Relative stiffness loss (-) for a crack or spall.
    breakage : bool
        True: the tooth's pair share (``stiffness_min``) is removed instead.
    """

    mesh: int
    start: int
    teeth: int
    begin: float
    end: float
    loss: float
    breakage: bool


def fault_windows(gearset: GearSet, offsets: np.ndarray, double_contact: np.ndarray) -> tuple[FaultWindow, ...]:
    """The :class:`FaultWindow` of every active fault of ``gearset`` on every mesh it takes part in.

    Tooth numbering (planetfmu.config.faults): sun and ring tooth 1 enter
    their mesh with planet 1 at phi = 0, tooth j then j - 1 cycles later.
    Planet n meets a sun tooth Zs*(n-1)/N mesh cycles after planet 1 does
    and a ring tooth Zr*(n-1)/N cycles before (the mesh phasing above); in
    planet n's own mesh phase, which is offset by a fraction of a cycle,
    that is a whole number of cycles.  Planet tooth 1 enters the sun mesh at
    its local cycle 0 and the ring mesh floor(Zp/2) cycles later.
    """
    g = gearset.geometry
    n = g.planets
    turns = np.array(gearset.planet_angles()) / (2 * np.pi)
    windows = []
    for fault in gearset.faults:
        if not fault.active:  # severity 0 changes nothing: the healthy schedule, bit for bit
            continue
        j = fault.tooth - 1
        meshes = []  # (mesh index, local start cycle, tooth period)
        if fault.member == "sun":
            for planet in range(n):
                if gearset.errors.symmetric:  # exact integers: Zs*(n-1)/N plus the mesh's offset, whole cycles
                    lag = g.sun_teeth * planet
                    whole = (lag + (-lag) % n) // n
                else:  # the same for any planet angle: ceil(Zs*psi_n/(2*pi)), to round-off of the product
                    whole = math.ceil(g.sun_teeth * turns[planet] - _SAME_PHASE)
                meshes.append((planet, (j + whole) % g.sun_teeth, g.sun_teeth))
        elif fault.member == "ring":
            for planet in range(n):
                if gearset.errors.symmetric:
                    lead = g.ring_teeth * planet
                    whole = -(lead - lead % n) // n
                else:  # -floor(Zr*psi_n/(2*pi))
                    whole = -math.floor(g.ring_teeth * turns[planet] + _SAME_PHASE)
                meshes.append((n + planet, (j + whole) % g.ring_teeth, g.ring_teeth))
        else:
            planet = fault.planet - 1
            if "sun_planet" in fault.meshes():
                meshes.append((planet, j % g.planet_teeth, g.planet_teeth))
            if "ring_planet" in fault.meshes():
                meshes.append((n + planet, (j + g.planet_teeth // 2) % g.planet_teeth, g.planet_teeth))
        for mesh, start, teeth in meshes:
            contact = 1.0 + float(double_contact[mesh])  # the contact ratio: cycles a tooth spends in contact
            if fault.kind == "spall":
                begin, end = contact * (1 - fault.extent) / 2, contact * (1 + fault.extent) / 2
            else:
                begin, end = 0.0, contact
            windows.append(FaultWindow(mesh, start, teeth, begin, end, fault.loss, fault.kind == "breakage"))
    return tuple(windows)
