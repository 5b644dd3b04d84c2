"""Exception classes of planetfmu.

Every class subclasses a built-in exception so that callers may catch either
the specific planetfmu error or the built-in one they already expect.
"""

from __future__ import annotations

from collections.abc import Iterable

__all__ = ["ConfigError", "InputError", "FmuError"]


class ConfigError(ValueError):
    """One or more parameters of a gear set description break a rule.

    Parameters
    ----------
    problems : iterable of str
        One readable sentence per problem, each naming the parameter and the
        rule it breaks.  All problems are collected before raising, so a user
        fixes a configuration in one pass.
    """

    def __init__(self, problems: Iterable[str]):
        self.problems = tuple(problems)
        if not self.problems:
            raise ValueError("ConfigError needs at least one problem")
        if len(self.problems) == 1:
            message = self.problems[0]
        else:
            message = f"{len(self.problems)} problems: " + "; ".join(self.problems)
        super().__init__(message)


class InputError(ValueError):
    """A run-time input (speed, torque, step size, sample times) is invalid."""


class FmuError(RuntimeError):
    """An FMU call failed; the message holds the FMU's own log lines."""
