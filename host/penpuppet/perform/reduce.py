"""Sampled curves reduced to linear keys within a stated error.

A curve sampled at times ``t`` (a channel of a show, one value a tick) becomes the fewest keys
this greedy pass finds such that the straight lines between consecutive keys pass within
``tolerance`` of every sample: the error is the largest distance, in the curve's own units,
between a sample and the line drawn through it. Keys sit on samples and keep the samples'
values, so a hold stays exact and the curve's first and last values are kept.

The pass walks from each key as far as a line can reach: it keeps the cone of slopes that pass
within ``tolerance`` of every sample so far and takes the furthest sample whose own slope lies
inside it (O(n) per key, no backtracking). ``max_span`` bounds the samples between two keys, for
formats that store the gap in a byte.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np


def reduce_linear(
    t: np.ndarray | Sequence[float],
    v: np.ndarray | Sequence[float],
    tolerance: float,
    max_span: int | None = None,
) -> np.ndarray:
    """The indices of the samples kept as keys (the first and the last always), in order."""
    times = np.asarray(t, dtype=np.float64)
    values = np.asarray(v, dtype=np.float64)
    if times.ndim != 1 or times.shape != values.shape:
        raise ValueError("times and values: one value a time")
    if not math.isfinite(tolerance) or tolerance < 0:
        raise ValueError(f"tolerance {tolerance}: a finite number at least 0")
    if max_span is not None and max_span < 1:
        raise ValueError(f"max_span {max_span}: at least 1")
    n = len(times)
    if n == 0:
        return np.zeros(0, dtype=np.intp)
    if not (np.all(np.isfinite(times)) and np.all(np.isfinite(values))):
        raise ValueError("times and values must be finite")
    if n > 1 and not np.all(np.diff(times) > 0):
        raise ValueError("times must rise")
    ts, vs = times.tolist(), values.tolist()  # floats: the loop is scalar work
    span = n if max_span is None else max_span
    keys = [0]
    i = 0
    while i < n - 1:
        t0, v0 = ts[i], vs[i]
        lo, hi = -math.inf, math.inf
        best = i + 1
        for j in range(i + 1, min(n, i + span + 1)):
            dt = ts[j] - t0
            slope = (vs[j] - v0) / dt
            if slope < lo or slope > hi:
                break  # a line to here misses a sample between
            best = j
            lo = max(lo, (vs[j] - tolerance - v0) / dt)
            hi = min(hi, (vs[j] + tolerance - v0) / dt)
        keys.append(best)
        i = best
    return np.array(keys, dtype=np.intp)


def key_error(
    t: np.ndarray | Sequence[float], v: np.ndarray | Sequence[float], keys: np.ndarray
) -> float:
    """The largest distance between a sample and the lines through the keys (``keys``: indices
    of samples, or any rising indices that include the first and the last)."""
    times = np.asarray(t, dtype=np.float64)
    values = np.asarray(v, dtype=np.float64)
    if len(times) == 0:
        return 0.0
    drawn = np.interp(times, times[keys], values[keys])
    return float(np.max(np.abs(drawn - values)))
