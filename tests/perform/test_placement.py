"""Where a new take goes (perform/placement.py), and that the app, live and capture all ask it."""

from __future__ import annotations

import math
from dataclasses import replace
from pathlib import Path

import pytest

from conftest import ManualClock
from penpuppet.cli import main
from penpuppet.gui.session import Session
from penpuppet.pen.trace import read_trace
from penpuppet.perform.keys import Key, KeySet
from penpuppet.perform.layers import Layer, channels
from penpuppet.perform.placement import Placement, natural_mask, place, take_kind
from penpuppet.perform.takes import ChannelSamples, ChannelTake, DirectTake, PenTake, Samples
from penpuppet.rig.model import Joint, Rig
from penpuppet.rig.pose import ANGLES, Pose
from penpuppet.show.files import load_show, save_show
from penpuppet.show.model import Show

# hip (root) - knee - foot, and hip - head
RIG = Rig(
    "figure",
    (Joint("hip", 0, 0), Joint("knee", 0, -5), Joint("foot", 0, -10), Joint("head", 0, 5)),
    (("hip", "knee"), ("knee", "foot"), ("hip", "head")),
    "hip",
)


def posed(**angles: float) -> Pose:
    values = RIG.rest.values.copy()
    for name, a in angles.items():
        values[ANGLES + RIG.index[name]] = a
    return Pose(values)


# two keys that differ in the knee and the foot only
SWING = KeySet("swing", 2, 1, (Key((0, 0), posed(knee=0.5, foot=0.2)), Key((1, 0), RIG.rest)))
ONE_KEY = KeySet("still", 2, 1, (Key((0, 0), posed(knee=0.5)),))


def samples() -> Samples:
    return Samples.from_rows([(0.1 * i, 0.5, 0.5, 1.0, 1) for i in range(3)])


PEN = Layer("limbs", (PenTake("swing", 0.0, samples()),), frozenset({"knee"}))
TRAVEL = Layer("travel", (DirectTake("hip", 0.0, samples()),), frozenset({"root_x", "root_y"}))


def test_a_pen_take_in_an_empty_layer_gets_the_channels_its_keys_differ_in() -> None:
    p = place(RIG, (SWING,), (Layer("limbs"),), "limbs", key_set="swing")
    assert p == Placement(Layer("limbs", mask=frozenset({"knee", "foot"})), False, "swing")
    assert p.layer.hold == "none"
    # fewer than two keys differ in nothing yet: every channel
    p = place(RIG, (ONE_KEY,), (Layer("limbs"),), "limbs", key_set="still")
    assert p.layer.mask == frozenset(channels(RIG))


def test_a_layer_of_this_kind_or_with_its_own_mask_is_kept_as_it_is() -> None:
    p = place(RIG, (SWING,), (PEN, TRAVEL), "limbs", key_set="swing")
    assert p.layer is PEN and not p.new  # its mask ({"knee"}) too, though the keys swing more
    masked = Layer("arms", mask=frozenset({"head"}))
    assert place(RIG, (SWING,), (masked,), "arms", key_set="swing").layer is masked
    p = place(RIG, (), (TRAVEL,), "travel", joint="hip")
    assert p.layer is TRAVEL  # its hold is its own: a layer with takes is not changed


def test_a_layer_named_that_no_layer_has_is_made_with_the_natural_mask() -> None:
    p = place(RIG, (SWING,), (PEN,), "extra", key_set="swing")
    assert p.new and p.layer == Layer("extra", mask=frozenset({"knee", "foot"}))
    assert p.layers((PEN,)) == (PEN, p.layer)  # on top of the others


def test_dragging_the_root_over_a_pen_layer_makes_a_travel_layer_that_holds_its_last() -> None:
    p = place(RIG, (SWING,), (PEN,), "limbs", joint="hip")
    assert p.new and p.key_set is None
    assert p.layer == Layer("travel", mask=frozenset({"root_x", "root_y"}), hold="last")
    # a name already taken gets a number
    again = place(RIG, (SWING,), (PEN, replace(TRAVEL, name="travel")), "limbs", joint="hip")
    assert again.layer.name == "travel 2"
    # an empty layer the root is dragged in: given the root's place and the hold
    p = place(RIG, (), (Layer("body", hold="none"),), "body", joint="hip")
    assert not p.new and p.layer == Layer("body", mask=frozenset({"root_x", "root_y"}), hold="last")
    kept = place(RIG, (), (Layer("body", hold="first"),), "body", joint="hip")
    assert kept.layer.hold == "first"  # a hold chosen by hand stays


