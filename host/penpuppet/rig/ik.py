"""Multi-constraint CCD inverse kinematics (paper section 1.2, formula 2).

Dragging an effector moves it toward its goal while every other effector stays pinned where it is
(unless released). The solver finds the chains the move affects from the root, adjusts each
affected sub-chain tip to base, and turns each shared parent link by the least-squares angle
``phi = atan2(sum P_j x Pbar_j, sum P_j . Pbar_j)`` over the effectors below it, repeating until
``sum |E_i - G_i|^2 < tolerance^2`` or the iteration cap. Pinned effectors that share no link with
a dragged one cannot move and are left alone. Joint limits hold at every step; an unreachable goal
gives the best reach; a straight chain whose goal lies on its own line is bent so it can reach.

What makes it sure, after CCD (all in C: ``ccd.c`` and its parts, bound by ``_ccd.c``):
- where CCD stops short, a projected least-squares polish with the limits as an active set: a
  joint resting on a limit is held there and the rest of the chain takes the rotation;
- where that too ends in a local minimum (an elbow that must swing through its range, a straight
  chain whose goal lies on its own line) and the goal is not beyond reach, up to 16 fresh starts
  (near the start pose, near the limits' ends, anywhere), the same for every solve;
- after a big move, the smallest change: least squares straight from the start is tried beside
  CCD's tip-first answer, and the kept one relaxes toward the start pose in the goals' null
  space, so a long chain bends evenly instead of folding at its tip.
An unreachable goal ends at the nearest point found (as near as scipy's bounded least squares
gets, in the tests), with ``converged`` false.

Two refinements keep CCD from crawling:
- each iteration adjusts one segment (a run of joints with the same effectors below) until its
  effectors reach or stop gaining, as the paper's steps 2-3 say ("until E2 reaches G2"), before
  the shared parent link turns;
- where a whole iteration still keeps more than half the error (sub-chains trading error through
  a shared link, a chain near full reach), one damped least-squares step on all the affected
  joints follows, kept only if it lowers the error. On the bench's 100-link chain this cuts the
  time to about a third.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Mapping
from dataclasses import dataclass

import numpy as np

from penpuppet.rig._ccd import Solver
from penpuppet.rig.model import Rig
from penpuppet.rig.pose import ANGLES, Pose

DEFAULT_MAX_ITERATIONS = 500
# The default tolerance, as a fraction of the rig's mean link length.
DEFAULT_TOLERANCE = 1e-3


@dataclass(frozen=True)
class IKResult:
    pose: Pose
    residual: float  # sqrt(sum |E_i - G_i|^2) over the targets and the pins, rig units
    iterations: int
    converged: bool


def solver_for(rig: Rig) -> Solver:
    """The compiled solver for a rig, made once and kept with it."""
    solver = rig.__dict__.get("_solver")
    if solver is None:
        n = len(rig.joints)
        lo, hi, limited = np.zeros(n), np.zeros(n), np.zeros(n, dtype=np.uint8)
        for j, lim in enumerate(rig.limits):
            if lim is not None:
                lo[j], hi[j], limited[j] = lim[0], lim[1], 1
        solver = Solver(
            np.array(rig.parent, dtype=np.intc),
            np.array(rig.order, dtype=np.intc),
            np.array(rig.lengths, dtype=np.float64),
            lo,
            hi,
            limited,
        )
        rig.__dict__["_solver"] = solver
    return solver


def solve_ik(
    rig: Rig,
    pose: Pose,
    targets: Mapping[str, tuple[float, float]],
    *,
    pinned: Iterable[str] | None = None,
    tolerance: float | None = None,
    max_iterations: int = DEFAULT_MAX_ITERATIONS,
) -> IKResult:
    """Move the ``targets`` joints to their goal points, warm-started from ``pose``.

    ``pinned`` names the effectors held where they are in ``pose``; by default every effector
    without a target. Raises ValueError for unknown joints, the root as a target, or a goal that
    is not a finite point.
    """
    if not targets:
        raise ValueError("no IK target given")
    for name, (gx, gy) in targets.items():
        if name not in rig.index:
            raise ValueError(f"unknown joint {name!r} in the IK targets")
        if name == rig.root:
            raise ValueError(f"{name!r} is the root: it translates, it is not an IK target")
        if not (math.isfinite(gx) and math.isfinite(gy)):
            raise ValueError(f"the goal of {name!r} is not a finite point")
    if pinned is None:
        pins = [e for e in rig.effector_names if e not in targets]
    else:
        pins = []
        for name in pinned:
            if name not in rig.index:
                raise ValueError(f"unknown joint {name!r} to pin")
            if name != rig.root and name not in targets and name not in pins:
                pins.append(name)
    if not pose.is_finite():
        raise ValueError("the starting pose has a non-finite value")
    solver = solver_for(rig)
    names = [*targets, *pins]
    effectors = np.array([rig.index[n] for n in names], dtype=np.intc)
    goals = np.empty(2 * len(names))
    goals[: 2 * len(targets)] = np.asarray(list(targets.values()), dtype=np.float64).ravel()
    if pins:
        here = np.empty((len(rig.joints), 2))
        solver.forward(pose.angles, pose.x, pose.y, here)
        goals[2 * len(targets) :] = here[effectors[len(targets) :]].ravel()
    moved = np.zeros(len(names), dtype=np.uint8)
    moved[: len(targets)] = 1
    tol = DEFAULT_TOLERANCE * rig.mean_link_length if tolerance is None else tolerance
    values = pose.values.copy()
    angles = values[ANGLES:]
    iterations, error = solver.solve(
        angles, pose.x, pose.y, effectors, goals, moved, float(tol), int(max_iterations)
    )
    return IKResult(Pose(values), math.sqrt(error), iterations, error < tol * tol)
