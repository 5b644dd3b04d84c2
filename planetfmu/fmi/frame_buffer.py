"""The frame variables of an FMI 2 slave, held in one float array.

An FMU built with a frame size K > 1 has hundreds of Real variables
``name[k]`` (the gearbox 17*K outputs, the sensor (N + 1)*K inputs and
(N + 1)*K outputs).  As attributes, each step would write them one by one
and each fmi2GetReal/fmi2SetReal would look them up one by one, which costs
more than the step's physics.  :class:`FrameBuffer` keeps them in one numpy
array instead: a step writes a whole frame with one slice assignment
(:meth:`FrameBuffer.block` gives the (names, K) view), and the vectorised
access (:mod:`.pythonfmu_access`) serves a request with one fancy index.
pythonfmu still sees ordinary variables: each frame variable is registered
with a getter and setter on its slot, so FMU state save and restore work as
for any other variable.
"""

from __future__ import annotations

import numpy as np

__all__ = ["FrameBuffer", "is_frame_name"]


def is_frame_name(name: str) -> bool:
    """Whether ``name`` is an FMI 2 structured frame name ``base[k]`` (:func:`.variables.frame_name`)."""
    return name.endswith("]") and "[" in name


class FrameBuffer:
    """Slots of a slave's frame variables, in registration order.

    Parameters
    ----------
    names : sequence of str
        The frame variables' names ``base[k]``, in the order they are
        registered (each base's K samples together, k = 1..K).
    starts : sequence of float
        Their start values (the unit of each variable's declaration).
    """

    def __init__(self, names, starts):
        self.values = np.array(starts, dtype=float)
        self.slot = {name: i for i, name in enumerate(names)}
        if len(self.slot) != self.values.size:
            raise ValueError("frame variable names must be unique and match their start values")

    def block(self, bases, frame_size: int) -> np.ndarray:
        """A writable (len(bases), K) view of the frames of ``bases`` (e.g. ``["v_1", "v_2"]``).

        Raises
        ------
        ValueError
            If the frames of ``bases`` are not registered one after the other.
        """
        first = self.slot[f"{bases[0]}[1]"]
        expected = range(first, first + len(bases) * frame_size)
        names = [f"{base}[{k}]" for base in bases for k in range(1, frame_size + 1)]
        if [self.slot.get(name) for name in names] != list(expected):
            raise ValueError(f"the frames of {list(bases)} are not contiguous in the frame buffer")
        return self.values[first : first + len(bases) * frame_size].reshape(len(bases), frame_size)

    def getter(self, name: str):
        """pythonfmu getter of the variable ``name`` (a float)."""
        values, slot = self.values, self.slot[name]
        return lambda: float(values[slot])

    def setter(self, name: str):
        """pythonfmu setter of the variable ``name``."""
        values, slot = self.values, self.slot[name]

        def set_value(value):
            values[slot] = value

        return set_value
