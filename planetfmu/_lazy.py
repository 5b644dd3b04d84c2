"""Lazy re-exports for package ``__init__`` modules.

A package names what it offers without importing it: the first access to
``planetfmu.simulate`` imports :mod:`planetfmu.runs.batch`.  The command
line's ``planetfmu info`` then starts without loading scipy's linear algebra
and signal processing, which it does not use.
"""

from __future__ import annotations

import importlib
from collections.abc import Callable, Mapping

__all__ = ["lazy_exports"]


def lazy_exports(package: str, exports: Mapping[str, str]) -> tuple[Callable, Callable]:
    """``__getattr__`` and ``__dir__`` for ``package`` that import each name from its module on first use.

    Parameters
    ----------
    package : str
        ``__name__`` of the package.
    exports : mapping
        Exported name -> module relative to the package (e.g. ``".runs.batch"``).
    """

    def __getattr__(name: str):
        module = exports.get(name)
        if module is None:
            raise AttributeError(f"module {package!r} has no attribute {name!r}")
        value = getattr(importlib.import_module(module, package), name)
        globals_of_package = importlib.import_module(package).__dict__
        globals_of_package[name] = value  # later accesses skip __getattr__
        return value

    def __dir__() -> list[str]:
        return sorted(set(importlib.import_module(package).__dict__) | set(exports))

    return __getattr__, __dir__
