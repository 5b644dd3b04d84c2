"""The engine's output channels: one layout, named, for every consumer.

Every output row of the engine (and of the gearbox stream and FMU) holds, in
this order: the ring's acceleration x and y in the carrier frame (m/s^2), the
sun-mesh force of each planet (N), the ring-mesh force of each planet (N),
and v_i (m/s^2), the dynamic part of planet i's ring-mesh force over the ring
mass.  Code that needs a channel asks :class:`ChannelLayout` for it instead of
counting columns.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

__all__ = ["ChannelLayout", "output_names", "output_product", "RING_MOTION", "FIXED_FRAME"]

# Internal channels an engine built with ``ring_motion=True`` appends behind the
# public ones: the ring's translation x_r, y_r (m) and its rates (m/s), in the
# carrier frame.  Only the fixed-frame acceleration needs them (.housing).
RING_MOTION = ("ring_x", "ring_y", "ring_vx", "ring_vy")
# The ring's acceleration in the fixed frame (m/s^2), x and y along the housing's
# axes: derived from the channels above (.housing), not an engine channel.
FIXED_FRAME = ("ring_acc_fixed_x", "ring_acc_fixed_y")


@dataclass(frozen=True)
class ChannelLayout:
    """Column positions of the engine's channels for ``planets`` planets.

    Attributes
    ----------
    planets : int
        N.
    """

    planets: int

    @property
    def count(self) -> int:
        """Number of channels, 2 + 3N."""
        return 2 + 3 * self.planets

    @property
    def ring_acc_x(self) -> int:
        return 0

    @property
    def ring_acc_y(self) -> int:
        return 1

    @property
    def sun_mesh_force(self) -> slice:
        return slice(2, 2 + self.planets)

    @property
    def ring_mesh_force(self) -> slice:
        return slice(2 + self.planets, 2 + 2 * self.planets)

    @property
    def v(self) -> slice:
        return slice(2 + 2 * self.planets, 2 + 3 * self.planets)

    @property
    def ring_motion(self) -> slice:
        """The internal channels :data:`RING_MOTION`, behind the public ones (engines with ``ring_motion``)."""
        return slice(self.count, self.count + len(RING_MOTION))

    @property
    def names(self) -> list[str]:
        """Channel names in column order (the FMU output names)."""
        n = range(1, self.planets + 1)
        return (
            ["ring_acc_x", "ring_acc_y"]
            + [f"sun_mesh_force_{i}" for i in n]
            + [f"ring_mesh_force_{i}" for i in n]
            + [f"v_{i}" for i in n]
        )

    @classmethod
    def of(cls, values: np.ndarray) -> "ChannelLayout":
        """The layout of rows ``values`` (…, 2 + 3N)."""
        columns = np.shape(values)[-1]
        if (columns - 2) % 3 or columns < 5:
            raise ValueError(f"engine rows hold 2 + 3N channels, got {columns}")
        return cls((columns - 2) // 3)


def output_names(planets: int) -> list[str]:
    """Names of the engine's output channels for ``planets`` planets, in column order."""
    return ChannelLayout(planets).names


def output_product(a: np.ndarray, b: np.ndarray, public: int) -> np.ndarray:
    """``a @ b`` for an output map ``b`` (outputs last), the public channels apart from the internal ones.

    An engine with ``ring_motion`` appends internal channels to the output
    maps; a product over all columns at once may round the public ones
    differently (BLAS blocks by width), so they are formed by the product
    of their own columns, bit for bit those of an engine without them.
    """
    if b.shape[-1] == public:
        return np.matmul(a, b)
    return np.concatenate([np.matmul(a, b[..., :public]), np.matmul(a, b[..., public:])], axis=-1)
