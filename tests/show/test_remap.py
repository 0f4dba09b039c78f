"""A show's keys, takes, masks and skins carried over to an edited rig (show/remap.py)."""

from __future__ import annotations

import numpy as np
import pytest

from penpuppet.perform.keys import Key, KeySet
from penpuppet.perform.layers import Layer
from penpuppet.perform.takes import ChannelSamples, ChannelTake, DirectTake, PenTake, Samples
from penpuppet.rig.model import Joint, Rig
from penpuppet.rig.pose import ANGLES, Pose
from penpuppet.show.model import Skin
from penpuppet.show.remap import remap_key_set, remap_layer, remap_pose, remap_skin

JOINTS = (Joint("hip", 0, 0), Joint("knee", 0, -5), Joint("foot", 0, -10), Joint("head", 0, 5))
OLD = Rig("figure", JOINTS, (("hip", "knee"), ("knee", "foot"), ("hip", "head")), "hip")


def posed(rig: Rig, **angles: float) -> Pose:
    values = rig.rest.values.copy()
    values[:ANGLES] = (3.0, 4.0)
    for name, a in angles.items():
        values[ANGLES + rig.index[name]] = a
    return Pose(values)


def samples(n: int = 3) -> Samples:
    return Samples.from_rows([(0.1 * i, 0.5, 0.5, 1.0, 1) for i in range(n)])


def test_a_pose_keeps_the_roots_place_and_each_angle_whose_joint_keeps_its_parent() -> None:
    # the head moves from the hip to the foot; a new joint "toe" comes in; the knee stays
    new = Rig(
        "figure",
        (*JOINTS, Joint("toe", 2, -10)),
        (("hip", "knee"), ("knee", "foot"), ("foot", "head"), ("foot", "toe")),
        "hip",
    )
    pose = posed(OLD, hip=0.3, knee=0.5, foot=-0.2, head=1.0)
    got = remap_pose(OLD, new, pose)
    assert got.values[:ANGLES] == pytest.approx((3.0, 4.0))
    at = {n: got.values[ANGLES + new.index[n]] for n in new.joint_names}
    assert at["hip"] == pytest.approx(0.3)  # the root's angle: both are roots
    assert (at["knee"], at["foot"]) == pytest.approx((0.5, -0.2))  # the same parents
    rest = {n: new.rest.values[ANGLES + new.index[n]] for n in ("head", "toe")}
    assert (at["head"], at["toe"]) == pytest.approx((rest["head"], rest["toe"]))


def test_a_key_set_keeps_its_blocks_with_each_pose_remapped() -> None:
    new = Rig("figure", JOINTS[:3], (("hip", "knee"), ("knee", "foot")), "hip")
    ks = KeySet("keys", 3, 1, keys=(Key((0, 0), posed(OLD, knee=0.5)), Key((2, 0), OLD.rest)))
    got = remap_key_set(OLD, new, ks)
    assert [k.block for k in got.keys] == [(0, 0), (2, 0)]
    assert got.keys[0].pose.values[ANGLES + new.index["knee"]] == pytest.approx(0.5)
    assert got.keys[0].pose.values.size == ANGLES + 3


def test_a_layer_loses_what_names_a_joint_the_rig_no_longer_has() -> None:
    new = Rig("figure", JOINTS[:3], (("hip", "knee"), ("knee", "foot")), "hip")
    values = np.array([[0.1, 0.2], [0.3, 0.4]])
    layer = Layer(
        "mixed",
        (
            PenTake("keys", 0.0, samples()),
            DirectTake("head", 0.0, samples()),  # gone
            DirectTake("foot", 1.0, samples()),
            ChannelTake(("knee", "head"), 0.0, ChannelSamples.of([0.0, 0.1], values)),
            ChannelTake(("head",), 0.0, ChannelSamples.of([0.0, 0.1], values[:, :1])),  # gone
        ),
        mask=frozenset({"root_x", "knee", "head"}),
        hold="last",
    )
    got = remap_layer(OLD, new, layer)
    pen, direct, cut = got.takes
    assert isinstance(pen, PenTake) and isinstance(direct, DirectTake) and direct.joint == "foot"
    assert isinstance(cut, ChannelTake) and cut.channels == ("knee",)
    assert cut.samples.values[:, 0] == pytest.approx([0.1, 0.3])
    assert got.mask == {"root_x", "knee"} and got.hold == "last" and got.name == "mixed"
    assert remap_layer(OLD, new, Layer("all")).mask is None


def test_a_skin_stays_on_its_bone_turns_with_a_reversed_one_or_goes() -> None:
    skin = Skin(("hip", "knee"), "thigh.png", (2.0, 0.5), 30.0, 0.1, 1)
    assert remap_skin(OLD, skin) is skin
    reversed_ = Rig("figure", JOINTS, OLD.links, "foot")  # the knee is now the hip's parent
    turned = remap_skin(reversed_, skin)
    assert turned is not None and turned.link == ("knee", "hip")
    assert turned.offset == pytest.approx((reversed_.lengths[reversed_.index["hip"]] - 2.0, -0.5))
    assert turned.rotation == pytest.approx(210.0) and turned.image == "thigh.png"
    unlinked = Rig("figure", JOINTS, (("hip", "head"), ("head", "knee"), ("knee", "foot")), "hip")
    assert remap_skin(unlinked, skin) is None
