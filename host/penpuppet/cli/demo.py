"""The headless demo: pose the bundled child by IK and draw it."""

from __future__ import annotations

import os
from dataclasses import dataclass

from penpuppet.render import render_pose, save_png
from penpuppet.rig import load_rig, solve_ik
from penpuppet.rig.kinematics import joint_positions
from penpuppet.rig.pose import Pose

# A wave and a step, as goals relative to where each effector rests.
GOALS = {"hand_r": (30.0, 72.0), "foot_l": (-22.0, 22.0)}


@dataclass(frozen=True)
class DemoResult:
    path: str
    pose: Pose
    residual: float
    iterations: int


def run_demo(path: str | os.PathLike[str], size: tuple[int, int] = (640, 640)) -> DemoResult:
    rig = load_rig("child")
    rest = joint_positions(rig, rig.rest)
    targets = {n: (rest[n][0] + dx, rest[n][1] + dy) for n, (dx, dy) in GOALS.items()}
    result = solve_ik(rig, rig.rest, targets)
    pinned = [e for e in rig.effector_names if e not in targets]
    img = render_pose(rig, result.pose, size, targets=targets, pinned=pinned)
    save_png(img, path)
    return DemoResult(os.fspath(path), result.pose, result.residual, result.iterations)
