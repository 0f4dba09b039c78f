"""Key-set figures: fitting 100 keys and evaluating 1000, against scipy's RBF interpolator."""

from __future__ import annotations

import math
import time

import numpy as np

from penpuppet.bench.timing import Figures, median_ms, median_us, time_each
from penpuppet.perform.keys import Key, KeySet, compile_key_set
from penpuppet.rig import Pose, Rig, load_rig


def _random_key_set(count: int, seed: int, interpolator: str = "rbf") -> tuple[Rig, KeySet]:
    """``count`` keys of random child poses on a large panel, as a heavy user might bind."""
    rig = load_rig("child")
    rng = np.random.default_rng(seed)
    side = math.ceil(math.sqrt(count))
    blocks = rng.permutation(side * side)[:count]
    ks = KeySet("bench", side, side, interpolator=interpolator)
    keys = []
    for b in blocks:
        values = rig.rest.values + rng.normal(0.0, 0.4, rig.rest.values.size)
        keys.append(Key((int(b % side), int(b // side)), Pose(values)))
    return rig, ks.__class__(ks.name, side, side, tuple(keys), interpolator)


def bench_keys(quick: bool = False) -> Figures:
    figures: Figures = {}
    _, ks100 = _random_key_set(100, seed=1)
    fits = time_each(compile_key_set, [(ks100,)] * (5 if quick else 30))
    figures["rbf_fit_100keys_ms"] = round(median_ms(fits), 3)
    _, ks1000 = _random_key_set(1000, seed=2)
    mapper = compile_key_set(ks1000)
    rng = np.random.default_rng(7)
    pts = rng.uniform(0.05, 0.95, size=(200 if quick else 2000, 2))
    evals = []
    for x, y in pts:
        t0 = time.perf_counter_ns()
        mapper(float(x), float(y))
        evals.append(time.perf_counter_ns() - t0)
    figures["rbf_eval_1000keys_us"] = round(median_us(evals), 2)
    try:  # optional (the bench extra), and slow to import
        from scipy.interpolate import RBFInterpolator
    except ImportError:
        figures["scipy_rbf_fit_100keys_ms"] = figures["scipy_rbf_eval_1000keys_us"] = None
        return figures

    # the peer fits the same features (root, then cos and sin of every angle)
    def features(ks: KeySet) -> tuple[np.ndarray, np.ndarray]:
        v = np.array([k.pose.values for k in ks.keys])
        return np.array([ks.centre(k.block) for k in ks.keys]), np.concatenate(
            (v[:, :2], np.cos(v[:, 2:]), np.sin(v[:, 2:])), axis=1
        )

    p100, f100 = features(ks100)
    fits = time_each(
        RBFInterpolator, [(p100, f100)] * (5 if quick else 30), kernel="linear", degree=1
    )
    figures["scipy_rbf_fit_100keys_ms"] = round(median_ms(fits), 3)
    p1000, f1000 = features(ks1000)
    peer = RBFInterpolator(p1000, f1000, kernel="linear", degree=1)
    evals = time_each(peer, [(np.array([[x, y]]),) for x, y in pts[: len(pts) // 4]])
    figures["scipy_rbf_eval_1000keys_us"] = round(median_us(evals), 2)
    # peer time over ours: above 1, penpuppet is the faster
    figures["rbf_fit_speedup_vs_scipy"] = round(
        figures["scipy_rbf_fit_100keys_ms"] / figures["rbf_fit_100keys_ms"], 2
    )
    figures["rbf_eval_speedup_vs_scipy"] = round(
        figures["scipy_rbf_eval_1000keys_us"] / figures["rbf_eval_1000keys_us"], 2
    )
    return figures
