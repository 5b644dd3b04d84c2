"""Runs: driving the dynamics and the signal chain over time.

* :mod:`.inputs`: time-varying speed and torque;
* :mod:`.record`: the sampled record every runner returns;
* :mod:`.batch`: library runs into a record (:func:`simulate`);
* :mod:`.stream`: one communication step at a time (:class:`GearboxStream`), as an FMU runs;
* :mod:`.csv_io`: records to and from CSV.

docs/time.md says which one to use when, and how their time stamps relate.
"""

from .._lazy import lazy_exports

_LAZY = {
    "iter_simulation": ".batch",
    "simulate": ".batch",
    "InputSchedule": ".inputs",
    "Record": ".record",
    "GearboxStream": ".stream",
}
__getattr__, __dir__ = lazy_exports(__name__, _LAZY)
__all__ = sorted(_LAZY)
