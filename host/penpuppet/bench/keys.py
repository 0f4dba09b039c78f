"""Key-set figures: fitting 100 keys and evaluating 1000, against scipy's RBF interpolator.

Every fit is of a fresh key set: new poses on a new choice of blocks (100 of a 12 x 12 panel),
so no fit reuses the factor of another's points. Ours and scipy's fit each set in turn, on the
same points and features, and both are evaluated at points inside the keys' hull (midpoints of
two keys) to report how far apart they are.
"""

from __future__ import annotations

import math
import time

import numpy as np

from penpuppet.bench.timing import Figures, median_ms, median_us
from penpuppet.perform.keys import Key, KeySet, Mapper, compile_key_set
from penpuppet.rig import Pose, Rig, load_rig


def _random_key_set(
    count: int, seed: int, interpolator: str = "rbf", spare: int = 0
) -> tuple[Rig, KeySet]:
    """``count`` keys of random child poses on a large panel, as a heavy user might bind; with
    ``spare`` more rows and columns than the keys need, each seed picks its own blocks."""
    rig = load_rig("child")
    rng = np.random.default_rng(seed)
    side = math.ceil(math.sqrt(count)) + spare
    blocks = rng.permutation(side * side)[:count]
    keys = []
    for b in blocks:
        values = rig.rest.values + rng.normal(0.0, 0.4, rig.rest.values.size)
        keys.append(Key((int(b % side), int(b // side)), Pose(values)))
    return rig, KeySet("bench", side, side, tuple(keys), interpolator)


def _peer_inputs(ks: KeySet) -> tuple[np.ndarray, np.ndarray]:
    """What scipy fits: the blocks' centres, and the features ours fits (the root, then the
    cosine and sine of every angle)."""
    v = np.array([k.pose.values for k in ks.keys])
    points = np.array([ks.centre(k.block) for k in ks.keys])
    return points, np.concatenate((v[:, :2], np.cos(v[:, 2:]), np.sin(v[:, 2:])), axis=1)


def _difference(ours: Mapper, peer: object, ks: KeySet, rng: np.random.Generator) -> float:
    """The largest difference between the two fits' channels at 20 points inside the hull."""
    points, _ = _peer_inputs(ks)
    pairs = rng.integers(0, len(points), size=(20, 2))
    at = (points[pairs[:, 0]] + points[pairs[:, 1]]) / 2
    theirs = peer(at)  # type: ignore[operator]  # an RBFInterpolator
    na = (theirs.shape[1] - 2) // 2
    worst = 0.0
    for p, f in zip(at, theirs, strict=True):
        mine = ours(float(p[0]), float(p[1]))
        angles = np.arctan2(f[2 + na :], f[2 : 2 + na])
        turn = np.remainder(mine[2:] - angles + np.pi, 2 * np.pi) - np.pi
        worst = max(worst, float(np.abs(mine[:2] - f[:2]).max()), float(np.abs(turn).max()))
    return worst


def bench_keys(quick: bool = False) -> Figures:
    figures: Figures = {}
    try:  # optional (the bench extra), and slow to import
        from scipy.interpolate import RBFInterpolator
    except ImportError:
        RBFInterpolator = None  # the class, when there
    fresh = [_random_key_set(100, seed=100 + i, spare=2)[1] for i in range(5 if quick else 40)]
    ours, theirs = [], []
    rng = np.random.default_rng(11)
    worst = 0.0
    for ks in fresh:  # in turns, so that a busy spell on the machine falls on both
        peer_points, peer_features = _peer_inputs(ks)
        t0 = time.perf_counter_ns()
        mapper = compile_key_set(ks)
        ours.append(time.perf_counter_ns() - t0)
        if RBFInterpolator is not None:
            t0 = time.perf_counter_ns()
            peer = RBFInterpolator(peer_points, peer_features, kernel="linear", degree=1)
            theirs.append(time.perf_counter_ns() - t0)
            worst = max(worst, _difference(mapper, peer, ks, rng))
    figures["rbf_fit_100keys_ms"] = round(median_ms(ours), 4)
    _, ks1000 = _random_key_set(1000, seed=2)
    mapper = compile_key_set(ks1000)
    pts = rng.uniform(0.05, 0.95, size=(200 if quick else 2000, 2))
    evals = []
    for x, y in pts:
        t0 = time.perf_counter_ns()
        mapper(float(x), float(y))
        evals.append(time.perf_counter_ns() - t0)
    figures["rbf_eval_1000keys_us"] = round(median_us(evals), 2)
    if RBFInterpolator is None:
        figures["scipy_rbf_fit_100keys_ms"] = figures["scipy_rbf_eval_1000keys_us"] = None
        return figures
    figures["scipy_rbf_fit_100keys_ms"] = round(median_ms(theirs), 4)
    p1000, f1000 = _peer_inputs(ks1000)
    peer = RBFInterpolator(p1000, f1000, kernel="linear", degree=1)
    evals = []
    for x, y in pts[: len(pts) // 4]:
        at = np.array([[x, y]])
        t0 = time.perf_counter_ns()
        peer(at)
        evals.append(time.perf_counter_ns() - t0)
    figures["scipy_rbf_eval_1000keys_us"] = round(median_us(evals), 2)
    # peer time over ours: above 1, penpuppet is the faster
    figures["rbf_fit_speedup_vs_scipy"] = round(
        figures["scipy_rbf_fit_100keys_ms"] / figures["rbf_fit_100keys_ms"], 2
    )
    figures["rbf_eval_speedup_vs_scipy"] = round(
        figures["scipy_rbf_eval_1000keys_us"] / figures["rbf_eval_1000keys_us"], 2
    )
    # the two fits' largest difference in any channel (radians, or the root's units) inside
    # the hulls of the fresh key sets
    figures["rbf_fit_max_diff_vs_scipy"] = float(f"{worst:.2g}")
    return figures
