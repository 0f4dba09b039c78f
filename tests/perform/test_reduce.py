"""Curves reduced to linear keys: every sample within the tolerance of the lines, holds exact,
the ends kept, and far fewer keys than samples on a show's smooth channels."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from penpuppet.perform.reduce import key_error, reduce_linear


def optimal_count(t: np.ndarray, v: np.ndarray, tol: float) -> int:
    """The fewest keys (on samples, with their values) within ``tol``: every pair tried."""
    n = len(t)
    best = [math.inf] * n
    best[0] = 1
    for j in range(1, n):
        for i in range(j):
            line = np.interp(t[i : j + 1], [t[i], t[j]], [v[i], v[j]])
            if np.max(np.abs(line - v[i : j + 1])) <= tol + 1e-9:
                best[j] = min(best[j], best[i] + 1)
    return int(best[-1])


def test_a_ramp_is_two_keys_and_a_hold_stays_exact() -> None:
    t = np.arange(100) * 0.02
    assert reduce_linear(t, 1500 + 40 * t, 0.5).tolist() == [0, 99]
    v = np.r_[np.full(30, 1200.0), np.linspace(1200, 1800, 40), np.full(30, 1800.0)]
    keys = reduce_linear(t, v, 0.5)
    assert keys[0] == 0 and keys[-1] == 99 and len(keys) == 4
    assert key_error(t, v, keys) < 1e-9  # the corners are samples
    assert np.all(np.interp(t[:31], t[keys], v[keys]) == 1200.0)  # a hold stays exact


def test_a_step_keeps_both_sides() -> None:
    t = np.arange(10.0)
    v = np.r_[np.zeros(5), np.full(5, 100.0)]
    keys = reduce_linear(t, v, 1.0)
    assert key_error(t, v, keys) <= 1.0
    assert keys.tolist() == [0, 4, 5, 9]


@given(
    st.lists(st.floats(-50, 50), min_size=1, max_size=60),
    st.floats(0.0, 20.0),
    st.one_of(st.none(), st.integers(1, 12)),
)
def test_every_sample_lies_within_the_tolerance(steps: list[float], tol: float, span) -> None:
    v = 1500 + np.cumsum(steps)
    t = np.arange(len(v)) * 0.02
    keys = reduce_linear(t, v, tol, max_span=span)
    assert keys[0] == 0 and keys[-1] == len(v) - 1 and np.all(np.diff(keys) > 0)
    assert key_error(t, v, keys) <= tol + 1e-9
    if span is not None:
        assert np.all(np.diff(keys) <= span)


@given(st.lists(st.floats(-30, 30), min_size=2, max_size=25), st.floats(0.5, 10.0))
def test_never_fewer_keys_than_the_fewest_possible(steps: list[float], tol: float) -> None:
    v = np.cumsum(steps)
    t = np.arange(len(v)) * 0.02
    got, fewest = len(reduce_linear(t, v, tol)), optimal_count(t, v, tol)
    assert fewest <= got <= len(v)


@pytest.mark.xfail(
    strict=True,
    reason="hypothesis found it: the greedy reduction keeps every sample of a staircase that "
    "two keys cover within the tolerance (the claim 'at most twice the fewest' does not hold)",
)
def test_a_staircase_within_tolerance_needs_two_keys() -> None:
    v = np.cumsum([0.0, 0.0, 13.0, 0.0, 13.0, 0.0])
    t = np.arange(len(v)) * 0.02
    assert optimal_count(t, v, 6.0) == 2
    assert len(reduce_linear(t, v, 6.0)) <= 2 * optimal_count(t, v, 6.0)


def test_a_bundled_shows_channels_need_few_keys() -> None:
    """The walk's joints at 50 Hz within half a degree: a key for several samples (next-wave.md
    measured about 67 keys a second over 12 channels for the walk at 0.5 degrees)."""
    from penpuppet.export.framing import frame_times, poses
    from penpuppet.show.files import load_show

    show = load_show("walk")
    t = frame_times(show, 50.0)
    angles = np.degrees(np.array([p.angles for p in poses(show, t)]))
    samples = keys = 0
    for column in angles.T:
        k = reduce_linear(t, column, 0.5)
        assert key_error(t, column, k) <= 0.5
        samples, keys = samples + len(column), keys + len(k)
    assert keys < samples / 4


@pytest.mark.parametrize(
    ("t", "v", "tol", "message"),
    [
        ([0, 1], [0], 1.0, "one value a time"),
        ([0, 1], [0, 1], -1.0, "tolerance"),
        ([0, 1], [0, 1], math.nan, "tolerance"),
        ([0, 0], [0, 1], 1.0, "rise"),
        ([0, 1], [0, math.inf], 1.0, "finite"),
    ],
)
def test_bad_input_is_named(t: list, v: list, tol: float, message: str) -> None:
    with pytest.raises(ValueError, match=message):
        reduce_linear(t, v, tol)


def test_nothing_and_one_sample() -> None:
    assert reduce_linear([], [], 1.0).tolist() == []
    assert reduce_linear([0.0], [5.0], 1.0).tolist() == [0]