def test_dragging_another_joint_drives_the_angles_along_its_chain() -> None:
    p = place(RIG, (SWING,), (PEN,), "limbs", joint="foot")
    assert p.new and p.layer == Layer("foot", mask=frozenset({"knee", "foot"}))
    assert p.layer.hold == "none"
    assert natural_mask(RIG, joint="head") == {"head"}
    # a layer of drags of another joint is another kind of take
    feet = Layer("foot", (DirectTake("foot", 0.0, samples()),))
    assert place(RIG, (), (feet,), "foot", joint="head").layer.name == "head"
    assert place(RIG, (), (feet,), "foot", joint="foot").layer is feet


def test_the_pen_after_a_root_drag_goes_to_a_new_swing_layer() -> None:
    p = place(RIG, (SWING,), (PEN, TRAVEL), "travel", key_set="swing")
    assert p.new and p.layer == Layer("swing", mask=frozenset({"knee", "foot"}))
    mixed = Layer("both", (*PEN.takes, *TRAVEL.takes))
    assert place(RIG, (SWING,), (mixed,), "both", key_set="swing").layer.name == "swing"


def test_with_no_layer_chosen_the_first_layer_of_this_kind_and_its_key_set() -> None:
    other = KeySet("other", 2, 1, SWING.keys)
    later = Layer("more", (PenTake("swing", 0.0, samples()), PenTake("other", 1.0, samples())))
    p = place(RIG, (SWING, other), (TRAVEL, later, PEN))
    assert p.layer is later and p.key_set == "other"  # the one its last pen take used
    p = place(RIG, (SWING, other), (TRAVEL, later), key_set="swing")
    assert p.layer is later and p.key_set == "swing"  # a key set chosen is the one
    # none of this kind: a new one, named for what it drives; the show's first key set
    p = place(RIG, (other, SWING), (TRAVEL, Layer("empty")))
    assert p.new and p.layer.name == "swing" and p.key_set == "other"
    assert place(RIG, (), (PEN,), joint="hip").layer.name == "travel"


def test_captured_channels_drive_themselves() -> None:
    p = place(RIG, (SWING,), (PEN,), captured=("knee", "root_x"))
    assert p.new and p.layer == Layer("captured", mask=frozenset({"knee", "root_x"}))
    values = ChannelSamples.of([0.0, 0.1], [[0.1], [0.2]])
    cap = Layer("captured", (ChannelTake(("head",), 0.0, values),), frozenset({"head"}))
    assert place(RIG, (), (PEN, cap), captured=("knee",)).layer is cap  # any channels
    assert place(RIG, (), (PEN, cap), "limbs", captured=("knee",)).layer.name == "captured 2"
    assert take_kind(cap.takes[0]) == "channels" and take_kind(PEN.takes[0]) == "panel"
    assert take_kind(TRAVEL.takes[0]) == "joint hip"


def test_what_the_show_has_not_is_refused() -> None:
    with pytest.raises(KeyError, match="no key set 'nope'"):
        place(RIG, (SWING,), (), key_set="nope")
    with pytest.raises(KeyError, match="no key set"):
        place(RIG, (), ())
    with pytest.raises(KeyError, match="no joint 'tail'"):
        place(RIG, (), (), joint="tail")
    with pytest.raises(KeyError, match="no channel 'wing'"):
        place(RIG, (), (), captured=("wing",))
    with pytest.raises(ValueError, match="a key set, a joint, or channels"):
        place(RIG, (), (), joint="hip", captured=("knee",))


# -- the callers ------------------------------------------------------------------------------


