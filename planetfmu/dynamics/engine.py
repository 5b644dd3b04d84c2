"""The engine: exact integration of the Lin & Parker model at held or changing speed.

An :class:`Engine` advances one gear set call by call.  Its stepping core
is :class:`~.track.ModalTrack` (exact integration between and across the
stiffness switching instants); the engine decides which modal data the
track uses:

* the exact decomposition at the held speed (after a speed has been held
  for :data:`~.speed_interpolation.HOLD`, from the start, and at every speed
  with ``exact_speed=True``);
* while the speed changes, two tracks on the interpolation nodes around
  the speed, blended (:mod:`.speed_interpolation`): a speed that changes
  every step then costs two tracks, not one decomposition per step.

docs/model.md ("Exact integration") and docs/time.md ("Changing speed")
explain both.
"""

from __future__ import annotations

import math
from collections import OrderedDict

import numpy as np

from ..config import GearSet
from ..config.checks import require_finite, require_input_speed, require_positive
from ..errors import InputError
from .channels import output_names
from .kinematics import carrier_speed as carrier_speed_of
from .kinematics import mesh_frequency as mesh_frequency_of
from .mesh_schedule import MeshSchedule
from .modal import CYCLE_BLOCK, ReducedModel, SpeedDynamics
from .model import StructuralModel
from .phase_profile import PhaseProfile
from .speed_interpolation import BLOCK, BLOCK_TOLERANCE, HOLD, NODE_SPACING, SPREAD, bracket, profile_blocks
from .stability import UnstableOperatingPoint
from .track import ModalTrack, Samples, check_advance, check_sampling

__all__ = ["Engine", "Samples", "START_STATES", "output_names"]

START_STATES = ("periodic", "static", "rest")
_CACHE_SIZE = 16  # speeds of modal data kept per cache (exact speeds, interpolation nodes) ...
_CACHE_BYTES = 256 * 2**20  # ... or fewer, when a fault's period makes each large (at least two)
# The torque the displacement errors need is found from samples 0.5 us apart (SpeedDynamics.separation_torque):
# a margin for the force between samples (0.2 % measured, for a sun run-out at the paper's speed).
_SEPARATION_MARGIN = 1.02


