"""``penpuppet bench``: speed figures, one flat JSON object, peers measured in the same run.

Each figure group is a function returning a dict of figures; ``--only PREFIX`` runs the groups
that make figures with that prefix. Figures are reported, never asserted: machines are noisy.
"""

from __future__ import annotations

import math
import random
import statistics
import time
from collections.abc import Callable, Iterable
from typing import Any

import numpy as np

from penpuppet.rig import Joint, Rig, load_rig, solve_ik
from penpuppet.rig.kinematics import joint_positions

Figures = dict[str, Any]


def chain_rig(links: int, length: float = 1.0) -> Rig:
    """A straight planar chain of ``links`` equal links from the origin along +x."""
    joints = tuple(Joint(f"j{i}", i * length, 0.0) for i in range(links + 1))
    pairs = tuple((f"j{i}", f"j{i + 1}") for i in range(links))
    return Rig(f"chain{links}", joints, pairs, "j0")


def reachable_goals(links: int, count: int, seed: int) -> list[tuple[float, float]]:
    """Points drawn uniformly from the disc the chain can reach (kept off its very rim)."""
    rng = random.Random(seed)
    goals = []
    for _ in range(count):
        r = 0.98 * links * math.sqrt(rng.random())
        a = rng.uniform(-math.pi, math.pi)
        goals.append((r * math.cos(a), r * math.sin(a)))
    return goals


def _median_us(samples_ns: list[int]) -> float:
    return statistics.median(samples_ns) / 1000.0


def _p99_us(samples_ns: list[int]) -> float:
    ordered = sorted(samples_ns)
    return ordered[min(len(ordered) - 1, math.ceil(0.99 * len(ordered)) - 1)] / 1000.0


def _time_chain(links: int, goals: list[tuple[float, float]], max_iterations: int) -> Figures:
    rig = chain_rig(links)
    tip = f"j{links}"
    times, iters, ok = [], [], 0
    for g in goals:
        t0 = time.perf_counter_ns()
        result = solve_ik(rig, rig.rest, {tip: g}, tolerance=1e-3, max_iterations=max_iterations)
        times.append(time.perf_counter_ns() - t0)
        iters.append(result.iterations)
        ok += result.converged
    return {
        "us": _median_us(times),
        "iterations": statistics.median(iters),
        "converged": ok / len(goals),
    }


def bench_ik(quick: bool = False) -> Figures:
    goals6 = reachable_goals(6, 50 if quick else 200, seed=6)
    chain6 = _time_chain(6, goals6, 500)
    figures: Figures = {
        "ik_chain6_us": round(chain6["us"], 2),
        "ik_chain6_iterations": chain6["iterations"],
        "ik_chain6_converged": chain6["converged"],
    }
    peer = _ikpy_chain_us(goals6[: 20 if quick else len(goals6)])
    figures["ikpy_chain6_us"] = None if peer is None else round(peer, 1)
    figures["ik_chain6_speedup"] = None if peer is None else round(peer / chain6["us"], 1)

    drag = _child_drag(100 if quick else 500)
    figures.update(drag)

    chain100 = _time_chain(100, reachable_goals(100, 10 if quick else 50, seed=100), 20000)
    figures["ik_chain100_us"] = round(chain100["us"], 1)
    figures["ik_chain100_iterations"] = chain100["iterations"]
    figures["ik_chain100_converged"] = chain100["converged"]
    return figures


def _ikpy_chain_us(goals: list[tuple[float, float]]) -> float | None:
    """ikpy on the same planar chain (its solver: scipy least squares), median microseconds."""
    try:
        from ikpy.chain import Chain
        from ikpy.link import OriginLink, URDFLink
    except ImportError:
        return None
    links: list[Any] = [OriginLink()]
    for i in range(6):
        links.append(
            URDFLink(
                name=f"j{i}",
                origin_translation=[1.0 if i else 0.0, 0.0, 0.0],
                origin_orientation=[0.0, 0.0, 0.0],
                rotation=[0.0, 0.0, 1.0],
            )
        )
    links.append(
        URDFLink(
            name="tip",
            origin_translation=[1.0, 0.0, 0.0],
            origin_orientation=[0.0, 0.0, 0.0],
            joint_type="fixed",
        )
    )
    mask = [False] + [True] * 6 + [False]
    import warnings

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        chain = Chain(links, active_links_mask=mask)
        start = np.zeros(len(links))
        times = []
        for gx, gy in goals:
            t0 = time.perf_counter_ns()
            chain.inverse_kinematics(target_position=[gx, gy, 0.0], initial_position=start)
            times.append(time.perf_counter_ns() - t0)
    return _median_us(times)


def pen_path(centre: tuple[float, float], radius: float, samples: int) -> list[tuple[float, float]]:
    """A figure-of-eight stroke around ``centre``, as a pen drags an effector."""
    cx, cy = centre
    out = []
    for i in range(samples):
        t = 2 * math.pi * i / samples
        out.append((cx + radius * math.sin(t), cy + 0.6 * radius * math.sin(2 * t)))
    return out


def _child_drag(samples: int) -> Figures:
    rig = load_rig("child")
    hand = joint_positions(rig, rig.rest)["hand_l"]
    path = pen_path((hand[0] - 6.0, hand[1] + 14.0), 18.0, samples)
    pose, times, iters = rig.rest, [], []
    for point in path:
        t0 = time.perf_counter_ns()
        result = solve_ik(rig, pose, {"hand_l": point})
        times.append(time.perf_counter_ns() - t0)
        pose = result.pose
        iters.append(result.iterations)
    return {
        "ik_child_drag_us": round(_median_us(times), 2),
        "ik_child_drag_p99_us": round(_p99_us(times), 2),
        "ik_child_drag_iterations": statistics.median(iters),
    }


def bench_cli(quick: bool = False) -> Figures:
    """Process start to exit for ``penpuppet --version`` (target 300 ms)."""
    import subprocess
    import sys

    times = []
    for _ in range(3 if quick else 10):
        t0 = time.perf_counter_ns()
        subprocess.run(
            [sys.executable, "-m", "penpuppet", "--version"], check=True, capture_output=True
        )
        times.append(time.perf_counter_ns() - t0)
    return {"cli_start_ms": round(statistics.median(times) / 1e6, 1)}


GROUPS: dict[str, tuple[tuple[str, ...], Callable[[bool], Figures]]] = {
    "ik": (("ik", "ikpy"), bench_ik),
    "cli": (("cli",), bench_cli),
}


def run_bench(only: Iterable[str] | None = None, quick: bool = False) -> Figures:
    prefixes = tuple(only or ())
    figures: Figures = {}
    for prefixes_of_group, fn in GROUPS.values():
        if prefixes and not any(
            p.startswith(q) or q.startswith(p) for p in prefixes_of_group for q in prefixes
        ):
            continue
        for key, value in fn(quick).items():
            if not prefixes or key.startswith(prefixes):
                figures[key] = value
    return figures