def test_the_app_places_its_takes_by_the_rule(monkeypatch: pytest.MonkeyPatch) -> None:
    import penpuppet.gui.performer as performer

    asked: list[tuple] = []

    def spy(*args: object, **kw: object) -> Placement:
        asked.append((args[3], kw))
        return place(*args, **kw)  # type: ignore[arg-type]

    monkeypatch.setattr(performer, "place", spy)
    clock = ManualClock(100.0)
    show = load_show("walk")
    s = Session.of_show(show, clock)
    s.seek(0.0)
    s.start_recording()  # armed: the first input (the root dragged) is placed
    for i in range(5):
        clock.now += 0.02
        s.perform(float(i), 0.0, joint=show.rig.root)
    s.stop_recording()
    assert asked == [("limbs", {"key_set": None, "joint": show.rig.root})]
    want = place(show.rig, show.key_sets, show.layers, "limbs", joint=show.rig.root)
    made = s.state.layers[-1]
    assert s.layer_name == made.name == want.layer.name == "travel 2"
    assert replace(made, takes=()) == want.layer
    s.start_recording("panel")  # a source given: placed at once
    assert asked[-1] == ("travel 2", {"key_set": "stride", "joint": None})
    assert s.recording is not None and s.recording.layer == "swing"


def _trace(tmp_path: Path) -> Path:
    path = tmp_path / "pen.jsonl"
    rows = [
        f'{{"t": {0.01 * i:.2f}, "x": {0.5 + 0.4 * math.sin(i / 9):.4f}, "y": 0.5, '
        '"pressure": 1.0}'
        for i in range(40)
    ]
    path.write_text("\n".join(rows) + "\n")
    return path


def test_live_places_its_take_by_the_rule(tmp_path: Path, capsys: pytest.CaptureFixture) -> None:
    trace, out = _trace(tmp_path), tmp_path / "mine.json"
    walk = load_show("walk")
    args = ["live", "--pen", f"trace:{trace}", "--fast", "--show", "walk", "--record", str(out)]
    # into the travel layer (a root drag): the pen goes to a new layer, said so
    assert main([*args, "--layer", "travel"]) == 0
    assert "layer 'travel' holds takes of another kind: the take goes to a new layer 'swing'" in (
        capsys.readouterr().err
    )
    want = place(walk.rig, walk.key_sets, walk.layers, "travel")
    got = load_show(out)
    assert len(got.layer("travel").takes) == 1  # the root's layer as it was
    made = got.layers[-1]
    assert replace(made, takes=()) == want.layer and made.name == "swing"
    assert made.mask == natural_mask(walk.rig, walk.key_set("stride"))
    (take,) = made.takes
    assert take.key_set == "stride" and len(take.samples) == len(read_trace(trace))
    # no layer named: the first of pen takes only, as it was
    again = ["live", "--pen", f"trace:{trace}", "--fast", "--show", str(out), "--record", str(out)]
    assert main(again) == 0
    assert "another kind" not in capsys.readouterr().err
    assert (
        len(load_show(out).layer("limbs").takes) == 2 and load_show(out).layers[-1].name == "swing"
    )


def test_capture_places_its_take_by_the_rule(tmp_path: Path, capsys: pytest.CaptureFixture) -> None:
    from penpuppet.puppet import default_puppet
    from penpuppet.puppet.feetech.sim import FeetechEmulator

    path = tmp_path / "figure.json"
    save_show(Show("figure show", RIG, (SWING,), (PEN,)), path)
    channels_ = default_puppet(RIG, "feetech").channels
    drives = tuple(c.drive for c in channels_)
    with FeetechEmulator([c.address for c in channels_]) as emu:
        args = ["capture", str(path), "--output", f"feetech:{emu.path}", "--record", str(path)]
        assert main([*args, "--seconds", "0.2", "--layer", "limbs"]) == 0
    out, err = capsys.readouterr()
    assert "the take goes to a new layer 'captured'" in err and "into layer 'captured'" in out
    want = place(RIG, (SWING,), (PEN,), "limbs", captured=drives)
    got = load_show(path)
    assert replace(got.layer("limbs"), takes=()) == replace(PEN, takes=())
    made = got.layers[-1]
    assert replace(made, takes=()) == want.layer and made.mask == frozenset(drives)
    (take,) = made.takes
    assert isinstance(take, ChannelTake) and take.channels == drives
