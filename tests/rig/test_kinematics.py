"""FK and the editor's drags: one angle moves its descendants rigidly and nothing else."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from conftest import random_rigs, reference_positions
from penpuppet.rig import Pose, drag, forward, joint_positions, load_rig, rotate_toward


def random_pose(data: st.DataObject, n: int) -> Pose:
    angles = data.draw(st.lists(st.floats(-math.pi, math.pi), min_size=n, max_size=n))
    x, y = data.draw(st.floats(-50, 50)), data.draw(st.floats(-50, 50))
    return Pose.from_parts(x, y, angles)


@given(random_rigs(), st.data())
def test_compiled_fk_matches_the_definition(rig, data) -> None:
    pose = random_pose(data, len(rig.joints))
    ours = joint_positions(rig, pose)
    ref = reference_positions(rig, pose)
    for name in rig.joint_names:
        assert ours[name] == pytest.approx(ref[name], abs=1e-9)


@given(random_rigs(), st.data())
def test_one_angle_turns_its_subtree_rigidly_and_leaves_the_rest(rig, data) -> None:
    pose = random_pose(data, len(rig.joints))
    j = data.draw(st.sampled_from([i for i in range(len(rig.joints)) if rig.parent[i] >= 0]))
    delta = data.draw(st.floats(-3.0, 3.0))
    before = forward(rig, pose)
    after = forward(rig, pose.with_angle(j, pose.angles[j] + delta))
    moved = set(rig.descendants(j))
    pivot = before[rig.parent[j]]
    c, s = math.cos(delta), math.sin(delta)
    for k in range(len(rig.joints)):
        if k in moved:
            dx, dy = before[k] - pivot
            expected = pivot + np.array([c * dx - s * dy, s * dx + c * dy])
            assert after[k] == pytest.approx(expected, abs=1e-9)
        else:
            assert np.array_equal(after[k], before[k])


def test_dragging_a_middle_joint_changes_only_its_own_angle() -> None:
    rig = load_rig("child")
    pose = rig.rest
    elbow = joint_positions(rig, pose)["elbow_l"]
    result = drag(rig, pose, "elbow_l", (elbow[0] - 20, elbow[1] + 10))
    assert result.kind == "fk"
    changed = np.nonzero(result.pose.values != pose.values)[0]
    assert changed.tolist() == [2 + rig.index["elbow_l"]]
    # the elbow now points at the pen, seen from the shoulders
    xy = joint_positions(rig, result.pose)
    sx, sy = xy["shoulders"]
    ex, ey = xy["elbow_l"]
    assert math.atan2(ey - sy, ex - sx) == pytest.approx(
        math.atan2(elbow[1] + 10 - sy, elbow[0] - 20 - sx)
    )
    # and the forearm kept its bend
    assert result.pose.angles[rig.index["hand_l"]] == pose.angles[rig.index["hand_l"]]


def test_dragging_the_root_translates_the_character() -> None:
    rig = load_rig("dog")
    result = drag(rig, rig.rest, "withers", (10.0, -4.0))
    assert result.kind == "translate"
    before, after = forward(rig, rig.rest), forward(rig, result.pose)
    assert after - before == pytest.approx(np.tile([10.0, -4.0], (len(rig.joints), 1)))


def test_dragging_an_effector_solves_ik_with_the_others_pinned() -> None:
    rig = load_rig("child")
    rest = joint_positions(rig, rig.rest)
    goal = (rest["hand_r"][0] + 15, rest["hand_r"][1] + 30)
    result = drag(rig, rig.rest, "hand_r", goal)
    assert result.kind == "ik" and result.ik is not None and result.ik.converged
    after = joint_positions(rig, result.pose)
    assert math.dist(after["hand_r"], goal) < 0.05
    for pinned in ("hand_l", "foot_l", "foot_r"):
        assert math.dist(after[pinned], rest[pinned]) < 0.05


def test_fk_drag_respects_limits_and_goes_the_short_way() -> None:
    rig = load_rig("shadow")
    j = rig.index["head"]
    lo, hi = rig.limits[j]
    body = joint_positions(rig, rig.rest)["body"]
    # point the head straight down: far outside its nod range
    pose = rotate_toward(rig, rig.rest, "head", (body[0], body[1] - 10))
    assert lo <= pose.angles[j] <= hi
    assert pose.angles[j] in (lo, hi)
    # a point just past the +x axis seen from the pivot: the angle changes by a small amount
    snake = load_rig("snake")
    k = snake.index["seg_01"]
    xy = joint_positions(snake, snake.rest)
    hx, hy = xy["head"]
    turned = rotate_toward(snake, snake.rest, "seg_01", (hx - 5, hy - 0.01))
    assert abs(turned.angles[k] - snake.rest.angles[k]) < math.pi
