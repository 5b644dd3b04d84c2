"""Checks of single values, shared by every layer.

One place decides what counts as a finite number, so the configuration, the
engine, the runs and the CLI accept and refuse the same values.  Problems
carry the name of the field they concern (:class:`Problem`), so an adapter
(an FMU, the CLI) can rename the field for its own users without parsing the
message.
"""

from __future__ import annotations

import math
import numbers
from typing import Any

from ..errors import InputError

__all__ = [
    "Problem",
    "is_finite_number",
    "number_problem",
    "require_finite",
    "require_positive",
    "require_input_speed",
    "RPM",
    "DEG",
]

DEG = math.pi / 180  # rad per degree
RPM = 2 * math.pi / 60  # rad/s per rpm


class Problem(str):
    """One broken rule: a readable sentence that names the fields it concerns.

    Parameters
    ----------
    field : str or None
        Dotted name of the field in the TOML schema that starts the sentence
        (e.g. ``"sun.mass"``), or None for a rule that ties several together.
    rule : str
        The rest of the sentence (e.g. ``"must be > 0, got -1.0"``); ``{0}``,
        ``{1}``, ... stand for the fields of ``mentions``.
    mentions : sequence of str
        Further fields the sentence names (schema names), e.g. the
        parameters that would remove a problem.
    """

    field: str | None
    rule: str
    mentions: tuple[str, ...]

    def __new__(cls, field: str | None, rule: str, mentions=()):
        mentions = tuple(mentions)
        text = rule.format(*mentions)
        problem = super().__new__(cls, f"{field} {text}" if field else text)
        problem.field, problem.rule, problem.mentions = field, rule, mentions
        return problem

    def renamed(self, names) -> str:
        """The sentence with every field named by ``names`` (a callable from schema name to another name)."""
        text = self.rule.format(*(names(m) for m in self.mentions))
        return f"{names(self.field)} {text}" if self.field else text


def is_finite_number(value: Any) -> bool:
    """True for a real, finite number that is not a bool."""
    if type(value) is float or type(value) is int:  # the per-step case: skip the slow ABC check
        return math.isfinite(value)
    return isinstance(value, numbers.Real) and not isinstance(value, bool) and math.isfinite(value)


def number_problem(name: str, value: Any, *, positive: bool = False, nonnegative: bool = False,
                   maximum: float | None = None) -> Problem | None:
    """The problem with ``value`` as the field ``name``, or None if it is fine."""
    if not is_finite_number(value):
        return Problem(name, f"must be a finite number, got {value!r}")
    if positive and not value > 0:
        return Problem(name, f"must be > 0, got {value!r}")
    if nonnegative and not value >= 0:
        return Problem(name, f"must be >= 0, got {value!r}")
    if maximum is not None and value > maximum:
        return Problem(name, f"must be <= {maximum:g}, got {value!r}")
    return None


def require_finite(name: str, value: Any) -> float:
    """``value`` as a float, or :class:`InputError` naming ``name`` if it is not a finite number."""
    problem = number_problem(name, value)
    if problem:
        raise InputError(problem)
    return float(value)


def require_positive(name: str, value: Any, unit: str = "") -> float:
    """``value`` as a float, or :class:`InputError` if it is not a finite number > 0 (in ``unit``)."""
    problem = number_problem(name, value, positive=True)
    if problem:
        raise InputError(f"{name} must be a finite number > 0{' ' + unit if unit else ''}, got {value!r}")
    return float(value)


def require_input_speed(value: Any) -> float:
    """A sun speed (rad/s) as a float, or :class:`InputError` unless it is finite and >= 0."""
    speed = require_finite("input_speed", value)
    if speed < 0:
        raise InputError(
            f"input_speed must be >= 0 rad/s (the mesh phasing assumes forward rotation), got {value!r}"
        )
    return speed
