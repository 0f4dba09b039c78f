"""IK figures: chains of 6 and 100 links against ikpy, a pen dragging ``child``'s hand, and
the share of goals solved on ``shadow`` (joint limits) against scipy's bounded least squares."""

from __future__ import annotations

import math
import random
import statistics
import time
import warnings
from typing import Any

import numpy as np

from penpuppet.bench.timing import Figures, median_us, p99_us
from penpuppet.rig import load_rig, solve_ik
from penpuppet.rig.kinematics import joint_positions
from penpuppet.rig.reference import (
    chain_rig,
    pen_path,
    reference_residual,
    shadow_goals,
    singular_cases,
)


def reachable_goals(links: int, count: int, seed: int) -> list[tuple[float, float]]:
    """Points drawn uniformly from the disc the chain can reach (kept off its very rim)."""
    rng = random.Random(seed)
    goals = []
    for _ in range(count):
        r = 0.98 * links * math.sqrt(rng.random())
        a = rng.uniform(-math.pi, math.pi)
        goals.append((r * math.cos(a), r * math.sin(a)))
    return goals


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
        "us": median_us(times),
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
    figures.update(_ik_surety(40 if quick else 400))
    return figures


def _ik_surety(count: int) -> Figures:
    """``ik_limited_success``: the share of random reachable goals on ``shadow`` (joint
    limits) that the IK solves, and ``ik_reference_success`` the same share for scipy's
    bounded least squares from rest, in the same run (target: ours at least 0.995).
    ``ik_singular_converged``: the share of straight chains with the goal on their own line
    that converge (target 1)."""
    rig = load_rig("shadow")
    tol = 1e-3 * rig.mean_link_length
    ours = ref = 0
    times = []
    cases = shadow_goals(count, seed=14)
    for targets, pins in cases:
        t0 = time.perf_counter_ns()
        result = solve_ik(rig, rig.rest, targets, pinned=pins)
        times.append(time.perf_counter_ns() - t0)
        ours += result.converged
        ref += reference_residual(rig, targets, pins) < tol
    singular = [solve_ik(r, r.rest, g).converged for r, g in singular_cases()]
    return {
        "ik_limited_success": round(ours / len(cases), 4),
        "ik_reference_success": round(ref / len(cases), 4),
        "ik_limited_us": round(median_us(times), 1),
        "ik_limited_p99_us": round(p99_us(times), 1),
        "ik_singular_converged": round(sum(singular) / len(singular), 4),
    }


def _ikpy_chain_us(goals: list[tuple[float, float]]) -> float | None:
    """ikpy on the same planar chain (its solver: scipy least squares), median microseconds."""
    try:  # optional (the bench extra), and slow to import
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

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        chain = Chain(links, active_links_mask=mask)
        start = np.zeros(len(links))
        times = []
        for gx, gy in goals:
            t0 = time.perf_counter_ns()
            chain.inverse_kinematics(target_position=[gx, gy, 0.0], initial_position=start)
            times.append(time.perf_counter_ns() - t0)
    return median_us(times)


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
        "ik_child_drag_us": round(median_us(times), 2),
        "ik_child_drag_p99_us": round(p99_us(times), 2),
        "ik_child_drag_iterations": statistics.median(iters),
    }
