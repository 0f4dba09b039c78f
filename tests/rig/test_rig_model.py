"""Rigs: graph to tree, rest geometry, and every authoring mistake named with its place."""

from __future__ import annotations

import math

import pytest

from penpuppet.fileio import FormatError
from penpuppet.rig import Joint, Rig


def joints(**points: tuple[float, float]) -> tuple[Joint, ...]:
    return tuple(Joint(name, x, y) for name, (x, y) in points.items())


def problems_of(**kwargs: object) -> list[str]:
    with pytest.raises(FormatError) as err:
        Rig(**kwargs)  # type: ignore[arg-type]
    return [str(p) for p in err.value.problems]


Y = joints(a=(0, 0), b=(1, 0), c=(2, 0), d=(1, 1))
Y_LINKS = (("a", "b"), ("b", "c"), ("b", "d"))


def test_root_turns_the_graph_into_a_tree() -> None:
    rig = Rig("y", Y, Y_LINKS, "b")
    names = rig.joint_names
    assert names[rig.order[0]] == "b"
    assert {names[j]: names[p] for j, p in enumerate(rig.parent) if p >= 0} == {
        "a": "b",
        "c": "b",
        "d": "b",
    }
    assert rig.effector_names == ("a", "c", "d")  # the leaves


def test_rest_angles_follow_formula_1() -> None:
    # a chain bending 90 degrees left at b, then 90 degrees right at c
    rig = Rig(
        "z",
        joints(a=(0, 0), b=(2, 0), c=(2, 3), d=(4, 3)),
        (("a", "b"), ("b", "c"), ("c", "d")),
        "a",
    )
    deg = {n: math.degrees(a) for n, a in zip(rig.joint_names, rig.rest_angles, strict=True)}
    assert deg["b"] == pytest.approx(0.0)
    assert deg["c"] == pytest.approx(90.0)
    assert deg["d"] == pytest.approx(-90.0)
    assert rig.lengths[rig.index["c"]] == pytest.approx(3.0)


def test_another_root_gives_another_tree_of_the_same_drawing() -> None:
    rig = Rig("y", Y, Y_LINKS, "b").with_root("a")
    assert rig.root == "a"
    assert rig.joint_names[rig.parent[rig.index["b"]]] == "a"
    assert rig.effector_names == ("c", "d")


def test_a_cycle_is_named_by_its_joints() -> None:
    msgs = problems_of(
        name="loop",
        joints=joints(a=(0, 0), b=(1, 0), c=(1, 1), d=(3, 3)),
        links=(("a", "b"), ("b", "c"), ("c", "a"), ("c", "d")),
        root="a",
    )
    assert msgs == ["$.links[2]: closes a cycle: c - b - a - c"]


def test_disconnected_parts_are_listed() -> None:
    msgs = problems_of(
        name="two",
        joints=joints(a=(0, 0), b=(1, 0), c=(5, 0), d=(6, 0), e=(9, 9)),
        links=(("a", "b"), ("c", "d")),
        root="a",
    )
    assert msgs == ["$.links: the rig falls into 3 disconnected parts: {a, b}; {c, d}; {e}"]


def test_duplicates_zero_length_unknown_and_root_are_all_reported_together() -> None:
    msgs = problems_of(
        name="bad",
        joints=(*joints(a=(0, 0), b=(1, 0), c=(1, 0)), Joint("a", 3, 3)),
        links=(("a", "b"), ("b", "c"), ("a", "zz"), ("b", "a"), ("c", "c")),
        root="nope",
    )
    assert "$.joints[3].name: duplicate joint name 'a' (first at $.joints[0])" in msgs
    assert "$.links[1]: zero-length link: 'b' and 'c' are at the same point" in msgs
    assert "$.links[2]: unknown joint 'zz'" in msgs
    assert "$.links[3]: duplicate of $.links[0] (b - a)" in msgs
    assert "$.links[4]: links 'c' to itself" in msgs
    assert "$.root: the root 'nope' is not a joint" in msgs


def test_no_links_and_bad_effectors() -> None:
    assert problems_of(name="dot", joints=joints(a=(0, 0)), links=(), root="a") == [
        "$.links: a rig needs at least one link"
    ]
    msgs = problems_of(name="y", joints=Y, links=Y_LINKS, root="b", effectors=("a", "b", "q"))
    assert msgs == [
        "$.effectors[1]: the root cannot be an end effector",
        "$.effectors[2]: unknown joint 'q'",
    ]


def test_limits_must_hold_the_drawn_angle_and_not_sit_on_the_root() -> None:
    rig = Rig("y", Y, Y_LINKS, "b")
    with pytest.raises(FormatError, match=r"the drawn angle 90.0 deg lies outside \[0, 45\]"):
        rig.with_limits({"d": (0.0, 45.0)})
    with pytest.raises(FormatError, match="the root has no parent link"):
        rig.with_limits({"b": (-10.0, 10.0)})
    with pytest.raises(FormatError, match="min <= max"):
        rig.with_limits({"d": (100.0, 50.0)})
    with pytest.raises(FormatError, match=r"limits\.zz: not a joint"):
        rig.with_limits({"zz": (0.0, 1.0)})


def test_limits_accept_the_drawn_angle_a_turn_away() -> None:
    # d is drawn at 90 deg, which limits of [-300, -200] hold as -270
    rig = Rig("y", Y, Y_LINKS, "b").with_limits({"d": (-300.0, -200.0)})
    assert math.degrees(rig.rest_angles[rig.index["d"]]) == pytest.approx(-270.0)


def test_rest_pose_reproduces_the_drawing() -> None:
    from penpuppet.rig import joint_positions

    rig = Rig("y", Y, Y_LINKS, "d")
    for name, (x, y) in joint_positions(rig, rig.rest).items():
        j = rig.joints[rig.index[name]]
        assert (x, y) == pytest.approx((j.x, j.y), abs=1e-12)
