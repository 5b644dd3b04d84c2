"""What the drivetrain components share: their clock, parameter checks and per-step input checks.

Every component keeps the time of its state (s) and refuses, unchanged, a
step that starts elsewhere (a co-simulation master that skipped or repeated
a step) or an input that is not a finite number.
"""

from __future__ import annotations

import math

from ..config.checks import Problem, number_problem, require_finite, require_positive
from ..errors import ConfigError, InputError

__all__ = ["Component", "check_parameters"]

_TIME_TOLERANCE = 1e-9  # s per s of simulated time: how far a step's start may lie from the state's time


def check_parameters(rules) -> None:
    """Raise one :class:`ConfigError` listing every broken rule of ``rules``.

    Parameters
    ----------
    rules : iterable of (name, value, dict) or Problem
        Each parameter's name (as the FMU variable), value and keyword
        arguments of :func:`planetfmu.config.checks.number_problem`
        (``positive``, ``nonnegative``); a :class:`Problem` is a rule the
        caller checked itself.
    """
    problems = []
    for rule in rules:
        if isinstance(rule, Problem):
            problems.append(rule)
            continue
        name, value, kinds = rule
        problem = number_problem(name, value, **kinds)
        if problem:
            problems.append(problem)
    if problems:
        raise ConfigError(problems)


class Component:
    """A drivetrain component's clock: the time (s) its state belongs to."""

    NAME = "component"

    def __init__(self, start_time: float = 0.0):
        check_parameters([("start_time", start_time, {})])
        self._time = float(start_time)

    @property
    def time(self) -> float:
        """The time of the state (s)."""
        return self._time

    def _check_step(self, step_size, at) -> float:
        """``step_size`` (s) as a float, after checking it and that the step starts at ``at`` (s) if given."""
        h = require_positive("step size", step_size, "s")
        if at is not None:
            at = require_finite("current time", at)
            if abs(at - self._time) > _TIME_TOLERANCE * max(1.0, abs(self._time)):
                raise InputError(
                    f"{self.NAME}: a step must start at the state's time {self._time!r} s, got {at!r} s"
                )
        return h

    @staticmethod
    def _inputs(**values) -> list[float]:
        """The inputs' values as floats, or :class:`InputError` naming the first that is not finite."""
        return [require_finite(name, value) for name, value in values.items()]

    def _advance_clock(self, h: float) -> None:
        self._time = math.fsum((self._time, h))
