"""The editor's document and edits, without Qt: drawing, posing, keys, layers, recording."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from conftest import ManualClock
from penpuppet.gui.document import empty_state
from penpuppet.gui.session import Session
from penpuppet.rig.kinematics import joint_positions
from penpuppet.show.codec import dumps_show
from penpuppet.show.files import load_show, load_show_file, save_show


def flat(positions: dict) -> list[float]:
    return [v for name in sorted(positions) for v in positions[name]]


def five_joint_character(s: Session) -> None:
    """A little figure: hip (root), chest, head, and two legs."""
    hip = s.add_joint(0, 0)
    chest = s.add_joint(0, 10, link_from=hip)
    s.add_joint(0, 15, link_from=chest)
    s.add_joint(-4, -10, link_from=hip)
    s.add_joint(4, -10, link_from=hip)


def test_drawing_a_character_joint_by_joint_gives_a_rig_with_its_root() -> None:
    s = Session(empty_state(), ManualClock(100.0))
    assert s.rig is None and "place a joint" in s.marks()[0].message
    five_joint_character(s)
    rig = s.rig
    assert rig is not None and rig.root == "root"
    assert set(rig.effector_names) == {"up_2", "down_left_1", "down_right_1"}
    s.set_root("up_1")
    assert s.rig.root == "up_1" and s.rig.is_effector("root") is False


def test_invalid_structures_are_explained_on_their_joints() -> None:
    s = Session(empty_state(), ManualClock(100.0))
    five_joint_character(s)
    s.add_link("up_2", "down_left_1")  # closes a cycle
    assert s.rig is None
    (mark,) = s.marks()
    assert "cycle" in mark.message and {"up_2", "down_left_1"} <= set(mark.joints)
    s.undo()
    s.add_joint(30, 30)  # a loose joint
    (mark,) = s.marks()
    assert "disconnected" in mark.message and mark.joints == ("up_right_1",)
    s.remove_joint("up_right_1")
    assert s.rig is not None and not s.marks()


def test_dragging_an_effector_solves_ik_with_the_others_pinned_and_undo_restores() -> None:
    s = Session(empty_state(), ManualClock(100.0))
    five_joint_character(s)
    before = s.positions()
    assert s.toggle_pin("down_left_1") and s.toggle_pin("down_right_1")
    s.begin_drag()
    for k in range(1, 6):  # one drag, several moves: one edit
        kind = s.drag_joint("up_2", (k * 0.8, 15 - k * 0.1))
    s.end_drag()
    assert kind == "ik"
    after = s.positions()
    assert math.dist(after["up_2"], (4.0, 14.5)) < 0.05
    for pinned in ("down_left_1", "down_right_1"):
        assert math.dist(after[pinned], before[pinned]) < 1e-3
    assert s.drag_joint("up_1", (5, 5)) == "fk"  # a middle joint turns its link
    assert s.drag_joint("root", (1, 2)) == "translate"
    assert s.positions()["root"] == pytest.approx((1, 2))
    s.undo()
    s.undo()
    assert flat(s.positions()) == pytest.approx(flat(after))  # the drag was one edit
    s.undo()
    assert flat(s.positions()) == pytest.approx(flat(before))
    s.redo()
    assert flat(s.positions()) == pytest.approx(flat(after))


def test_bind_perform_record_scrub_back_and_layer_a_root_pass(tmp_path) -> None:
    clock = ManualClock(100.0)
    s = Session(empty_state("walker"), clock)
    five_joint_character(s)
    s.set_panel_size(3, 1)
    s.drag_joint("down_left_1", (-8, -7))
    s.drag_joint("down_right_1", (8, -7))
    assert s.bind((0, 0))
    s.reset_pose()
    s.drag_joint("down_left_1", (6, -8))
    s.drag_joint("down_right_1", (-6, -8))
    assert s.bind((2, 0))
    assert len(s.key_set.keys) == 2
    with pytest.raises(ValueError, match="interpolator"):
        s.set_interpolator("cubic")
    s.set_interpolator("rbf")
    s.set_layer("limbs", mask={"down_left_1", "down_right_1"})
    s.start_recording("panel")
    for i in range(100):  # a two-second stroke, back and forth
        clock.now += 0.02
        x = 0.5 + 0.4 * math.sin(i / 8)
        s.perform(x, 0.5)
    take = s.stop_recording()
    assert take is not None and s.show.duration == pytest.approx(1.98, abs=0.03)
    # posing shows the pose being edited; performing, the composed show at the playhead
    assert s.mode == "pose" and np.allclose(s.shown_pose().values, s.pose.values)
    s.mode = "perform"
    s.seek(0.5)  # scrub back: the composed pose follows the slider
    a = s.show.composer.pose_at(0.5)
    assert np.allclose(s.shown_pose().values, a.values)
    s.play()
    clock.now += 0.25
    assert np.allclose(s.shown_pose().values, s.show.composer.pose_at(0.75).values)
    s.pause()
    # a second pass: the root dragged along while the limbs play
    s.seek(0.0)
    s.add_layer("travel", mask={"root_x", "root_y"})
    s.start_recording()  # armed: the first input (a drag of the root) says what it records
    for i in range(50):
        clock.now += 0.04
        s.perform(i * 0.5, 0.0, joint="root")
        live = s.shown_pose()  # the limbs play under the live root
        assert live.x == pytest.approx(i * 0.5)
    s.stop_recording()
    composed = s.show.composer.pose_at(1.0)
    assert composed.x > 10 and not np.allclose(composed.angles, a.angles)
    # saved and reopened, it plays the same
    path = tmp_path / "walker.json"
    save_show(s.show, path)
    again = load_show_file(path)
    assert dumps_show(again) == dumps_show(s.show)
    for t in (0.1, 0.9, 1.7):
        assert np.allclose(again.composer.pose_at(t).values, s.show.composer.pose_at(t).values)
    # one undo takes the second take back; the layer made by hand for it stays
    s.undo()
    assert not s.layer("travel").takes
    s.undo()
    assert "travel" not in [x.name for x in s.state.layers]


def test_editing_the_drawing_keeps_keys_by_joint_name() -> None:
    s = Session.of_show(load_show("walk"), ManualClock(100.0))
    keys = s.key_set.keys
    rig = s.rig
    foot = next(n for n in rig.effector_names if "foot" in n)
    x, y = joint_positions(rig, rig.rest)[foot]
    s.add_joint(x + 8, y, link_from=foot)  # a toe
    assert s.rig is not None and len(s.key_set.keys) == len(keys)
    i_old, i_new = rig.index[foot], s.rig.index[foot]
    for old, new in zip(keys, s.key_set.keys, strict=True):
        assert new.pose.values[2 + i_new] == old.pose.values[2 + i_old]


def test_layer_settings_are_checked() -> None:
    s = Session.of_show(load_show("walk"), ManualClock(100.0))
    name = s.layer_name
    with pytest.raises(ValueError, match="weight"):
        s.set_layer(name, weight=2.0)
    with pytest.raises(ValueError, match="mode"):
        s.set_layer(name, mode="multiply")
    with pytest.raises(ValueError, match="unknown channels"):
        s.set_layer(name, mask={"tail"})
    s.set_layer(name, mute=True, weight=0.5)
    assert s.layer(name).mute and s.layer(name).weight == 0.5
    curves = s.curves(name)
    assert "t" in curves and len(curves) > 1


def test_skins_attach_to_bones_and_saving_bundles_their_images(tmp_path) -> None:
    from PIL import Image

    elsewhere = tmp_path / "art"
    elsewhere.mkdir()
    Image.new("RGBA", (40, 10), (200, 30, 30, 255)).save(elsewhere / "arm.png")
    s = Session.of_show(load_show("walk"), ManualClock(100.0))
    with pytest.raises(ValueError, match="root"):
        s.attach_skin(s.rig.root, str(elsewhere / "arm.png"), (40, 10))
    with pytest.raises(ValueError, match=r"\.png or \.svg"):
        s.attach_skin("hand_l", str(elsewhere / "arm.gif"), (40, 10))
    skin = s.attach_skin("hand_l", str(elsewhere / "arm.png"), (40, 10))
    length = s.rig.lengths[s.rig.index["hand_l"]]
    assert skin.link == ("elbow_l", "hand_l") and skin.offset == (length / 2, 0.0)
    assert skin.scale * 40 == pytest.approx(1.2 * length)  # a little longer than the bone
    s.set_skin("hand_l", rotation=15.0, order=3)
    assert s.skin_of("hand_l").rotation == 15.0
    s.undo()
    assert s.skin_of("hand_l").rotation == 0.0
    show_dir = tmp_path / "show"
    show_dir.mkdir()
    saved = s.save(show_dir / "walk.json")
    # the image was copied beside the show and is named relative to it; nothing else written
    assert saved.skins[0].image == "walk-images/arm.png"
    assert (show_dir / "walk-images" / "arm.png").read_bytes() == (
        elsewhere / "arm.png"
    ).read_bytes()
    assert sorted(p.name for p in show_dir.iterdir()) == ["walk-images", "walk.json"]
    again = load_show_file(show_dir / "walk.json")
    assert again.skins == saved.skins
    reopened = Session.of_show(again, ManualClock(100.0))
    assert reopened.image_path(again.skins[0]).read_bytes() == (elsewhere / "arm.png").read_bytes()
    # saving again does not copy twice; removing a joint drops the skin on its bone
    s.save(show_dir / "walk.json")
    assert len(list((show_dir / "walk-images").iterdir())) == 1
    s.remove_joint("hand_l")
    assert s.state.skins == ()


@pytest.mark.parametrize(
    ("skin", "where", "message"),
    [
        ({"link": ["elbow_l", "hand_l"], "image": "../secret.png"}, "image", "inside the show"),
        ({"link": ["elbow_l", "hand_l"], "image": "/etc/passwd.png"}, "image", "relative"),
        ({"link": ["elbow_l", "hand_l"], "image": "a.exe"}, "image", ".png or .svg"),
        ({"link": ["hand_l", "elbow_l"], "image": "a.png"}, "link", "not a bone"),
        ({"link": ["elbow_l", "hand_l"], "image": "a.png", "scale": 0}, "scale", "number"),
        ({"link": ["elbow_l", "hand_l"], "image": "a.png", "colour": 1}, "colour", "unknown"),
    ],
)
def test_a_show_with_a_bad_skin_is_refused_with_its_place(tmp_path, skin, where, message) -> None:
    from penpuppet.fileio import FormatError
    from penpuppet.show.codec import show_to_dict

    data = show_to_dict(load_show("walk"))
    data["skins"] = [skin]
    path = tmp_path / "bad.json"
    path.write_text(json.dumps(data))
    with pytest.raises(FormatError) as e:
        load_show_file(path)
    (problem,) = e.value.problems
    assert problem.where.startswith(f"$.skins[0].{where}") or problem.where == "$.skins[0]"
    assert message in problem.message


def test_the_paper_workflow_layers_itself_a_limb_pass_then_a_root_pass() -> None:
    """Section 2.3: perform the swing, drag the slider back, drag the blue root: the travel
    composes with the swing, with no mask set by hand."""
    clock = ManualClock(100.0)
    s = Session(empty_state(), clock)
    five_joint_character(s)
    s.set_panel_size(2, 1)
    s.drag_joint("down_left_1", (-8, -7))
    s.bind((0, 0))
    s.reset_pose()
    s.drag_joint("down_left_1", (6, -8))
    s.bind((1, 0))
    s.start_recording()
    for i in range(60):
        clock.now += 0.02
        s.perform(0.5 + 0.45 * math.sin(i / 5), 0.5)
    s.stop_recording()
    limbs = s.layer("limbs")
    assert limbs.mask == {"down_left_1"} and len(limbs.takes) == 1  # only what the keys differ in
    s.seek(0.0)
    s.start_recording()
    for i in range(60):
        clock.now += 0.02
        s.perform(i * 0.3, 0.0, joint="root")
    s.stop_recording()
    travel = s.layer("travel")
    assert travel.mask == {"root_x", "root_y"} and travel.takes[0].joint == "root"
    assert s.layer("limbs").takes == limbs.takes  # the swing is still there, untouched
    mid = s.show.composer.pose_at(0.6)
    assert mid.x == pytest.approx(0.3 * 30, abs=0.5)
    swing = [s.show.composer.pose_at(t).angles[3] for t in np.linspace(0, 1.1, 12)]
    assert np.ptp(swing) > 0.3  # and the leg swings while the body travels
    # a third pass on the panel goes back to a panel layer, not into the travel
    s.seek(0.0)
    s.start_recording()
    clock.now += 0.02
    s.perform(0.2, 0.5)
    clock.now += 0.02
    s.perform(0.8, 0.5)
    s.stop_recording()
    assert s.recording is None and "swing" in [x.name for x in s.state.layers]


def test_breaking_and_mending_the_drawing_loses_no_key_take_or_mask() -> None:
    s = Session.of_show(load_show("walk"), ManualClock(100.0))
    keys, layers = s.key_set.keys, s.state.layers
    link = next(x for x in s.state.drawing.links if "hand_l" in x)
    s.remove_link(link)  # hand_l is loose now: no rig
    assert s.rig is None and s.show is None
    s.remove_joint("hand_l")  # a rig again, without the hand
    assert s.rig is not None and s.show is not None  # its composer builds: nothing stale
    assert len(s.key_set.keys) == len(keys) and all(
        k.pose.values.size == 2 + len(s.rig.joints) for k in s.key_set.keys
    )
    limbs = s.layer("limbs")
    assert "hand_l" not in limbs.mask and limbs.mask == layers[0].mask - {"hand_l"}
    s.show.composer.pose_at(1.0)
    s.undo()
    s.undo()
    assert s.state.layers == layers  # and undo gives the hand back


def test_a_recording_is_one_edit_and_undo_waits_for_it_to_end() -> None:
    clock = ManualClock(100.0)
    s = Session.of_show(load_show("walk"), clock)
    depth = len(s.undo_stack)
    s.seek(0.0)
    s.start_recording()
    clock.now += 0.02
    s.perform(1.0, 2.0, joint="hand_r")  # a new joint kind: a layer is made for it
    assert "hand_r" in [x.name for x in s.state.layers]
    assert not s.undo()  # not while recording
    for i in range(10):
        clock.now += 0.02
        s.perform(1.0 + i, 2.0, joint="hand_r")
    take = s.stop_recording()
    assert take is not None and len(s.undo_stack) == depth + 1
    s.undo()  # the take and its layer go together
    assert "hand_r" not in [x.name for x in s.state.layers]
    # a recording with nothing performed leaves nothing, not even its layer
    s.start_recording()
    clock.now += 0.02
    s.perform(1.0, 2.0, joint="hand_r")
    assert s.stop_recording() is None
    assert "hand_r" not in [x.name for x in s.state.layers] and len(s.redo_stack) == 1


def test_samples_are_recorded_at_their_own_time() -> None:
    clock = ManualClock(100.0)
    s = Session.of_show(load_show("walk"), clock)
    s.seek(0.0)
    s.start_recording("panel")
    clock.now += 0.5  # three samples arrive together, stamped 0.1 s apart
    for k in range(3):
        s.perform(0.2 + 0.2 * k, 0.5, at=100.2 + 0.1 * k)
    take = s.stop_recording()
    assert take.samples.t.tolist() == pytest.approx([0.0, 0.1, 0.2])  # from the first one


def test_record_arms_and_the_take_starts_at_the_first_stroke() -> None:
    clock = ManualClock(100.0)
    s = Session.of_show(load_show("walk"), clock)
    s.mode = "perform"
    s.seek(1.5)
    s.start_recording()
    clock.sleep(2.0)  # reaching for the pen
    s.perform(0.3, 0.5, buttons=0)  # hovering: shown, not recorded, the clock still waits
    assert s.recording.armed and s.time() == 1.5 and s.take_time() is None
    clock.sleep(0.5)
    s.perform(0.3, 0.5)  # the first stroke: the take's time 0
    assert not s.recording.armed and s.take_time() == 0.0 and s.time() == 1.5
    for k in range(1, 11):
        clock.sleep(0.05)
        s.perform(0.3 + 0.04 * k, 0.5)
    assert s.take_time() == pytest.approx(0.5)
    performed = s.shown_pose().values.copy()
    s.lift()  # the pen leaves: the last performed pose stays until the take ends
    clock.sleep(1.0)
    assert np.allclose(s.shown_pose().angles, performed[2:])  # (the travel layer plays on)
    take = s.stop_recording()
    assert take.start == 1.5 and take.samples.t[0] == 0.0
    assert take.samples.duration == pytest.approx(0.5)
    # a drag of the root is a stroke too, and it says the layer it goes to
    s.seek(0.0)
    s.start_recording()
    clock.sleep(1.0)
    s.perform(0.4, 0.5, buttons=0)  # a hover over the panel does not make a panel take
    assert s.recording.armed and s.recording.key_set is None
    s.perform(3.0, 0.0, joint="neck")
    # the current layer (limbs) holds panel takes: the root's take goes to a new layer on top
    assert s.recording.joint == "neck" and s.recording.layer == "travel 2"
    assert s.layer_name == "travel 2" and s.take_time() == 0.0


def test_a_new_root_keeps_the_skins_where_they_were() -> None:
    from penpuppet.show.model import Skin

    s = Session(empty_state(), ManualClock(100.0))
    five_joint_character(s)
    s.state = __import__("dataclasses").replace(
        s.state, skins=(Skin(("root", "up_1"), "a.png", (3.0, 1.0), 10.0, 0.1, 0),)
    )
    s.set_root("up_2")  # the chest's bone now runs from up_1 to root
    (skin,) = s.state.skins
    assert skin.link == ("up_1", "root") and skin.offset == (10 - 3.0, -1.0)
    assert skin.rotation == 190.0
    s.remove_joint("up_2")  # that root goes: the first joint leads again, the skin turned back
    (skin,) = s.state.skins
    assert skin.link == ("root", "up_1") and skin.offset == (3.0, 1.0) and skin.rotation == 10.0
    s.remove_joint("up_1")  # its bone is gone, and the skin with it
    assert s.rig is not None and s.state.skins == ()


def test_a_loose_part_is_marked_away_from_the_roots_part() -> None:
    s = Session(empty_state(), ManualClock(100.0))
    s.add_joint(0, 0)  # the root, alone
    a = s.add_joint(10, 10)
    b = s.add_joint(20, 10, link_from=a)
    c = s.add_joint(30, 10, link_from=b)
    (mark,) = s.marks()
    assert mark.joints == (a, b, c)  # the part without the root, though it is larger


def test_saving_keeps_a_skin_whose_image_is_missing(tmp_path) -> None:
    s = Session.of_show(load_show("walk"), ManualClock(100.0))
    s.attach_skin("hand_l", str(tmp_path / "gone.png"), (10, 10))
    saved = s.save(tmp_path / "walk.json")  # nothing lost, and the file opens again
    assert saved.skins[0].image == "walk-images/gone.png"
    assert load_show_file(tmp_path / "walk.json").skins == saved.skins
    assert s.image_path(saved.skins[0]) is None


def test_save_as_takes_the_shows_audio_along(tmp_path) -> None:
    from penpuppet.show.audio import audio_report

    s = Session.of_show(load_show("hello"), ManualClock(100.0))
    saved = s.save(tmp_path / "greeting.json")
    assert [a.file for a in saved.audio] == ["greeting-audio/hello.wav"]
    assert s.state.audio == saved.audio and s.state.folder == str(tmp_path)
    assert audio_report(load_show_file(tmp_path / "greeting.json")) == []
    s.save(tmp_path / "greeting.json")  # saved again: named where it is, not copied twice
    assert sorted(p.name for p in (tmp_path / "greeting-audio").iterdir()) == ["hello.wav"]


def test_modified_follows_the_edits_undo_and_save(tmp_path) -> None:
    s = Session.of_show(load_show("walk"), ManualClock(100.0))
    assert not s.modified
    s.add_layer("extra")
    assert s.modified
    s.undo()
    assert not s.modified  # back to the very document opened
    s.redo()
    s.save(tmp_path / "walk.json")
    assert not s.modified
    s.begin_drag()
    s.end_drag()  # a click that moved nothing
    assert not s.modified
    s.open_document(s.state, tmp_path / "walk.json", modified=True)  # as a restored one is
    assert s.modified


def test_posing_alone_changes_nothing_a_save_would_keep(tmp_path) -> None:
    # found on Xvfb: a pose drag marked the show modified, and Save then wrote the same bytes
    s = Session.of_show(load_show("walk"), ManualClock(100.0))
    s.mode = "pose"
    s.begin_drag()
    assert s.drag_joint("hand_l", (-30.0, -40.0)) is not None
    s.end_drag()
    assert s.state.pose is not None and not s.modified
    s.bind((1, 1))  # the pose bound to a block: that is in the show
    assert s.modified


class FakeSink:
    def __init__(self) -> None:
        self.rows: list[tuple[float, ...]] = []
        self.finished: list[object] = []

    def add(self, t: float, *values: float) -> None:
        self.rows.append((t, *values))

    def finish(self, show) -> None:
        self.finished.append(show)


def test_a_take_goes_to_the_recorder_as_it_is_performed() -> None:
    clock = ManualClock(100.0)
    s = Session.of_show(load_show("walk"), clock)
    sinks: list[tuple[object, str, dict, FakeSink]] = []

    def recorder(show, layer, take):
        sink = FakeSink()
        sinks.append((show, layer.name, take, sink))
        return sink

    s.recorder = recorder
    s.mode = "perform"
    s.start_recording()
    assert not sinks  # armed: nothing is known yet
    for k in range(5):
        clock.sleep(0.1)
        s.perform(0.2 + 0.1 * k, 0.5)
    ((show, layer, take, sink),) = sinks
    assert layer == "limbs" and take["kind"] == "pen" and take["key_set"] == "stride"
    assert show.layer("limbs").takes == s.state.layers[0].takes  # the show as it starts
    assert len(sink.rows) == 5 and sink.rows[-1][1] == pytest.approx(0.6)
    recorded = s.stop_recording()
    assert recorded is not None and sink.finished == [s.show]
    # a recording with nothing kept tells its sink too
    s.start_recording()
    s.perform(0.5, 0.5)
    assert s.stop_recording() is None and sinks[-1][3].finished == [None]


def test_the_editing_model_imports_no_qt() -> None:
    """The session and the modules under it are the app's Qt-free core (the widgets import
    them, never the other way round)."""
    import subprocess
    import sys

    model = ["session", "arrange", "performer", "history", "recording", "document", "drawing"]
    model.append("playback")  # the show's sound, and the transport that follows it
    imports = "; ".join(f"import penpuppet.gui.{m}" for m in model)
    check = "import sys; print([m for m in sys.modules if m.split('.')[0] == 'PySide6'])"
    out = subprocess.run(
        [sys.executable, "-c", f"{imports}; {check}"], capture_output=True, text=True, check=True
    )
    assert out.stdout.strip() == "[]"


def test_takes_are_clips_moved_trimmed_and_removed_each_one_undoable() -> None:
    clock = ManualClock(100.0)
    s = Session.of_show(load_show("walk"), clock)
    take = s.take(("limbs", 0))
    d = take.samples.duration
    s.begin_drag()  # a move dragged with the mouse: one edit
    for k in range(1, 6):
        s.move_take(("limbs", 0), take.start + 0.1 * k)
    s.end_drag()
    moved = s.take(("limbs", 0))
    assert moved.start == pytest.approx(take.start + 0.5) and moved.samples is take.samples
    assert s.show.duration == pytest.approx(max(moved.end, s.take(("travel", 0)).end))
    s.move_take(("limbs", 0), -3.0)  # not before the start
    assert s.take(("limbs", 0)).start == 0.0
    s.undo()
    s.undo()
    assert s.take(("limbs", 0)) is take
    # trim the beginning: what is left plays as it did, from where it was
    s.trim_take(("limbs", 0), start=take.start + 0.5)
    cut = s.take(("limbs", 0))
    assert cut.start == pytest.approx(take.start + 0.5)
    assert cut.samples.duration == pytest.approx(d - 0.5)
    for u in (0.0, 0.3, 1.0, d - 0.6):
        assert cut.samples.at(u)[:3] == pytest.approx(take.samples.at(u + 0.5)[:3], abs=1e-5)
    # trim the end; a trim never turns it inside out
    s.trim_take(("limbs", 0), end=take.start + 1.5)
    assert s.take(("limbs", 0)).end == pytest.approx(take.start + 1.5)
    s.trim_take(("limbs", 0), end=-10.0)
    assert s.take(("limbs", 0)).samples.duration == pytest.approx(0.05)
    s.undo()
    s.undo()
    s.undo()
    assert s.take(("limbs", 0)) is take
    s.remove_take(("limbs", 0))
    assert not s.layer("limbs").takes
    s.undo()
    assert s.layer("limbs").takes == (take,)
    with pytest.raises(KeyError):
        s.remove_take(("limbs", 3))


def test_layers_are_renamed_reordered_and_duplicated_each_one_undoable() -> None:
    s = Session.of_show(load_show("walk"), ManualClock(100.0))
    before = s.show.composer.pose_at(1.0).values
    s.layer_name = "limbs"
    s.rename_layer("limbs", "legs")
    assert [x.name for x in s.state.layers] == ["legs", "travel"] and s.layer_name == "legs"
    with pytest.raises(ValueError, match="already"):
        s.rename_layer("legs", "travel")
    with pytest.raises(ValueError, match="name"):
        s.rename_layer("legs", "  ")
    assert s.move_layer("travel", -1) and [x.name for x in s.state.layers] == ["travel", "legs"]
    assert not s.move_layer("travel", -1)
    copy = s.duplicate_layer("legs")
    assert copy == "legs copy" and s.layer_name == copy
    assert [x.name for x in s.state.layers] == ["travel", "legs", "legs copy"]
    assert (
        s.layer(copy).takes == s.layer("legs").takes and s.layer(copy).mask == s.layer("legs").mask
    )
    assert s.duplicate_layer("legs") == "legs copy 2"
    assert np.allclose(s.show.composer.pose_at(1.0).values, before)  # the same motion
    for _ in range(4):
        s.undo()
    assert [x.name for x in s.state.layers] == ["limbs", "travel"]


def test_playback_loops_over_a_range_at_a_speed_and_undo_leaves_them() -> None:
    clock = ManualClock(100.0)
    s = Session.of_show(load_show("walk"), clock)
    s.mode = "perform"
    s.set_speed(0.5)
    s.set_loop((1.0, 2.0))
    s.seek(1.0)
    s.play()
    clock.sleep(1.0)
    assert s.time() == pytest.approx(1.5)  # half speed
    clock.sleep(1.5)
    assert s.time() == pytest.approx(1.25)  # round the loop
    s.move_take(("limbs", 0), 0.1)  # an edit keeps how it plays
    assert s.transport.loop == (1.0, 2.0) and s.transport.speed == 0.5
    s.undo()
    assert s.transport.loop == (1.0, 2.0) and s.speed == 0.5
    with pytest.raises(ValueError, match="speed"):
        s.set_speed(0.0)
    with pytest.raises(ValueError, match="earlier"):
        s.set_loop((2.0, 1.0))
    s.set_loop((3.0, 99.0))  # past the end of the show: cut to it
    assert s.transport.loop == (3.0, s.show.duration)
    s.set_loop(None)
    assert s.transport.loop is None


def test_the_takes_an_edit_of_the_keys_changes_are_known_before_it_is_made() -> None:
    s = Session.of_show(load_show("walk"), ManualClock(100.0))
    ks = s.key_set
    block = ks.keys[0].block
    assert s.takes_changed_by(ks) == []  # the same keys: nothing changes
    assert s.takes_changed_by(ks.clear(block)) == [("limbs", 0)]  # not the travel's drag
    assert s.takes_changed_by(ks.clear(block).clear(ks.keys[1].block)) == [("limbs", 0)]
    assert s.takes_changed_by(s.resized(ks.cols, ks.rows)) == []
    assert s.takes_changed_by(s.resized(1, 1)) == [("limbs", 0)]
    assert s.takes_changed_by(ks.bind((0, 0), ks.keys[0].pose)) == []  # off the take's path


def test_each_layer_is_performed_with_its_key_set_and_the_panel_follows_it() -> None:
    clock = ManualClock(100.0)
    s = Session.of_show(load_show("walk"), clock)
    assert s.key_set_of("limbs") == "stride" and s.key_set_of("travel") is None
    s.add_layer("arms")
    assert s.key_set_name == "stride"  # a new layer takes the panel as it is
    name = s.add_key_set()
    assert name == "keys 2" and s.key_set_name == name and s.key_set_of("arms") == name
    s.layer_name = "limbs"
    assert s.key_set_name == "stride"
    s.layer_name = "travel"  # no pen takes, nothing chosen: the panel stays
    assert s.key_set_name == "stride"
    s.layer_name = "arms"
    assert s.key_set_name == "keys 2"
    with pytest.raises(ValueError, match="no key set"):
        s.choose_key_set("nosuch")
    s.undo()  # the key set goes: the panel shows one that is there
    assert s.key_set_name == "stride" and s.key_set_of("arms") is None


def test_new_joints_are_named_for_where_they_are_drawn() -> None:
    # they were j0, j1...: masks and the curves name joints, so a name should say which
    s = Session(empty_state(), ManualClock(100.0))
    hip = s.add_joint(0, 0)
    chest = s.add_joint(0, 60, link_from=hip)
    head = s.add_joint(2, 90, link_from=chest)
    elbow = s.add_joint(-30, 40, link_from=chest)
    hand = s.add_joint(-34, 15, link_from=elbow)
    knee = s.add_joint(-15, -50, link_from=hip)
    foot = s.add_joint(-18, -100, link_from=knee)  # under the hip: still the left leg
    knee_r = s.add_joint(15, -50, link_from=hip)
    tail = s.add_joint(60, 2, link_from=hip)
    loose = s.add_joint(0, 200)
    assert (hip, chest, head) == ("root", "up_1", "up_2")
    assert (elbow, hand) == ("up_left_2", "up_left_3")
    assert (knee, foot, knee_r) == ("down_left_1", "down_left_2", "down_right_1")
    assert (tail, loose) == ("right_1", "up_1b")  # a taken name gets a letter
    assert s.rig is None  # (the loose joint)
    s.undo()
    assert s.rig is not None and set(s.rig.joint_names) == {
        hip,
        chest,
        head,
        elbow,
        hand,
        knee,
        foot,
        knee_r,
        tail,
    }
    s.rename_joint(foot, "foot_l")  # and a name can still be chosen
    assert s.add_joint(-20, -140, link_from="foot_l") == "down_left_3"


def test_an_untitled_show_saved_under_a_name_takes_it(tmp_path) -> None:
    # seen on Xvfb: a new character saved as mywalk.json was still 'untitled' in the file,
    # and so in the recovery question after a crash
    from penpuppet.show.files import load_show_file

    s = Session(empty_state(), ManualClock(100.0))
    five_joint_character(s)
    s.save(tmp_path / "mywalk.json")
    saved = load_show_file(tmp_path / "mywalk.json")
    assert (saved.name, saved.rig.name) == ("mywalk", "mywalk")
    assert not s.modified and s.state.name == "mywalk"
    s.save(tmp_path / "other.json")  # named now: a copy keeps the name
    assert load_show_file(tmp_path / "other.json").name == "mywalk"
    walk = Session.of_show(load_show("walk"), ManualClock(100.0))
    walk.save(tmp_path / "mine.json")
    assert load_show_file(tmp_path / "mine.json").name == "walk"  # a named show keeps its name


def test_saving_keeps_the_shows_audio_and_cues_and_what_it_saves_loads(tmp_path) -> None:
    # found by the cues helper: the app's document had no audio nor cues, and saving dropped them
    from dataclasses import replace

    from penpuppet.show.model import AudioTrack

    (tmp_path / "voice.wav").write_bytes(b"")  # (its sound is not read by saving)
    show = replace(
        load_show("shadow-play"),
        folder=str(tmp_path),
        audio=(AudioTrack("voice.wav", 0.25, -6.0),),
    )
    s = Session.of_show(show, ManualClock(100.0))
    s.save(tmp_path / "kept.json")
    kept = load_show_file(tmp_path / "kept.json")
    assert kept.audio == show.audio and kept.cues == show.cues and len(kept.cues) == 3
    s.rename_layer("act", "acting")  # the cues that play it follow, in one undoable edit
    s.save(tmp_path / "renamed.json")
    renamed = load_show_file(tmp_path / "renamed.json")
    assert [c.layers for c in renamed.cues] == [("acting",)] * 3
    s.undo()
    assert [c.layers for c in s.state.cues] == [("act",)] * 3
    s.remove_layer("act")  # nothing left for the cues to play: out of the file, which loads
    s.save(tmp_path / "removed.json")
    assert load_show_file(tmp_path / "removed.json").cues == ()
    s.undo()  # and back
    assert s.show is not None and len(s.show.cues) == 3
