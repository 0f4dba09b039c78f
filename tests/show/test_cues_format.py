"""Cues in the show file (version 3): round trips, version 2 files, every problem at its path."""

from __future__ import annotations

import copy
import json
from typing import Any

import pytest

from penpuppet.fileio import FormatError
from penpuppet.perform.cues import Blend, Cue
from penpuppet.show.codec import dumps_show, show_from_dict, show_to_dict
from penpuppet.show.files import load_show


def shadow() -> dict[str, Any]:
    return show_to_dict(load_show("shadow-play"))


def test_the_bundled_cues_round_trip_exactly_and_compile() -> None:
    show = load_show("shadow-play")
    assert [c.name for c in show.cues] == ["stand", "wave", "bow"]
    assert show.cues[1] == Cue(
        "wave",
        ("act",),
        span=(1.6, 3.9),
        policy="layer",
        mask=frozenset({"elbow_f", "hand_f"}),
        note=62,
    )
    again = show_from_dict(json.loads(dumps_show(show)))
    assert again.cues == show.cues and dumps_show(again) == dumps_show(show)
    deck = show.cue_deck()
    assert deck.idle == "stand" and set(deck.clips) == {"stand", "wave", "bow"}


def test_a_version_2_show_reads_as_one_without_cues_and_saves_as_version_3() -> None:
    data = shadow()
    del data["cues"]
    data["version"] = 2
    show = show_from_dict(data)
    assert show.cues == () and show_to_dict(show)["version"] == 3
    data["cues"] = shadow()["cues"]
    with pytest.raises(FormatError, match=r"\$\.cues: a version 2 show has no cues"):
        show_from_dict(data)


def test_defaults_fill_what_a_cue_leaves_out() -> None:
    data = shadow()
    data["cues"] = [{"name": "all"}, {"name": "take", "layers": ["act"], "take": 0}]
    show = show_from_dict(data)
    assert show.cues[0] == Cue("all") and show.cues[0].blend_in == Blend(0.5, "ease-in-out")
    assert show.cues[1].take == 0 and show.cue_deck().clips["take"].length == pytest.approx(6.4)


BAD = [
    ({"name": "x", "layers": ["nope"]}, r"\$\.cues\[0\]\.layers\[0\]: no layer named 'nope'"),
    ({"name": "x", "layers": []}, r"\$\.cues\[0\]\.layers: expected at least one layer"),
    ({"name": "x", "take": 0}, r"\$\.cues\[0\]\.take: a take is of one layer"),
    ({"name": "x", "layers": ["act"], "take": 3}, r"\$\.cues\[0\]\.take: layer 'act' has 1 takes"),
    ({"name": "x", "range": [2, 1]}, r"\$\.cues\[0\]\.range: expected from < to"),
    ({"name": "x", "range": [0, "a"]}, r"\$\.cues\[0\]\.range\[1\]: expected a number"),
    ({"name": "x", "policy": "shuffle"}, r"\$\.cues\[0\]\.policy: expected one of interrupt"),
    ({"name": "x", "mask": ["hand_f"]}, r"\$\.cues\[0\]\.mask: only a layer cue has a mask"),
    (
        {"name": "x", "policy": "layer", "mask": ["wing"]},
        r"\$\.cues\[0\]\.mask\[0\]: 'wing' is not a channel",
    ),
    ({"name": "x", "policy": "layer", "idle": True}, r"\$\.cues\[0\]\.idle: the idle cue is"),
    ({"name": "x", "blend_in": {"seconds": -1}}, r"\$\.cues\[0\]\.blend_in\.seconds: expected"),
    ({"name": "x", "blend_out": {"easing": "bounce"}}, r"\$\.cues\[0\]\.blend_out\.easing"),
    ({"name": "x", "loop": "yes"}, r"\$\.cues\[0\]\.loop: expected true or false"),
    ({"name": "x", "colour": 1}, r"\$\.cues\[0\]\.colour: unknown key"),
    ({"layers": ["act"]}, r"\$\.cues\[0\]\.name: "),
    ({"name": "x", "note": 128}, r"\$\.cues\[0\]\.note: expected a MIDI note from 0 to 127"),
    ({"name": "x", "note": True}, r"\$\.cues\[0\]\.note: expected a MIDI note"),
]


@pytest.mark.parametrize(("cue", "message"), BAD)
def test_every_problem_of_a_cue_is_said_at_its_path(cue: dict[str, Any], message: str) -> None:
    data = shadow()
    data["cues"] = [cue]
    with pytest.raises(FormatError, match=message):
        show_from_dict(data)


def test_two_idle_cues_and_two_of_one_name_are_refused() -> None:
    data = shadow()
    first = copy.deepcopy(data["cues"][0])
    data["cues"].append({**first, "name": "other"})
    data["cues"].append({**data["cues"][1], "idle": False, "note": 60})
    with pytest.raises(FormatError) as e:
        show_from_dict(data)
    text = str(e.value)
    assert "$.cues[3].idle: a character has one idle cue ($.cues[0] is)" in text
    assert "$.cues[4].name: duplicate cue name 'wave' (first at $.cues[1])" in text
    assert "$.cues[4].note: note 60 fires $.cues[0]" in text


def test_a_cue_over_layers_with_no_takes_needs_a_range() -> None:
    data = shadow()
    data["layers"].append({**data["layers"][0], "name": "empty", "takes": []})
    data["cues"] = [{"name": "x", "layers": ["empty"]}]
    with pytest.raises(FormatError, match=r"\$\.cues\[0\]: its clip plays nothing"):
        show_from_dict(data)
    data["cues"] = [{"name": "x", "layers": ["empty"], "range": [0, 1]}]
    assert show_from_dict(data).cue_deck().clips["x"].length == 1.0
