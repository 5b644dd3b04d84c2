"""One FMU instance under fmpy, addressed by variable name, with its log collected.

Every failed FMI call raises :class:`planetfmu.errors.FmuError` carrying the
messages the FMU logged during that call, so a master can report the FMU's
own reason.
"""

from __future__ import annotations

import itertools
import shutil
import tempfile
from pathlib import Path

from ..errors import FmuError, InputError

__all__ = ["FmuInstance"]


class FmuInstance:
    """One instantiated FMU with name-based access and its log collected.

    Parameters
    ----------
    path : Path
        The .fmu file.
    instance_name : str
    unzipped : Path, optional
        An existing extraction of ``path`` to share (kept on close); by
        default the FMU is extracted into a temporary folder removed on close.
    """

    def __init__(self, path: Path, instance_name: str, unzipped: Path | None = None):
        from fmpy import extract, read_model_description
        from fmpy.fmi2 import FMU2Slave

        # fmpy's logger proxy keeps one Python logger per process, so messages of
        # all instances reach the last one installed: route them by a unique name.
        instance_name = f"{instance_name}#{next(_INSTANCE_NUMBERS)}"
        self.path = Path(path)
        self.description = read_model_description(str(self.path))
        self._owns_folder = unzipped is None
        self._unzipped = str(unzipped) if unzipped else extract(str(self.path), tempfile.mkdtemp(prefix="planetfmu_fmu_"))
        self.variables = {v.name: v for v in self.description.modelVariables}
        self.log: list[str] = []
        self.fmu = FMU2Slave(
            guid=self.description.guid,
            unzipDirectory=self._unzipped,
            modelIdentifier=self.description.coSimulation.modelIdentifier,
            instanceName=instance_name,
        )
        _LOGS[instance_name] = self.log
        self.fmu.instantiate(loggingOn=True, callbacks=self._callbacks())

    def _callbacks(self):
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
        addLoggerProxy(byref(callbacks))
        self._keep_alive = callbacks  # ctypes callbacks must outlive the instance
        return callbacks

    def refs(self, names) -> list[int]:
        """Value references of the variables ``names``."""
        try:
            return [self.variables[name].valueReference for name in names]
        except KeyError as error:
            raise InputError(f"{self.path.name} has no variable {error.args[0]!r}") from None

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
        try:
            self.fmu.terminate()
        except Exception:  # already failed or not initialised: freeing is what matters
            pass
        self.fmu.freeInstance()
        _LOGS.pop(self.fmu.instanceName, None)
        if self._owns_folder:
            shutil.rmtree(self._unzipped, ignore_errors=True)


_INSTANCE_NUMBERS = itertools.count(1)
_LOGS: dict[str, list[str]] = {}  # instance name -> its log lines


def _route_log_message(component, instance, status, category, message) -> None:
    name = instance.decode("utf-8", "replace") if instance else ""
    _LOGS.setdefault(name, []).append(message.decode("utf-8", "replace"))
