"""One FMU instance under fmpy, addressed by variable name, with its log collected.

Every failed FMI call raises :class:`planetfmu.errors.FmuError` carrying the
messages the FMU logged during that call, so a master can report the FMU's
own reason.
"""

from __future__ import annotations

import itertools
import shutil
import sys
import tempfile
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

from ..errors import FmuError, InputError

__all__ = ["FmpyInstance", "FmuInstance", "RealPort", "collected_log", "route_logs"]


class RealPort:
    """fmi2GetReal / fmi2SetReal on a fixed list of value references, with buffers built once.

    fmpy's ``getReal``/``setReal`` build two ctypes arrays and a Python list
    on every call, about 1 ms per 1 ms step for the 350 values a 50-sample
    frame moves; a master stepping the same variables every step needs that
    only once.  Statuses are checked as fmpy checks them (FMICallException).

    Parameters
    ----------
    fmu : fmpy.fmi2.FMU2Slave
        An instantiated slave.
    refs : sequence of int
        Value references.
    """

    def __init__(self, fmu, refs):
        import numpy as np
        from fmpy.fmi2 import fmi2Real, fmi2ValueReference

        self._fmu = fmu
        self._count = len(refs)
        self._refs = (fmi2ValueReference * self._count)(*refs)
        self._buffer = (fmi2Real * self._count)()
        self._values = np.ctypeslib.as_array(self._buffer)

    def get(self):
        """The values (ndarray, a copy)."""
        self._fmu.fmi2GetReal(self._fmu.component, self._refs, self._count, self._buffer)
        return self._values.copy()

    def set(self, values) -> None:
        """Set the values (array-like of ``len(refs)`` numbers)."""
        self._values[:] = values
        self._fmu.fmi2SetReal(self._fmu.component, self._refs, self._count, self._buffer)


class FmpyInstance:
    """What an FMU instance under fmpy offers whatever its FMI version: names, calls with the log, release.

    A subclass loads and instantiates the FMU and sets ``path``,
    ``variables`` (name -> fmpy model variable), ``log``, ``instance_name``,
    ``fmu`` (fmpy's slave, None until loaded), ``_instantiated``,
    ``_closed``, ``_unzipped`` (the extracted folder) and ``_owns_folder``
    (remove it on close).
    """

    def refs(self, names) -> list[int]:
        """Value references of the variables ``names``."""
        try:
            return [self.variables[name].valueReference for name in names]
        except KeyError as error:
            raise InputError(f"{self.path.name} has no variable {error.args[0]!r}") from None

    def call(self, function, *args):
        """Call an FMI function; failures raise FmuError with the FMU's log."""
        from fmpy.fmi1 import FMICallException

        logged = len(self.log)
        try:
            return function(*args)
        except FMICallException as error:
            detail = "; ".join(self.log[logged:]) or "no message logged"
            raise FmuError(f"{self.path.name}: {error} {detail}") from None

    def close(self) -> None:
        """Terminate and free the instance, unload its library, drop its log route and extracted folder.

        Safe to call more than once and on a partly constructed instance.
        """
        from fmpy.fmi1 import FMICallException

        if self._closed:
            return
        self._closed = True
        try:
            if self._instantiated:
                try:
                    self.fmu.terminate()
                except FMICallException:  # already failed or not initialised: freeing is what matters
                    pass
                self.fmu.freeInstance()  # also unloads the library
            elif self.fmu is not None:
                self.fmu.freeLibrary()
        finally:
            _LOGS.pop(self.instance_name, None)
            if self._owns_folder and self._unzipped:
                shutil.rmtree(self._unzipped, ignore_errors=True)


