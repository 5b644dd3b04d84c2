"""Vectorised Real access for the pythonfmu slaves in fmu_src/.

pythonfmu 0.7 answers fmi2GetReal and fmi2SetReal one variable at a time,
through a Python closure per variable; a frame FMU with hundreds of
variables spends more time there than in its physics.  The slaves keep every
scalar variable as a plain attribute and every frame sample ``name[k]`` in
one :class:`~.frame_buffer.FrameBuffer` (:func:`planetfmu.fmi.variables.register`),
so a whole request is served in one pass: the attributes from the
instance's ``__dict__``, the frame samples by one fancy index.  A stepping
master asks for the same value references at every step, so the plans of
the last few long requests (which values come from where) are kept; a short
request (fmpy's SSP runner asks for one variable at a time) is answered
straight from the name and slot tables.  Anything the fast path does not
know (another type, a variable without a setter) goes to pythonfmu's own
method, which keeps its errors.
"""

from __future__ import annotations

from collections import OrderedDict

import numpy as np

__all__ = ["vectorised_real_access"]

_NAMES = "_planetfmu_real_names"  # value reference -> attribute, every scalar Real
_SLOTS = "_planetfmu_real_slots"  # value reference -> frame buffer slot, every frame sample
_SETTABLE = "_planetfmu_settable_reals"  # the Reals pythonfmu would set
_READABLE = "_planetfmu_readable_reals"  # every Real
_PLANS = "_planetfmu_access_plans"  # (kind, value references) -> plan, the most recent last
_KEPT_PLANS = 8  # long requests whose plans are kept (a master's few distinct transfers)
_SHORT = 8  # requests up to this long are answered without a plan


class _Plan:
    """Where the values of one request live: attributes (positions, names) and frame slots (positions, slots)."""

    def __init__(self, vrs, names, slots):
        self.size = len(vrs)
        in_buffer = [(p, slots[vr]) for p, vr in enumerate(vrs) if vr in slots]
        self.attributes = [(p, names[vr]) for p, vr in enumerate(vrs) if vr not in slots]
        self.positions = np.array([p for p, _ in in_buffer], dtype=np.intp)
        self.slots = np.array([s for _, s in in_buffer], dtype=np.intp)
        self.frames_only = bool(in_buffer) and not self.attributes


def vectorised_real_access(cls):
    """Class decorator: ``get_real`` and ``set_real`` of ``cls`` read and write attributes and frames in one pass."""
    base_get, base_set = cls.get_real, cls.set_real

    def get_real(self, vrs):
        attributes = self.__dict__
        if len(vrs) <= _SHORT:
            names, slots = _real_names(self)
            try:
                return [float(attributes[names[vr]]) if vr not in slots else float(attributes["_frames"].values[slots[vr]])
                        for vr in vrs]
            except KeyError:  # not a plain Real: pythonfmu decides (and raises for other types)
                return base_get(self, vrs)
        plan = _plan(self, "get", vrs)
        if plan is None:
            return base_get(self, vrs)
        if plan.frames_only:
            return attributes["_frames"].values[plan.slots].tolist()
        try:
            if not plan.slots.size:
                return [float(attributes[name]) for _, name in plan.attributes]
            out = np.empty(plan.size)
            out[plan.positions] = attributes["_frames"].values[plan.slots]
            for position, name in plan.attributes:
                out[position] = attributes[name]
        except KeyError:  # not a plain Real attribute: pythonfmu decides
            return base_get(self, vrs)
        return out.tolist()

    def set_real(self, vrs, values):
        values = list(values)
        if len(values) != len(vrs):
            raise ValueError(f"fmi2SetReal: {len(vrs)} value references but {len(values)} values")
        if len(vrs) <= _SHORT:
            names, slots = _real_names(self)
            settable = self.__dict__[_SETTABLE]
            if not all(vr in settable for vr in vrs):
                base_set(self, vrs, values)
                return
            for vr, value in zip(vrs, values):
                if vr in slots:
                    self.__dict__["_frames"].values[slots[vr]] = value
                else:
                    self.__dict__[names[vr]] = value
            return
        plan = _plan(self, "set", vrs)
        if plan is None:
            base_set(self, vrs, values)
            return
        if plan.frames_only:
            self.__dict__["_frames"].values[plan.slots] = values
            return
        if plan.slots.size:
            self.__dict__["_frames"].values[plan.slots] = [values[p] for p in plan.positions]
        self.__dict__.update((name, values[p]) for p, name in plan.attributes)

    cls.get_real, cls.set_real = get_real, set_real
    return cls


def _plan(slave, kind: str, vrs) -> _Plan | None:
    """The plan of request ``vrs`` ("get" or "set"), or None if pythonfmu's own method must serve it."""
    plans = slave.__dict__.get(_PLANS)
    if plans is None:
        plans = slave.__dict__[_PLANS] = OrderedDict()
    key = (kind, tuple(vrs))
    plan = plans.get(key)
    if plan is not None:
        plans.move_to_end(key)
        return plan
    names, slots = _real_names(slave)
    known = slave.__dict__[_SETTABLE if kind == "set" else _READABLE]
    if not all(vr in known for vr in key[1]):
        return None
    plans[key] = plan = _Plan(key[1], names, slots)
    if len(plans) > _KEPT_PLANS:
        plans.popitem(last=False)
    return plan


def _real_names(slave) -> tuple[dict[int, str], dict[int, int]]:
    """(value reference -> attribute name, value reference -> frame slot), built on first use."""
    names = slave.__dict__.get(_NAMES)
    if names is None:  # first use, after every variable is registered
        buffer = slave.__dict__.get("_frames")
        frame_slots = {} if buffer is None else buffer.slot
        reals = {vr: var for vr, var in slave.vars.items() if type(var).__name__ == "Real"}
        slots = {vr: frame_slots[var.local_name] for vr, var in reals.items() if var.local_name in frame_slots}
        names = {vr: var.local_name for vr, var in reals.items() if vr not in slots}
        slave.__dict__[_SETTABLE] = frozenset(vr for vr, var in reals.items() if var.setter is not None)
        slave.__dict__[_READABLE] = frozenset(reals)
        slave.__dict__[_SLOTS] = slots
        slave.__dict__[_NAMES] = names
    return names, slave.__dict__[_SLOTS]
