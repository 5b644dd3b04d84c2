"""Timing helper shared by the benchmark scripts."""

from __future__ import annotations

import time

__all__ = ["best_of"]


def best_of(repeats: int, function) -> float:
    """Smallest wall time of ``repeats`` calls of ``function`` (s): the least disturbed one."""
    times = []
    for _ in range(repeats):
        start = time.perf_counter()
        function()
        times.append(time.perf_counter() - start)
    return min(times)
