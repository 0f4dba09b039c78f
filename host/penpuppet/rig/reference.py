"""What the IK is measured against: straight chains, goal sets on ``shadow``, a pen's stroke,
and scipy's bounded least squares as the reference solver. ``penpuppet bench`` reports these
figures and the tests assert them, so both take them from here."""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from penpuppet.rig.files import load_rig
from penpuppet.rig.kinematics import joint_positions
from penpuppet.rig.model import Joint, Rig
from penpuppet.rig.pose import Pose


def chain_rig(links: int, length: float = 1.0) -> Rig:
    """A straight planar chain of ``links`` equal links from the origin along +x."""
    joints = tuple(Joint(f"j{i}", i * length, 0.0) for i in range(links + 1))
    pairs = tuple((f"j{i}", f"j{i + 1}") for i in range(links))
    return Rig(f"chain{links}", joints, pairs, "j0")


def shadow_goals(count: int, seed: int) -> list[tuple[dict[str, tuple[float, float]], list[str]]]:
    """Random reachable goals on ``shadow`` (the rig with joint limits): each is the targets
    and the pins of one solve from rest. Half move one effector with only its own joints
    randomised within their limits (the others pinned, so the goal stays reachable); half
    move every effector of a random pose within the limits."""
    rig = load_rig("shadow")
    rng = np.random.default_rng(seed)
    rest = rig.rest
    out = []
    for k in range(count):
        angles = rest.angles.copy()
        if k % 2 == 0:
            effector = rig.effector_names[int(rng.integers(len(rig.effector_names)))]
            chain = []
            j = rig.index[effector]
            while j != rig.index[rig.root] and len(rig.children[rig.parent[j]]) == 1:
                chain.append(j)
                j = rig.parent[j]
            chain.append(j)
            names = [effector]
        else:
            chain = [j for j in range(len(rig.joints)) if j != rig.index[rig.root]]
            names = list(rig.effector_names)
        for j in chain:
            lim = rig.limits[j]
            if lim is not None:  # radians, as the rig keeps them
                angles[j] = rng.uniform(lim[0], lim[1])
        pose = Pose.from_parts(rest.x, rest.y, angles)
        at = joint_positions(rig, pose)
        targets = {n: at[n] for n in names}
        out.append((targets, [e for e in rig.effector_names if e not in targets]))
    return out


@dataclass(frozen=True)
class Problem:
    """A solve as scipy's least squares takes it: the residuals and their exact Jacobian over
    the free joints' angles, the start (rest, in the limits) and the limits."""

    residuals: Callable[[np.ndarray], np.ndarray]
    jacobian: Callable[[np.ndarray], np.ndarray]
    x0: np.ndarray
    lo: list[float]
    hi: list[float]


def reference_problem(
    rig: Rig, targets: dict[str, tuple[float, float]], pins: list[str]
) -> Problem:
    """The goals (``targets``, and ``pins`` held where rest has them) as least squares."""
    rest = rig.rest
    here = joint_positions(rig, rest)
    goals = {**targets, **{p: here[p] for p in pins}}
    free = [j for j in range(len(rig.joints)) if j != rig.index[rig.root]]
    limits = [rig.limits[j] for j in free]  # radians
    lo = [lim[0] if lim else -np.inf for lim in limits]
    hi = [lim[1] if lim else np.inf for lim in limits]
    names = list(goals)
    below = _subtrees(rig)

    def positions(x: np.ndarray) -> dict[str, tuple[float, float]]:
        angles = rest.angles.copy()
        angles[free] = x
        return joint_positions(rig, Pose.from_parts(rest.x, rest.y, angles))

    def residuals(x: np.ndarray) -> np.ndarray:
        at = positions(x)
        return np.array([v for n in names for v in np.subtract(at[n], goals[n])])

    def jacobian(x: np.ndarray) -> np.ndarray:
        """Exact: a joint's angle turns it and everything below it about its parent, so a
        point there moves at right angles to the line from the parent."""
        at = positions(x)
        jac = np.zeros((2 * len(names), len(free)))
        for c, j in enumerate(free):
            px, py = at[rig.joint_names[rig.parent[j]]]
            for r, n in enumerate(names):
                if rig.index[n] in below[j]:
                    nx, ny = at[n]
                    jac[2 * r, c], jac[2 * r + 1, c] = -(ny - py), nx - px
        return jac

    return Problem(residuals, jacobian, np.clip(rest.angles[free], lo, hi), lo, hi)


def reference_residual(rig: Rig, targets: dict[str, tuple[float, float]], pins: list[str]) -> float:
    """The residual scipy's bounded least squares (trust region reflective) reaches from
    rest: the reference the IK's success is measured against."""
    from scipy.optimize import least_squares  # optional (the bench extra), and slow to import

    p = reference_problem(rig, targets, pins)
    fit = least_squares(
        p.residuals,
        p.x0,
        jac=p.jacobian,
        bounds=(p.lo, p.hi),
        xtol=1e-12,
        ftol=1e-12,
        gtol=1e-12,
    )
    return float(np.sqrt(np.sum(fit.fun**2)))


def _subtrees(rig: Rig) -> list[set[int]]:
    """Each joint and every joint below it."""
    below: list[set[int]] = [{j} for j in range(len(rig.joints))]
    for j in range(len(rig.joints)):
        k = rig.parent[j]
        while k >= 0:
            below[k].add(j)
            k = rig.parent[k]
    return below


def singular_cases() -> list[tuple[Rig, dict[str, tuple[float, float]]]]:
    """Straight chains with the goal on their own line (nearer the base than the tip), where
    every CCD step and the Jacobian's component along the line are zero."""
    cases = []
    for n in (2, 3, 5, 8):
        rig = chain_rig(n)
        tip = f"j{n}"
        for frac in (0.3, 0.6, 0.98):
            cases.append((rig, {tip: (frac * n, 0.0)}))
    return cases


def pen_path(centre: tuple[float, float], radius: float, samples: int) -> list[tuple[float, float]]:
    """A figure-of-eight stroke around ``centre``, as a pen drags an effector."""
    cx, cy = centre
    out = []
    for i in range(samples):
        t = 2 * math.pi * i / samples
        out.append((cx + radius * math.sin(t), cy + 0.6 * radius * math.sin(2 * t)))
    return out