class Engine:
    """Stateful exact integrator of one gear set, advanced one call at a time.

    Parameters
    ----------
    gearset : GearSet
        The gear set; its operating point gives the initial speed and torque.
    start : {"periodic", "static", "rest"}
        Initial state: the periodic steady state at the initial speed and
        torque (default; static equilibrium of the current stiffness at zero
        speed; with displacement errors, their steady response included),
        the static equilibrium at mean mesh stiffness, or at rest in the
        static deflection of the current stiffness.  ``static`` and ``rest``
        leave out the displacement errors' response: it starts as a transient.
    input_speed : float, optional
        Initial sun speed (rad/s), default the gear set's operating point.
    input_torque : float, optional
        Initial sun torque (N*m), default the gear set's operating point.
    mesh_phase : float
        Initial mesh phase phi (mesh cycles); the carrier angle is 2*pi*phi/Zr.
    exact_speed : bool
        Decompose the model at every distinct speed (slow when the speed
        changes every step) instead of interpolating between nodes while the
        speed changes (default False; :mod:`.speed_interpolation`).
    ring_motion : bool
        Append the internal channels :data:`~.channels.RING_MOTION` (the
        ring's carrier-frame displacement and velocity) behind the public
        ones in every output row, for the fixed-frame acceleration
        (:mod:`.housing`); default False.  The public channels are the same
        either way.

    Raises
    ------
    ConfigError
        If the gear set can move freely in a way the model does not support
        (a body on no bearing, or a free rotation the input torque drives).
    InputError
        If ``start`` or an initial input is invalid, or the free vibration
        does not decay at the initial speed (parametric resonance, no
        damping, centripetal softening; :mod:`.stability`).

    Notes
    -----
    Every speed whose modal data the engine builds is checked: the largest
    Floquet multiplier of one mesh cycle must be below 1 - 1e-12
    (docs/stability.md); while interpolating, those are the nodes' speeds.
    A refused call (``advance``, ``step``, ``step_means``, ``set_state``)
    changes nothing: not the state, the clock, the held inputs or the cache
    of modal data.
    """

    def __init__(
        self,
        gearset: GearSet,
        *,
        start: str = "periodic",
        input_speed: float | None = None,
        input_torque: float | None = None,
        mesh_phase: float = 0.0,
        exact_speed: bool = False,
        ring_motion: bool = False,
    ):
        if start not in START_STATES:
            raise InputError(f"start must be one of {', '.join(START_STATES)}, got {start!r}")
        if not isinstance(exact_speed, (bool, np.bool_)):
            raise InputError(f"exact_speed must be True or False, got {exact_speed!r}")
        self.gearset = gearset
        self.model = StructuralModel.from_gearset(gearset)
        self.schedule = MeshSchedule.from_gearset(gearset)
        self.reduced = ReducedModel(gearset, self.model, ring_motion=ring_motion)
        self.ring_motion = self.reduced.ring_motion
        self.state_size = self.reduced.state_size
        self.output_count = self.reduced.output_count
        self.output_names = self.reduced.output_names
        self.rigid_modes = self.reduced.rigid_modes
        self.exact_speed = bool(exact_speed)
        self._carrier_ratio = carrier_speed_of(gearset, 1.0)
        self._cache: OrderedDict[float, SpeedDynamics] = OrderedDict()
        self._refused: dict[float, UnstableOperatingPoint] = {}  # recent speeds the stability check refused
        self._nodes: OrderedDict[int, SpeedDynamics] = OrderedDict()
        # The segment maps dominate a speed's memory: S complex (m, m) matrices.
        # Per speed: the segments' maps, and the cycle map's powers a long run forms (SpeedDynamics.cycle_powers).
        self._speed_bytes = (self.schedule.segments + CYCLE_BLOCK) * self.reduced.modal_size**2 * 16
        self._separation: dict[tuple, tuple[float, str]] = {}  # torque needed per data set (_check_separation)
        self._spare: OrderedDict[tuple, SpeedDynamics] = OrderedDict()  # built for that check, not yet used
        self._cache_size = max(2, min(_CACHE_SIZE, _CACHE_BYTES // self._speed_bytes))
        speed = gearset.operation.input_speed if input_speed is None else input_speed
        torque = gearset.operation.input_torque if input_torque is None else input_torque
        _check_inputs(speed, torque)
        require_finite("mesh_phase", mesh_phase)
        self._check_separation((float(speed),), float(torque), exact=True)
        # Phase and time are sums of many small steps: compensated summation keeps
        # a step-by-step run on the same switching instants as one long call.
        track = ModalTrack(self, self.dynamics, float(speed), float(torque), (float(mesh_phase), 0.0), (0.0, 0.0))
        self._use_exact(track)
        if start == "periodic":
            track.start_periodic()
        elif start == "static":
            nr = self.state_size // 2
            x = np.zeros(self.state_size)
            x[:nr] = np.linalg.solve(self.reduced.reduce_matrix(self.model.mean_stiffness), self.reduced._load) * float(torque)
            track.set_physical_state(x)
        elif self.reduced.excitation is not None:  # "rest": the static deflection of the segment, as without errors
            track.set_physical_state(track._dyn.xeq[track._segment][: self.state_size] * float(torque))

    # ----- modal data -------------------------------------------------------------
    def dynamics(self, input_speed: float) -> SpeedDynamics:
        """Exact modal data at sun speed ``input_speed`` (rad/s), cached.

        Raises
        ------
        InputError
            If the free vibration does not decay at this speed; the cache of
            modal data is then left as it was.
        """
        return self._cached(self._cache, input_speed, input_speed)

    def _node_data(self, indices) -> list[SpeedDynamics]:
        """Modal data of interpolation nodes ``indices`` (carrier speed index*NODE_SPACING), cached.

        All are built before any enters the cache, so a refused node leaves the cache as it was.
        """
        speeds = {index: index * NODE_SPACING / self._carrier_ratio for index in indices if index not in self._nodes}
        for speed in speeds.values():
            refused = self._refused.get(speed)
            if refused is not None:  # before building any: a retried refusal costs no decomposition
                raise UnstableOperatingPoint(refused.stability, refused.gearset)
        built = {}
        for index in indices:
            if index not in self._nodes:
                spare = self._spare.pop(("node", index), None)
                built[index] = spare if spare is not None else self._build(speeds[index])
        data = []
        for index in indices:
            if index in built:
                self._nodes[index] = built[index]
                if len(self._nodes) > self._cache_size:
                    self._nodes.popitem(last=False)
            else:
                self._nodes.move_to_end(index)
            data.append(self._nodes[index])
        return data

    def _cached(self, cache: OrderedDict, key, input_speed: float) -> SpeedDynamics:
        dyn = cache.get(key)
        if dyn is not None:
            cache.move_to_end(key)
            return dyn
        dyn = self._spare.pop(("exact", key), None) if cache is self._cache else None
        dyn = dyn if dyn is not None else self._build(input_speed)
        cache[key] = dyn
        if len(cache) > self._cache_size:
            cache.popitem(last=False)
        return dyn

    def _build(self, input_speed: float) -> SpeedDynamics:
        refused = self._refused.get(input_speed)
        if refused is not None:  # a master retrying an unstable speed: no 17 ms decomposition each time
            raise UnstableOperatingPoint(refused.stability, refused.gearset)  # a fresh one: no growing traceback
        try:
            dyn = SpeedDynamics(self.reduced, self.schedule, input_speed)
        except UnstableOperatingPoint as error:
            self._refused[input_speed] = error
            if len(self._refused) > _CACHE_SIZE:
                self._refused.pop(next(iter(self._refused)))
            raise
        return dyn

    def _check_separation(self, speeds, torque: float, exact: bool | None = None) -> None:
        """Refuse ``torque`` (N*m) if the displacement errors would separate teeth at one of ``speeds`` (rad/s).

        The torque needed (:meth:`SpeedDynamics.separation_torque`) is judged
        on the modal data the engine will run on: the speed's own (with
        ``exact_speed``, ``exact=True``, the held speed when the engine is
        exact, or where a node is unstable), else the interpolation nodes
        around it (the larger of the two).  It is kept per data set,
        so a speed that changes every step costs nothing more; data built for
        the check wait in :attr:`_spare` and enter the caches only when used,
        so a refusal leaves the caches as they were.

        Raises
        ------
        InputError
            Naming the torque needed, the speed and the mesh.
        """
        if self.reduced.excitation is None:
            return
        for speed in speeds:
            if exact is None:
                held_exact = hasattr(self, "_tracks") and speed == self.input_speed and not self.interpolating
                use_exact = self.exact_speed or held_exact
            else:
                use_exact = self.exact_speed or exact
            if use_exact:
                keys = [("exact", speed)]
            else:
                j, w = bracket(speed * self._carrier_ratio)
                keys = [("node", j)] if w == 0 else [("node", j), ("node", j + 1)]
            needs = []
            for key in keys:
                if key not in self._separation:
                    try:
                        dyn = self._data_for_check(key, speed)
                    except UnstableOperatingPoint:
                        if key[0] == "exact":
                            raise
                        key = ("exact", speed)  # the engine would run on the speed's own data
                        dyn = self._data_for_check(key, speed)
                    if len(self._separation) > 4 * _CACHE_SIZE:
                        self._separation.pop(next(iter(self._separation)))
                    self._separation[key] = dyn.separation_torque()
                needs.append(self._separation[key])
            need, mesh = max(needs)
            need *= _SEPARATION_MARGIN
            if need == math.inf:
                raise InputError(
                    f"at {speed:g} rad/s the gear set itself unloads the {mesh} (its mesh force per unit torque goes "
                    f"negative: faults, position errors or a resonance), so its teeth separate whatever the torque, and "
                    f"the displacement errors (eccentricity, transmission error) add to it; the linear model does not "
                    f"represent that: choose another speed, or milder faults (docs/faults.md, 'Displacement errors')"
                )
            if abs(torque) < need:
                per_torque = self.model.static_mesh_force_per_torque
                raise InputError(
                    f"input_torque = {torque:g} N*m is too low for the gear set's displacement errors "
                    f"(eccentricity, transmission error) at {speed:g} rad/s: they would unload the {mesh} "
                    f"(a negative mesh force: its teeth would separate, which the linear model does not represent); "
                    f"give |input_torque| >= {need:.4g} N*m (a static mesh force of {need * per_torque:.4g} N) or "
                    f"smaller errors (docs/faults.md, 'Displacement errors')"
                )

    def _data_for_check(self, key: tuple, speed: float) -> SpeedDynamics:
        """The modal data of ``key`` (("node", j) or ("exact", speed)), cached, or built into :attr:`_spare`."""
        kind, index = key
        cache = self._nodes if kind == "node" else self._cache
        if index in cache:
            return cache[index]
        if key not in self._spare:
            self._spare[key] = self._build(index * NODE_SPACING / self._carrier_ratio if kind == "node" else speed)
            if len(self._spare) > 4:
                self._spare.popitem(last=False)
        return self._spare[key]

    # ----- modes: one exact track, or two interpolating ones ------------------------
    def _use_exact(self, track: ModalTrack) -> None:
        self._tracks = [track]
        self._weights = np.ones(1)
        self._nodes_used: tuple[int, ...] = ()
        self._block_left = math.inf
        self._held = math.inf

    def _hold_inputs(self, speed, torque) -> None:
        """Check and apply new inputs (rad/s, N*m) at the current instant; refusals change nothing.

        The callers (advance, step, step_means) have judged the torque against
        the displacement errors (:meth:`_check_separation`) before anything was built.
        """
        if speed == self.input_speed and torque == self.input_torque:
            return
        _check_inputs(speed, torque)
        speed, torque = float(speed), float(torque)
        if speed == self.input_speed:
            for track in self._tracks:
                track._change_inputs(speed, torque)
            return
        if self.exact_speed:
            self._tracks[0]._change_inputs(speed, torque)  # decomposes at the new speed, or refuses
            return
        if self._retime(speed, torque):
            return
        # The nodes around the new speed, or (a node unstable) its exact data; may refuse.
        data, weights, nodes, exact = self._block_plan(speed)
        if not exact:
            f = mesh_frequency_of(self.gearset, speed * self._carrier_ratio)
            data = [d.retimed(f) for d in data]
        tracks = self._seeded_tracks(data, exact, self.physical_state(), speed, torque, self._tracks[0])
        if exact:
            self._use_exact(tracks[0])
            return
        self._tracks, self._weights, self._nodes_used = tracks, weights, nodes
        self._block_left, self._held = BLOCK, 0.0

    def _retime(self, speed: float, torque: float) -> bool:
        """A new speed between the same two nodes: retime the tracks and restart them; False if it left them.

        The same as new tracks on those nodes (the restart from the blend,
        a new block), without building them.  Restarting matters: tracks that
        ran apart and were blended with new weights would jump.
        """
        if len(self._nodes_used) != 2:
            return False
        j, w = bracket(speed * self._carrier_ratio)
        if j != self._nodes_used[0]:
            return False
        x = self.physical_state()
        f = mesh_frequency_of(self.gearset, speed * self._carrier_ratio)
        for track in self._tracks:
            view = track._dyn.retimed(f)
            track.dynamics = lambda s, d=view: d
            track._dyn, track._speed, track._torque = view, speed, torque
            track.set_physical_state(x)
        self._weights = np.array([1.0 - w, w])
        self._block_left, self._held = BLOCK, 0.0
        return True

    def _end_block(self) -> None:
        """Restart the interpolating tracks from their blend, or go exact after HOLD."""
        x = self.physical_state()
        if self._held >= HOLD * (1 - BLOCK_TOLERANCE):
            lead = self._tracks[0]
            lead.dynamics = self.dynamics
            lead._dyn = self.dynamics(lead._speed)  # built by _prepare_hold: cannot refuse now
            lead.set_physical_state(x)
            self._use_exact(lead)
            return
        for track in self._tracks:
            track.set_physical_state(x)
        self._block_left = BLOCK

    def _walk(self, duration: float):
        """Split ``duration`` (s) at the block ends, lazily: yields (start, length) of each piece.

        Each piece ends at the end of the call or at a block end (to round-off);
        the caller advances the tracks and then calls :meth:`_after_piece`,
        which restarts the tracks (or goes exact) at a block end.
        """
        start = 0.0
        while True:
            left = duration - start
            if self._block_left == math.inf or left <= self._block_left * (1 + BLOCK_TOLERANCE):
                yield start, left
                return
            length = self._block_left
            yield start, length
            start += length

    def _prepare_hold(self, speed, duration: float) -> None:
        """Build (or refuse) the exact data at ``speed`` that a call of ``duration`` (s) will switch to.

        Called before the call changes anything, so that a refusal leaves the
        engine as it was.
        """
        if self.exact_speed:
            return
        if speed != self.input_speed:
            _check_inputs(speed, 0.0)
            held = 0.0
        elif self._nodes_used:
            held = self._held
        else:
            return
        if held + duration >= HOLD * (1 - BLOCK_TOLERANCE):
            self.dynamics(float(speed))

    def _after_piece(self, length: float) -> None:
        """Count ``length`` (s) of the block and the hold; at a block end, restart or go exact."""
        if self._block_left == math.inf:
            return
        self._block_left -= length
        self._held += length
        if self._block_left <= BLOCK * BLOCK_TOLERANCE:
            self._end_block()

    def _blend(self, parts: list) -> np.ndarray:
        if len(parts) == 1:
            return parts[0]
        return self._weights[0] * parts[0] + self._weights[1] * parts[1]

    # ----- state ------------------------------------------------------------------
    @property
    def interpolating(self) -> bool:
        """True while the engine blends two interpolation nodes (the speed changed recently)."""
        return bool(self._nodes_used)

    @property
    def input_speed(self) -> float:
        """Sun speed held over the last call (rad/s)."""
        return self._tracks[0]._speed

    @property
    def input_torque(self) -> float:
        """Sun torque held over the last call (N*m)."""
        return self._tracks[0]._torque

    @property
    def phase(self) -> float:
        """Mesh phase phi (mesh cycles)."""
        return self._tracks[0].phase

    @property
    def time(self) -> float:
        """Time since the engine was created (s)."""
        return self._tracks[0].time

    @property
    def carrier_angle(self) -> float:
        """Carrier angle in the fixed frame, unwrapped (rad)."""
        return self._tracks[0].carrier_angle

    @property
    def basis(self) -> np.ndarray:
        """Map P from reduced coordinates r to all coordinates q = P r (-)."""
        return self.reduced.basis

    def physical_state(self) -> np.ndarray:
        """State [r, r'] in reduced coordinates (m, m/s), real."""
        return self._blend([track.physical_state() for track in self._tracks])

    def set_physical_state(self, x: np.ndarray) -> None:
        """Replace the state [r, r'] (m, m/s) at the current phase and inputs."""
        for track in self._tracks:
            track.set_physical_state(x)

    def displacements(self) -> np.ndarray:
        """Generalized displacements q of all 3*(N+3) coordinates (m)."""
        return self.reduced.basis @ self.physical_state()[: self.state_size // 2]

    def outputs(self) -> np.ndarray:
        """Outputs at the current instant, in the order of :func:`output_names`."""
        return self._blend([track.outputs() for track in self._tracks])

    def get_state(self) -> dict:
        """The whole integration state as plain JSON-ready values (for FMU state).

        :meth:`set_state` restores it bit for bit: modal data are recomputed
        deterministically from the speeds.
        """
        return {
            "tracks": [track.get_state() for track in self._tracks],
            "nodes": list(self._nodes_used),
            "weights": self._weights.tolist(),
            "block_left": None if self._block_left == math.inf else self._block_left,
            "held": None if self._held == math.inf else self._held,
        }

    @staticmethod
    def saved_inputs(state: dict) -> tuple[float, float]:
        """Sun speed (rad/s) and torque (N*m) held in a state from :meth:`get_state`.

        Raises
        ------
        InputError
            If ``state`` is not an engine state.
        """
        try:
            lead = state["tracks"][0]
            return float(lead["input_speed"]), float(lead["input_torque"])
        except (KeyError, TypeError, ValueError, IndexError) as error:
            raise InputError(f"not an engine state: {error!r}") from None

    def set_state(self, state: dict) -> None:
        """Restore a state from :meth:`get_state` of an engine of the same gear set.

        Raises
        ------
        InputError
            If the state does not fit this engine, or its speed is refused.
        """
        try:
            track_states = list(state["tracks"])
            nodes = tuple(int(n) for n in state["nodes"])
            weights = np.array(state["weights"], dtype=float)
            block_left = math.inf if state["block_left"] is None else float(state["block_left"])
            held = math.inf if state["held"] is None else float(state["held"])
        except (KeyError, TypeError, ValueError) as error:
            raise InputError(f"not an engine state: {error}") from None
        if len(track_states) not in (1, 2) or weights.shape != (len(track_states),) or len(nodes) not in (0, len(track_states)):
            raise InputError("not an engine state: its tracks, nodes and weights do not fit together")
        # Every part is checked, and every modal data set built (or refused), before anything changes.
        parsed = [ModalTrack.blank(self, None).parse_state(track_state) for track_state in track_states]
        speed, torque = parsed[0][1], parsed[0][2]
        self._check_separation((speed,), torque, exact=not state.get("nodes"))
        if any(p[1:] != parsed[0][1:] for p in parsed[1:]):
            raise InputError("not an engine state: its tracks hold different inputs, segments or clocks")
        if nodes:
            j, w = bracket(speed * self._carrier_ratio)
            expected = (j,) if w == 0 else (j, j + 1)
            if (
                nodes != expected
                or not np.allclose(weights, [1.0] if w == 0 else [1 - w, w], rtol=0, atol=1e-9)
                or not (0 <= block_left <= BLOCK * (1 + BLOCK_TOLERANCE) and 0 <= held < math.inf)
            ):
                raise InputError("not an engine state: its interpolation nodes, weights or block do not fit its speed")
            exact = self.dynamics(speed) if self.exact_speed else None  # may refuse, before nodes are cached
            data = [d.retimed(mesh_frequency_of(self.gearset, speed * self._carrier_ratio)) for d in self._node_data(nodes)]
            providers = [lambda s, d=d: d for d in data]
        elif weights.tolist() != [1.0] or block_left != math.inf or held != math.inf:
            raise InputError("not an engine state: an exact state has one track, weight 1 and no block")
        else:
            providers = [self.dynamics]
            self.dynamics(speed)  # may refuse
        tracks = [ModalTrack.from_state(self, provider, ts) for provider, ts in zip(providers, track_states)]
        self._tracks, self._weights, self._nodes_used = tracks, weights, nodes
        self._block_left, self._held = block_left, held
        if self.exact_speed and nodes:
            # A state saved while interpolating, restored into an engine that must be exact.
            x = self.physical_state()
            lead = tracks[0]
            lead.dynamics, lead._dyn = self.dynamics, exact
            lead.set_physical_state(x)
            self._use_exact(lead)

    # ----- stepping ---------------------------------------------------------------
    def advance(
        self,
        duration: float,
        input_speed: float | None = None,
        input_torque: float | None = None,
        *,
        sample_times=None,
        mean_edges=None,
        force_sums: bool = False,
    ):
        """Advance by ``duration`` (s) with the inputs held, and sample the outputs.

        Parameters
        ----------
        duration : float
            Step (s), >= 0.
        input_speed : float, optional
            Sun speed over the step (rad/s), >= 0; default: unchanged.
        input_torque : float, optional
            Sun torque over the step (N*m); default: unchanged.
        sample_times : array_like, optional
            Instants, relative to the start of the step, in [0, duration] and
            non-decreasing, at which to return point values (s).
        mean_edges : array_like, optional
            Alternatively, increasing interval edges in [0, duration] (s):
            returns the exact mean of each output over each interval.
        force_sums : bool
            Also return the exact means over the whole call of the summed
            sun-mesh forces and the summed ring-mesh forces (N; with
            ``sample_times`` or alone, not with ``mean_edges``), what the
            flange torques need (:mod:`.flanges`).

        Returns
        -------
        Samples or None
            None when neither ``sample_times`` nor ``mean_edges`` is given.
            With ``force_sums``: a pair (that, ndarray (2,) of the two means).

        Raises
        ------
        InputError
            For a negative or non-finite step, invalid inputs or sample times,
            or a speed at which the free vibration does not decay.  Every
            argument is checked before anything changes.
        """
        # Every argument is checked before anything changes (the new speed may itself be refused).
        speed, torque, sample_times, mean_edges = check_advance(
            duration, self.input_speed if input_speed is None else input_speed,
            self.input_torque if input_torque is None else input_torque, sample_times, mean_edges, force_sums,
        )
        self._check_separation((speed,), torque)
        self._prepare_hold(speed, duration)
        self._hold_inputs(speed, torque)
        if len(self._tracks) == 1 and self._block_left == math.inf:
            return self._tracks[0].advance(duration, sample_times=sample_times, mean_edges=mean_edges, force_sums=force_sums)
        if mean_edges is not None:
            return self._advance_means(duration, mean_edges)
        return self._sample_across_blocks(duration, sample_times, force_sums)

    def _sample_across_blocks(self, duration: float, sample_times, force_sums: bool):
        """:meth:`advance` with point samples (or none) across block ends: Samples or None, and with
        ``force_sums`` the pair (that, the call's mean force sums)."""
        parts, total = [], np.zeros(2)
        for start, length in self._walk(duration):
            if len(self._tracks) == 1 and self._block_left == math.inf:
                length = duration - start  # gone exact: the rest in one call
            inside = None if sample_times is None else _inside(sample_times, start, length)
            results = [track.advance(length, sample_times=inside, force_sums=force_sums) for track in self._tracks]
            samples = [r[0] for r in results] if force_sums else results
            if inside is not None:
                parts.append(Samples(samples[0].times, samples[0].carrier_angle, self._blend([s.values for s in samples])))
            if force_sums:
                total += self._blend([r[1] for r in results]) * length
            self._after_piece(length)
            if start + length >= duration:
                break
        record = None
        if parts:
            record = Samples(*(np.concatenate([getattr(p, name) for p in parts]) for name in ("times", "carrier_angle", "values")))
        if not force_sums:
            return record
        if duration > 0:
            return record, total / duration
        return record, self._blend([t.advance(0.0, force_sums=True)[1] for t in self._tracks])

    def _advance_means(self, duration: float, edges: np.ndarray) -> Samples:
        """Means over ``edges`` across block ends: the means of the pieces, weighted by their widths."""
        left_edges, widths, pieces = [], [], []
        for start, length in self._walk(duration):
            if len(self._tracks) == 1 and self._block_left == math.inf:
                length = duration - start  # gone exact: the rest in one call
            end = start + length
            a, b = max(start, edges[0]), min(end, edges[-1])
            done = 0.0
            if a < b:
                points = np.concatenate([[a], edges[(edges > a) & (edges < b)], [b]])
                local = np.minimum(points - start, length)
                if local[0] > 0:
                    for track in self._tracks:
                        track.advance(local[0])
                means = [track.advance(local[-1] - local[0], mean_edges=local - local[0]) for track in self._tracks]
                pieces.append(self._blend([m.values for m in means]))
                left_edges.append(points[:-1])
                widths.append(np.diff(points))
                done = local[-1]
            if length > done:
                for track in self._tracks:
                    track.advance(length - done)
            self._after_piece(length)
            if end >= duration:
                break
        left, width = np.concatenate(left_edges), np.concatenate(widths)
        interval = np.clip(np.searchsorted(edges, left + 0.5 * width) - 1, 0, edges.size - 2)
        totals = np.zeros((edges.size - 1, self.output_count))
        np.add.at(totals, interval, np.concatenate(pieces) * width[:, None])
        means = totals / np.diff(edges)[:, None]
        centres = (edges[1:] + edges[:-1]) / 2
        t0 = self.time - duration
        f = mesh_frequency_of(self.gearset, self.input_speed * self._carrier_ratio)
        angles = self.carrier_angle - 2 * math.pi * f * (duration - centres) / self.gearset.geometry.ring_teeth
        return Samples(t0 + centres, angles, means)

    def advance_profile(
        self,
        knot_times,
        input_speeds,
        input_torque: float | None = None,
        *,
        slopes=None,
        sample_times=None,
        mean_edges=None,
    ) -> Samples | None:
        """Advance through a speed that changes within the call, and sample the outputs.

        The sun speed is ``input_speeds[i] + slopes[i]*(t - knot_times[i])`` on
        piece i, [knot_times[i], knot_times[i+1]]: held per piece (default) or a
        linear ramp.  The mesh phase is its exact integral, so every switching
        instant is exact.  The modal data follow the speed in blocks of at
        most :data:`~.speed_interpolation.BLOCK` and of at most
        :data:`~.speed_interpolation.SPREAD` of carrier speed, each at its mean
        speed (interpolated between nodes, or decomposed with ``exact_speed``).
        One call replaces one :meth:`advance` per piece: a speed that changes
        at every sample costs about as much as a held one.

        Parameters
        ----------
        knot_times : array_like (n + 1,)
            Piece boundaries relative to the start of the call (s): 0 first,
            strictly increasing; the last is the call's duration.
        input_speeds : array_like (n,)
            Sun speed at the start of each piece (rad/s), >= 0.
        input_torque : float, optional
            Sun torque over the call (N*m); default: unchanged.
        slopes : array_like (n,), optional
            Sun acceleration over each piece (rad/s^2); default 0.  The speed
            must stay >= 0.
        sample_times, mean_edges : array_like, optional
            As :meth:`advance`, within [0, duration].

        Returns
        -------
        Samples or None

        Raises
        ------
        InputError
            For invalid arguments or a speed the stability check refuses;
            every argument and every modal data set is checked before
            anything changes.
        """
        torque = self.input_torque if input_torque is None else input_torque
        require_finite("input_torque", torque)
        torque = float(torque)
        scale = mesh_frequency_of(self.gearset, self._carrier_ratio)  # Hz of mesh per rad/s of sun speed
        try:
            knots = np.asarray(knot_times, dtype=float)
            speeds = np.asarray(input_speeds, dtype=float)
            rates = None if slopes is None else np.asarray(slopes, dtype=float)
        except (TypeError, ValueError):
            raise InputError("knot_times, input_speeds and slopes must be arrays of numbers") from None
        if speeds.ndim != 1 or speeds.size == 0 or not np.all(np.isfinite(speeds)) or np.any(speeds < 0):
            raise InputError("input_speeds must be a 1-D array of finite speeds >= 0 rad/s")
        profile = PhaseProfile(knots, speeds * scale, None if rates is None else rates * scale)
        duration = profile.duration
        sample_times, mean_edges = check_sampling(sample_times, mean_edges, duration)
        blocks = profile_blocks(profile, SPREAD / self._carrier_ratio * scale, scale)
        end_speed = profile.end_rate / scale
        self._check_separation([speed for _, _, speed in blocks] + [end_speed], torque)
        # Every modal data set the call needs, built (or refused) before anything changes.  Kept for
        # the loop below unless they would not fit the caches' memory (a fault's long period):
        # then only checked here, and fetched again (from the caches, or built) block by block.
        keep = len(blocks) * self._speed_bytes <= _CACHE_BYTES
        plans = []
        for _, _, speed in blocks:
            plan = self._block_plan(speed)
            plans.append(plan if keep else None)
        end_plan = self._block_plan(end_speed)
        t0, angle0 = self.time, self.carrier_angle
        x, lead = self.physical_state(), self._tracks[0]
        parts, pieces = [], []
        for (a, b, speed), plan in zip(blocks, plans):
            data, weights, _, exact = plan if plan is not None else self._block_plan(speed)
            tracks = self._seeded_tracks(data, exact, x, speed, torque, lead)
            sub = profile.between(a, b)
            if sample_times is not None:
                low = 0 if a == 0 else int(np.searchsorted(sample_times, a, side="right"))
                high = int(np.searchsorted(sample_times, b, side="right"))
                local = np.minimum(sample_times[low:high] - a, b - a) if high > low else None
                got = [t.advance_profile(sub, sample_times=local) for t in tracks]
                if local is not None:
                    parts.append(Samples(got[0].times, got[0].carrier_angle, _mix(weights, [g.values for g in got])))
            elif mean_edges is not None and max(a, mean_edges[0]) < min(b, mean_edges[-1]):
                lo, hi = max(a, mean_edges[0]), min(b, mean_edges[-1])
                points = np.concatenate([[lo], mean_edges[(mean_edges > lo) & (mean_edges < hi)], [hi]])
                got = [t.advance_profile(sub, mean_edges=np.minimum(points - a, b - a)).values for t in tracks]
                pieces.append((points[:-1], np.diff(points), _mix(weights, got)))
            else:
                for t in tracks:
                    t.advance_profile(sub)
            x, lead = _mix(weights, [t.physical_state() for t in tracks]), tracks[0]
        # From here on the end speed is held: its own nodes (or exact data), seeded from the blend.
        data, weights, nodes, exact = end_plan
        f_end = profile.end_rate
        data = data if exact else [d.retimed(f_end) for d in data]
        tracks = self._seeded_tracks(data, exact, x, end_speed, torque, lead)
        if exact:
            self._use_exact(tracks[0])
        else:
            self._tracks, self._weights, self._nodes_used = tracks, weights, nodes
            self._block_left, self._held = BLOCK, 0.0
        if sample_times is not None:
            return Samples(*(np.concatenate([getattr(p, n) for p in parts]) for n in ("times", "carrier_angle", "values")))
        if mean_edges is None:
            return None
        left = np.concatenate([p[0] for p in pieces])
        width = np.concatenate([p[1] for p in pieces])
        interval = np.clip(np.searchsorted(mean_edges, left + 0.5 * width) - 1, 0, mean_edges.size - 2)
        totals = np.zeros((mean_edges.size - 1, self.output_count))
        np.add.at(totals, interval, np.concatenate([p[2] for p in pieces]) * width[:, None])
        centres = (mean_edges[1:] + mean_edges[:-1]) / 2
        angles = angle0 + 2 * math.pi * profile.phase_at(centres) / self.gearset.geometry.ring_teeth
        return Samples(t0 + centres, angles, totals / np.diff(mean_edges)[:, None])

    def _block_plan(self, speed: float):
        """(modal data, weights, nodes, exact) for a block at sun ``speed`` (rad/s); may refuse."""
        if not self.exact_speed:
            j, w = bracket(speed * self._carrier_ratio)
            nodes = (j,) if w == 0 else (j, j + 1)
            try:
                return self._node_data(nodes), (np.ones(1) if w == 0 else np.array([1 - w, w])), nodes, False
            except UnstableOperatingPoint:
                pass  # a node is unstable: judge the speed itself (below)
        return [self.dynamics(speed)], np.ones(1), (), True

    def _seeded_tracks(self, data, exact: bool, x, speed: float, torque: float, lead: ModalTrack) -> list[ModalTrack]:
        """Tracks on ``data`` at the clock of ``lead``, all in physical state ``x``."""
        tracks = []
        for d in data:
            provider = self.dynamics if exact else (lambda s, d=d: d)
            track = ModalTrack(self, provider, speed, torque, lead._phase_sum, lead._time_sum)
            if exact:
                track._dyn = d
            track._segment, track._cycle = lead._segment, lead._cycle
            track.set_physical_state(x)
            tracks.append(track)
        return tracks

    def step(self, duration: float, input_speed: float, input_torque: float) -> np.ndarray:
        """Advance by ``duration`` (s) and return the outputs at its end.

        The fast path for co-simulation, one communication step per call: the
        same result as ``advance(duration, ..., sample_times=[duration])``,
        in the order of :func:`output_names`.

        Raises
        ------
        InputError
            For a negative or non-finite step or invalid inputs, or a speed at
            which the free vibration does not decay; nothing changes then.
        """
        self._begin_step(duration, input_speed, input_torque)
        for start, length in self._walk(duration):
            if len(self._tracks) == 1 and self._block_left == math.inf:
                return self._tracks[0].step(duration - start, self.input_speed, self.input_torque)
            values = self._blend([track.step(length, track._speed, track._torque) for track in self._tracks])
            self._after_piece(length)
        return values

    def _begin_step(self, duration: float, input_speed: float, input_torque: float) -> None:
        """Check a one-step call's arguments and hold its inputs; refuses before anything changes."""
        require_finite("duration", duration)
        if duration < 0:
            raise InputError(f"duration must be >= 0 s, got {duration!r}")
        if input_speed != self.input_speed or input_torque != self.input_torque:
            _check_inputs(input_speed, input_torque)  # before _prepare_hold builds anything
            self._check_separation((float(input_speed),), float(input_torque))
        self._prepare_hold(input_speed, duration)
        self._hold_inputs(input_speed, input_torque)

    def step_with_sums(self, duration: float, input_speed: float, input_torque: float) -> tuple[np.ndarray, np.ndarray]:
        """:meth:`step`, and the exact means over the step of the summed sun-mesh and ring-mesh forces (N).

        Returns
        -------
        (ndarray, ndarray)
            The outputs at the end of the step, as :meth:`step` returns them,
            and the two means (2,).

        Raises
        ------
        InputError
            As :meth:`step`; nothing changes then.
        """
        self._begin_step(duration, input_speed, input_torque)
        if duration == 0:
            results = [track.step_with_sums(0.0, track._speed, track._torque) for track in self._tracks]
            return self._blend([r[0] for r in results]), self._blend([r[1] for r in results])
        if len(self._tracks) == 1 and self._block_left == math.inf:
            # The usual case, before the walk and its sums are set up: one exact track for the whole step.
            return self._tracks[0].step_with_sums(duration, self.input_speed, self.input_torque)
        total = np.zeros(2)
        for start, length in self._walk(duration):
            if len(self._tracks) == 1 and self._block_left == math.inf:
                values, sums = self._tracks[0].step_with_sums(duration - start, self.input_speed, self.input_torque)
                if start == 0:
                    return values, sums  # the usual case: one exact track for the whole step
                total += sums * (duration - start)
                break
            results = [track.step_with_sums(length, track._speed, track._torque) for track in self._tracks]
            values = self._blend([r[0] for r in results])
            total += self._blend([r[1] for r in results]) * length
            self._after_piece(length)
        return values, total / duration

    def step_means(self, duration: float, input_speed: float, input_torque: float, intervals: int) -> np.ndarray:
        """Advance by ``duration`` (s); return the exact output means over its ``intervals`` equal parts.

        The fast path of ``advance(duration, ..., mean_edges=...)`` for
        acquisition one communication step at a time; rows are intervals,
        columns as :func:`output_names`.

        Raises
        ------
        InputError
            For a bad interval count or step, invalid inputs, or a speed at
            which the free vibration does not decay; nothing changes then.
        """
        if isinstance(intervals, bool) or not isinstance(intervals, (int, np.integer)) or intervals < 1:
            raise InputError(f"intervals must be an integer >= 1, got {intervals!r}")
        require_positive("duration", duration, "s")
        if input_speed != self.input_speed or input_torque != self.input_torque:
            _check_inputs(input_speed, input_torque)  # before _prepare_hold builds anything
            self._check_separation((float(input_speed),), float(input_torque))
        self._prepare_hold(input_speed, duration)
        self._hold_inputs(input_speed, input_torque)
        if len(self._tracks) == 1 and self._block_left == math.inf:
            return self._tracks[0].step_means(duration, self.input_speed, self.input_torque, intervals)
        if duration <= self._block_left * (1 + BLOCK_TOLERANCE):
            means = self._blend([t.step_means(duration, t._speed, t._torque, intervals) for t in self._tracks])
            self._after_piece(duration)
            return means
        edges = np.arange(intervals + 1) * (duration / intervals)
        return self._advance_means(duration, edges).values


def _check_inputs(speed, torque) -> None:
    require_input_speed(speed)
    require_finite("input_torque", torque)


def _inside(sample_times: np.ndarray, start: float, length: float) -> np.ndarray | None:
    """The sample times in the piece [start, start + length] of a call, relative to its start; None if none.

    A sample at a block end (to round-off) takes the blend before the
    restart, as step() returns.
    """
    slack = BLOCK * BLOCK_TOLERANCE
    low = 0 if start == 0 else int(np.searchsorted(sample_times, start + slack, side="right"))
    high = int(np.searchsorted(sample_times, start + length + slack, side="right"))
    return np.minimum(sample_times[low:high] - start, length) if high > low else None


def _mix(weights, arrays):
    """The blend sum(w_i * a_i) of the tracks' results."""
    if len(arrays) == 1:
        return arrays[0]
    return weights[0] * arrays[0] + weights[1] * arrays[1]
