"""Forward kinematics and the posing operations the editor calls (paper section 1.2)."""

from __future__ import annotations

import math
from collections.abc import Iterable, Mapping
from dataclasses import dataclass

import numpy as np

from penpuppet.rig.ik import IKResult, solve_ik, solver_for
from penpuppet.rig.model import Rig, wrap_angle
from penpuppet.rig.pose import Pose

Point = tuple[float, float]


def forward(rig: Rig, pose: Pose) -> np.ndarray:
    """World positions of every joint, shape (n, 2), rows indexed like ``rig.joints``."""
    out = np.empty((len(rig.joints), 2))
    solver_for(rig).forward(pose.angles, pose.x, pose.y, out)
    return out


def joint_positions(rig: Rig, pose: Pose) -> dict[str, Point]:
    xy = forward(rig, pose)
    return {name: (float(x), float(y)) for name, (x, y) in zip(rig.joint_names, xy, strict=True)}


def translate(pose: Pose, x: float, y: float) -> Pose:
    """Drag the root: the character travels rigidly."""
    return pose.with_root(x, y)


def rotate_toward(rig: Rig, pose: Pose, joint: str, point: Point) -> Pose:
    """Forward kinematics drag: turn only the link into ``joint`` so that it points at ``point``.

    Every descendant keeps its relative angle and swings along. The angle moves the short way
    from where it was and stays inside the joint's limits.
    """
    j = rig.index[joint]
    p = rig.parent[j]
    if p < 0:
        raise ValueError(f"{joint!r} is the root: translate it instead")
    xy = forward(rig, pose)
    want = math.atan2(point[1] - xy[p, 1], point[0] - xy[p, 0])
    have = math.atan2(xy[j, 1] - xy[p, 1], xy[j, 0] - xy[p, 0])
    if math.hypot(point[0] - xy[p, 0], point[1] - xy[p, 1]) < 1e-12:
        return pose
    angle = float(pose.angles[j]) + wrap_angle(want - have)
    limits = rig.limits[j]
    if limits is not None:
        angle = min(max(angle, limits[0]), limits[1])
    return pose.with_angle(j, angle)


@dataclass(frozen=True)
class Drag:
    """What dragging a joint did: the new pose and which operation made it."""

    pose: Pose
    kind: str  # "translate", "fk" or "ik"
    ik: IKResult | None = None


def drag(
    rig: Rig,
    pose: Pose,
    joint: str,
    point: Point,
    *,
    pinned: Iterable[str] | None = None,
    extra_targets: Mapping[str, Point] | None = None,
) -> Drag:
    """The editor's drag: the root translates, an end effector solves IK with the other
    effectors pinned (or only ``pinned``), any other joint rotates its link by FK."""
    if joint not in rig.index:
        raise KeyError(f"unknown joint {joint!r}")
    if joint == rig.root:
        return Drag(translate(pose, *point), "translate")
    if rig.is_effector(joint):
        targets = {joint: point, **(extra_targets or {})}
        result = solve_ik(rig, pose, targets, pinned=pinned)
        return Drag(result.pose, "ik", result)
    return Drag(rotate_toward(rig, pose, joint, point), "fk")
