"""Speed interpolation: what makes a continuously changing speed cheap.

A new sun speed changes the model in two ways.  The mesh phase, hence every
stiffness switching instant, moves with the speed; the engine integrates it
exactly at any speed.  The gyroscopic and centripetal terms change the
modal data, and an exact decomposition costs about 18 ms per speed, so a
speed that changes every step would make a run hundreds of times slower
than real time.

Between two fixed *nodes* of carrier speed, spaced :data:`NODE_SPACING`
apart, the engine therefore runs two tracks from the same state: each with
the modal data of one node, retimed to the actual mesh frequency
(:meth:`.modal.SpeedDynamics.retimed`), so both switch at the exact
instants.  Their outputs and states are blended linearly with the weight
of the actual speed between the nodes, and after at most :data:`BLOCK` of
time both tracks restart from the blended state.  The system matrix is
linear in the carrier speed apart from the small centripetal term, so the
blend of the two tracks' step maps equals the exact step map up to terms in
(BLOCK * NODE_SPACING)^2; docs/time.md ("Changing speed") gives the
derivation and the measured errors.

A speed held for :data:`HOLD` gets its own exact decomposition, so a run at
constant speed, or the plateau of a staircase, is integrated exactly.

Stability is checked at the nodes (each node's own Floquet multipliers,
docs/stability.md); a stability zone narrower than the node spacing could
lie between two stable nodes, so use ``exact_speed`` to check every speed.
"""

from __future__ import annotations

import math

import numpy as np

__all__ = ["NODE_SPACING", "BLOCK", "HOLD", "SPREAD", "bracket", "profile_blocks"]

#: Spacing of the interpolation nodes in carrier speed (rad/s).
NODE_SPACING = 1.0
#: Longest time the two tracks run apart before they restart from the blend (s).
BLOCK = 1e-3
#: A speed held this long gets its exact decomposition (s).
HOLD = 20e-3
#: Widest range of carrier speed (rad/s) one block of a changing-speed call
#: (:meth:`~.engine.Engine.advance_profile`) takes at its mean speed.
SPREAD = 0.02
# A block whose remainder is below this fraction of BLOCK ends now: computed
# step ends (k*h) and block ends differ by round-off only.
BLOCK_TOLERANCE = 1e-9


def bracket(carrier_speed: float) -> tuple[int, float]:
    """Lower node index j and weight w of the upper node for ``carrier_speed`` (rad/s).

    The speed is (1 - w) * node(j) + w * node(j + 1), with node(j) = j * NODE_SPACING
    and 0 <= w < 1.
    """
    position = carrier_speed / NODE_SPACING
    j = math.floor(position)
    return j, position - j


def profile_blocks(profile, spread: float, scale: float) -> list[tuple[float, float, float]]:
    """Blocks (start s, end s, mean sun speed rad/s) of a :class:`~.phase_profile.PhaseProfile` call.

    Each block lasts at most :data:`BLOCK` and spans at most ``spread`` of mesh
    frequency (Hz; :data:`SPREAD` of carrier speed); ``scale`` is the mesh
    frequency per sun speed (Hz per rad/s).
    """
    starts, ends = profile.rates, profile.rates + profile.slopes * profile.widths
    # Atoms: each piece cut into parts that respect both limits alone.
    parts = np.maximum(np.ceil(profile.widths / BLOCK * (1 - BLOCK_TOLERANCE)), np.ceil(np.abs(ends - starts) / spread))
    parts = np.maximum(parts, 1).astype(np.int64)
    piece = np.repeat(np.arange(parts.size), parts)
    index = np.arange(piece.size) - np.repeat(np.cumsum(parts) - parts, parts)
    a = profile.knots[piece] + profile.widths[piece] * index / parts[piece]
    b = profile.knots[piece] + profile.widths[piece] * (index + 1) / parts[piece]
    b[np.cumsum(parts) - 1] = profile.knots[1:]  # piece ends exactly
    fa = starts[piece] + profile.slopes[piece] * (a - profile.knots[piece])
    fb = starts[piece] + profile.slopes[piece] * (b - profile.knots[piece])
    low, high = np.minimum(fa, fb), np.maximum(fa, fb)
    blocks, first, lo, hi = [], 0, low[0], high[0]
    for i in range(1, a.size):  # greedy merge of consecutive atoms
        l2, h2 = min(lo, low[i]), max(hi, high[i])
        if b[i] - a[first] <= BLOCK * (1 + BLOCK_TOLERANCE) and h2 - l2 <= spread:
            lo, hi = l2, h2
            continue
        blocks.append((first, i))
        first, lo, hi = i, low[i], high[i]
    blocks.append((first, a.size))
    phases = profile.phase_at(np.append(a, b[-1]))
    result = []
    for i, j in blocks:
        start, end = float(a[i]), float(b[j - 1])
        result.append((start, end, float((phases[j] - phases[i]) / (scale * (end - start)))))
    return result
