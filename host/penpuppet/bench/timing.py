"""The bench's timing helpers: the loop that times a call, and the percentiles it reports."""

from __future__ import annotations

import math
import statistics
import time
from collections.abc import Callable, Iterable
from typing import Any

Figures = dict[str, Any]


def time_each(fn: Callable[..., object], calls: Iterable[tuple[Any, ...]], **kw: Any) -> list[int]:
    """Nanoseconds of ``fn(*args, **kw)`` for every ``args`` in ``calls``, one call at a time."""
    times = []
    for args in calls:
        t0 = time.perf_counter_ns()
        fn(*args, **kw)
        times.append(time.perf_counter_ns() - t0)
    return times


def median_us(samples_ns: list[int]) -> float:
    return statistics.median(samples_ns) / 1000.0


def median_ms(samples_ns: list[int]) -> float:
    return statistics.median(samples_ns) / 1e6


def p99_us(samples_ns: list[int]) -> float:
    ordered = sorted(samples_ns)
    return ordered[min(len(ordered) - 1, math.ceil(0.99 * len(ordered)) - 1)] / 1000.0