class FmuInstance(FmpyInstance):
    """One instantiated FMU with name-based access and its log collected.

    Parameters
    ----------
    path : Path
        The .fmu file.
    instance_name : str
        Prefix of the FMI instance name (a unique number is appended).
    unzipped : Path, optional
        An existing extraction of ``path`` to share (kept on close); by
        default the FMU is extracted into a temporary folder removed on close.

    Raises
    ------
    FmuError
        If ``path`` is not a co-simulation FMU, its shared library cannot be
        loaded or ``fmi2Instantiate`` fails (with the FMU's logged message).
        Nothing is left behind then: no extracted folder, no log route, no
        loaded library.
    """

    def __init__(self, path: Path, instance_name: str, unzipped: Path | None = None):
        from fmpy import extract, read_model_description
        from fmpy.fmi2 import FMU2Slave

        # fmpy's logger proxy keeps one Python logger per process, so messages of
        # all instances reach the last one installed: route them by a unique name.
        self.instance_name = f"{instance_name}#{next(_INSTANCE_NUMBERS)}"
        self.path = Path(path)
        self.description = read_model_description(str(self.path))
        if self.description.coSimulation is None:
            raise FmuError(f"{self.path.name} does not support co-simulation")
        self.variables = {v.name: v for v in self.description.modelVariables}
        self.log: list[str] = []
        self._owns_folder = unzipped is None
        self._unzipped = str(unzipped) if unzipped else None
        self.fmu = None
        self._instantiated = False
        self._closed = False
        try:
            if self._owns_folder:
                self._unzipped = tempfile.mkdtemp(prefix="planetfmu_fmu_")
                extract(str(self.path), self._unzipped)
            try:
                self.fmu = FMU2Slave(
                    guid=self.description.guid,
                    unzipDirectory=self._unzipped,
                    modelIdentifier=self.description.coSimulation.modelIdentifier,
                    instanceName=self.instance_name,
                )
            except Exception as error:  # fmpy raises a plain Exception for a missing or unloadable library
                raise FmuError(f"{self.path.name}: cannot load the FMU's shared library: {error}") from None
            _LOGS[self.instance_name] = self.log
            try:
                self.fmu.instantiate(loggingOn=True, callbacks=route_logs())
            except Exception:  # fmpy raises a plain Exception when fmi2Instantiate returns NULL
                detail = "; ".join(self.log) or "no message logged"
                raise FmuError(f"{self.path.name}: fmi2Instantiate failed: {detail}") from None
            self._instantiated = True
        except BaseException:
            self.close()
            raise

    def set(self, values: dict) -> None:
        """Set variables by name; the type comes from the model description."""
        groups: dict[str, tuple[list, list]] = {}
        for name, value in values.items():
            kind = self.variables[name].type
            refs, vals = groups.setdefault(kind, ([], []))
            refs.append(self.variables[name].valueReference)
            vals.append(value)
        setters = {"Real": self.fmu.setReal, "Integer": self.fmu.setInteger, "Boolean": self.fmu.setBoolean}
        for kind, (refs, vals) in groups.items():
            self.call(setters[kind], refs, vals)

    def initialise(self, values: dict) -> None:
        """Set up the experiment at t = 0, set ``values`` (by name) in initialisation mode and leave it.

        Parameters
        ----------
        values : dict
            Parameters and input start values by variable name.

        Raises
        ------
        FmuError
            If an FMI call fails (with the FMU's logged message).
        """
        self.call(self.fmu.setupExperiment, None, 0.0)
        self.call(self.fmu.enterInitializationMode)
        self.set(values)
        self.call(self.fmu.exitInitializationMode)

    def integer(self, name: str) -> int:
        """The Integer variable ``name``'s current value."""
        return self.call(self.fmu.getInteger, self.refs([name]))[0]


_INSTANCE_NUMBERS = itertools.count(1)
_LOGS: dict[str, list[str]] = {}  # instance name -> its log lines
_CALLBACKS = []  # the one fmi2CallbackFunctions of the process, once made


def route_logs():
    """The FMI callbacks that route every FMU message by instance name; made and installed once.

    fmpy's native logger proxy keeps a single Python logger per process (the
    last one installed) and calls it for every instance, also those fmpy makes
    with its default callbacks.  Installing one logger, once, and keeping it
    for the process's life means the proxy never calls a freed ctypes callback.

    Returns
    -------
    fmpy.fmi2.fmi2CallbackFunctions
    """
    if not _CALLBACKS:
        from ctypes import byref

        from fmpy import calloc, free
        from fmpy.fmi2 import (
            fmi2CallbackAllocateMemoryTYPE,
            fmi2CallbackFreeMemoryTYPE,
            fmi2CallbackFunctions,
            fmi2CallbackLoggerTYPE,
        )
        from fmpy.logging import addLoggerProxy

        callbacks = fmi2CallbackFunctions()
        callbacks.logger = fmi2CallbackLoggerTYPE(_route_log_message)
        callbacks.allocateMemory = fmi2CallbackAllocateMemoryTYPE(calloc)
        callbacks.freeMemory = fmi2CallbackFreeMemoryTYPE(free)
        addLoggerProxy(byref(callbacks))  # replaces callbacks.logger by the proxy: call it only once
        _CALLBACKS.append(callbacks)
    return _CALLBACKS[0]


@contextmanager
def collected_log(instance_name: str) -> Iterator[list[str]]:
    """Collect the messages of FMU instances named ``instance_name`` (by another runner) while inside.

    Installs :func:`route_logs`, through which instances created elsewhere
    (e.g. by fmpy's SSP runner, with fmpy's default callbacks) log too.

    Parameters
    ----------
    instance_name : str
        The FMI instance name the other runner uses.

    Returns
    -------
    context manager yielding list of str
        The messages, in order; the route is removed on exit.
    """
    route_logs()
    log = _LOGS.setdefault(instance_name, [])
    try:
        yield log
    finally:
        _LOGS.pop(instance_name, None)


def _route_log_message(component, instance, status, category, message) -> None:
    name = instance.decode("utf-8", "replace") if instance else ""
    text = message.decode("utf-8", "replace")
    log = _LOGS.get(name)
    if log is None:
        # Not ours (or already freed): print like fmpy's default logger rather than keep it forever.
        print(f"[{name}] {text}", file=sys.stderr)
    else:
        log.append(text)
