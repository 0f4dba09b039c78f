"""The bundled characters: their joint names are part of the public interface."""

from __future__ import annotations

import math

from penpuppet.rig import joint_positions, load_rig, solve_ik


def test_child_is_the_papers_figure() -> None:
    rig = load_rig("child")
    assert rig.root == "neck"
    assert set(rig.effector_names) == {"hand_l", "hand_r", "foot_l", "foot_r"}
    assert "head" in rig.index
    for end in rig.effector_names:
        # two links per limb below the branch joint
        path = [rig.joint_names[j] for j in rig.path_to_root(rig.index[end])]
        assert len(path) == 4, path  # end, elbow/knee, shoulders/pelvis, neck
    # the two arms share a parent link attached to the root; the legs share another
    assert rig.joint_names[rig.parent[rig.index["elbow_l"]]] == "shoulders"
    assert rig.joint_names[rig.parent[rig.index["knee_r"]]] == "pelvis"


def test_dog_snake_and_shadow() -> None:
    dog = load_rig("dog")
    assert {"paw_fl", "paw_fr", "paw_hl", "paw_hr", "tail_tip"} <= set(dog.effector_names)
    snake = load_rig("snake")
    assert len(snake.links) >= 12
    assert snake.effector_names == ("tail",)
    shadow = load_rig("shadow")
    assert all(lim is not None for j, lim in enumerate(shadow.limits) if shadow.parent[j] >= 0)


def test_every_bundled_rig_can_be_posed() -> None:
    for name in ("child", "dog", "snake", "shadow"):
        rig = load_rig(name)
        rest = joint_positions(rig, rig.rest)
        for end in rig.effector_names:
            # a tenth of a link toward the root: reachable however the limb is drawn
            (x, y), (rx, ry) = rest[end], rest[rig.root]
            d = math.dist((x, y), (rx, ry))
            step = 0.1 * rig.mean_link_length / d
            goal = (x + (rx - x) * step, y + (ry - y) * step)
            result = solve_ik(rig, rig.rest, {end: goal})
            assert result.converged, (name, end)
            reached = joint_positions(rig, result.pose)[end]
            assert math.dist(reached, goal) < 1e-3 * rig.mean_link_length
