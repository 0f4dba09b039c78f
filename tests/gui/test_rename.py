"""Renaming a joint, without Qt: every place the document names it follows, bad names are
refused with the reason, and a rename while the drawing is broken is kept when it mends."""

from __future__ import annotations

from dataclasses import replace

import pytest

from conftest import ManualClock
from penpuppet.gui.session import Session
from penpuppet.perform.layers import Layer
from penpuppet.perform.takes import ChannelSamples, ChannelTake
from penpuppet.show.codec import dumps_show
from penpuppet.show.files import load_show


def walk_session() -> Session:
    return Session.of_show(load_show("walk"), ManualClock())


@pytest.mark.parametrize(
    ("old", "new", "reason"),
    [
        ("knee_l", "knee_r", "already"),
        ("knee_l", "", "not empty"),
        ("knee_l", " knee", "spaces at its ends"),
        ("knee_l", "a,b", "comma"),
        ("knee_l", "root_x", "root's channel"),
        ("nosuch", "x", "no joint"),
    ],
)
def test_a_bad_name_is_refused_with_the_reason(old, new, reason) -> None:
    s = walk_session()
    with pytest.raises(ValueError, match=reason):
        s.rename_joint(old, new)
    assert s.undo_stack == []


def test_a_rename_is_one_edit_that_keeps_the_show_playing_alike() -> None:
    s = walk_session()
    original = s.show
    samples = ChannelSamples.of([0.0, 1.0], [[0.1], [0.2]])
    captured = Layer("captured", (ChannelTake(("knee_l",), 0.0, samples),), frozenset({"knee_l"}))
    s.commit(replace(s.state, layers=(*s.state.layers, captured), pinned=frozenset({"foot_l"})))
    before = s.show
    s.rename_joint("knee_l", "knee left")
    s.rename_joint("foot_l", "foot left")
    assert s.layer("captured").takes[0].channels == ("knee left",)
    assert s.state.pinned == {"foot left"}
    for t in (0.5, 1.5, 3.0):
        assert s.show.composer.pose_at(t) == before.composer.pose_at(t)  # pen takes by position
    assert s.undo() and s.undo() and "knee_l" in s.rig.index
    assert s.undo() and dumps_show(s.show) == dumps_show(original)


def test_a_puppet_from_a_file_is_kept_in_the_show_once_a_joint_it_drives_is_renamed() -> None:
    s = walk_session()
    s.commit(replace(s.state, puppet_files={"pca9685": "walk-puppet.json"}))
    s.rename_joint("head", "skull")  # the file names the old joint: the show keeps the puppet
    assert "pca9685" not in s.state.puppet_files
    assert "skull" in [c.drive for c in s.state.puppet["pca9685"].channels]


def test_a_rename_while_the_drawing_is_broken_is_kept_when_it_mends() -> None:
    s = walk_session()
    mask = s.layer("limbs").mask
    s.remove_link(("neck", "pelvis"))  # two parts: no rig, the keys wait in the last one
    assert s.rig is None
    s.rename_joint("knee_l", "knee left")
    s.add_link("neck", "pelvis")
    assert s.rig is not None and "knee left" in s.layer("limbs").mask
    assert s.layer("limbs").mask == (mask - {"knee_l"}) | {"knee left"}
