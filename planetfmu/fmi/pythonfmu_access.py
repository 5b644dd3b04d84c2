"""Vectorised Real access for the pythonfmu slaves in fmu_src/.

pythonfmu 0.7 answers fmi2GetReal and fmi2SetReal one variable at a time,
through a Python closure per variable; a frame FMU with hundreds of
variables spends more time there than in its physics.  The slaves keep every
variable as a plain attribute (:func:`planetfmu.fmi.variables.register`), so
a whole request can be served from the instance's ``__dict__`` in one pass.
Anything the fast path does not know (another type, a variable without a
setter) goes to pythonfmu's own method, which keeps its errors.
"""

from __future__ import annotations

__all__ = ["vectorised_real_access"]

_NAMES = "_planetfmu_real_names"  # value reference -> attribute, every Real
_SETTABLE = "_planetfmu_settable_reals"  # the Reals pythonfmu would set


def vectorised_real_access(cls):
    """Class decorator: ``get_real`` and ``set_real`` of ``cls`` read and write attributes in one pass."""
    base_get, base_set = cls.get_real, cls.set_real

    def get_real(self, vrs):
        names = _real_names(self)
        attributes = self.__dict__
        try:
            return [float(attributes[names[vr]]) for vr in vrs]
        except KeyError:  # not a plain Real attribute: pythonfmu decides (and raises for other types)
            return base_get(self, vrs)

    def set_real(self, vrs, values):
        names = _real_names(self)
        settable = self.__dict__[_SETTABLE]
        if all(vr in settable for vr in vrs):
            self.__dict__.update(zip((names[vr] for vr in vrs), values))
        else:
            base_set(self, vrs, values)

    cls.get_real, cls.set_real = get_real, set_real
    return cls


def _real_names(slave) -> dict[int, str]:
    names = slave.__dict__.get(_NAMES)
    if names is None:  # first use, after every variable is registered
        reals = {vr: var for vr, var in slave.vars.items() if type(var).__name__ == "Real"}
        names = {vr: var.local_name for vr, var in reals.items()}
        slave.__dict__[_SETTABLE] = frozenset(vr for vr, var in reals.items() if var.setter is not None)
        slave.__dict__[_NAMES] = names
    return names
