"""The desktop app, offscreen, driven by synthesized pointer and tablet events as a user would:
draw a five-joint character, pick the root, drag an effector, bind two poses, perform a stroke
with a pen while recording, scrub back, record a root layer, play, save, reopen, compare."""

from __future__ import annotations

import json
import math
import os
import re
import subprocess
import time

import numpy as np
import pytest

os.environ.setdefault("QT_QPA_PLATFORM", "offscreen")
pytest.importorskip("PySide6")
pytest.importorskip("pytestqt")

from PySide6.QtCore import QEvent, QPointF, Qt
from PySide6.QtGui import QInputDevice, QMouseEvent, QPointingDevice, QTabletEvent
from PySide6.QtWidgets import QApplication, QLineEdit

from conftest import CLI, run_cli
from penpuppet.gui.panel import Panel
from penpuppet.gui.window import MainWindow, make_window
from penpuppet.show.codec import dumps_show
from penpuppet.show.files import load_show, load_show_file

LEFT, RIGHT = Qt.MouseButton.LeftButton, Qt.MouseButton.RightButton
PEN = QPointingDevice(
    "test pen",
    7,
    QInputDevice.DeviceType.Stylus,
    QPointingDevice.PointerType.Pen,
    QInputDevice.Capability.Position
    | QInputDevice.Capability.Pressure
    | QInputDevice.Capability.XTilt
    | QInputDevice.Capability.YTilt,
    1,
    2,
)


def mouse(widget, kind: str, at: QPointF, button=LEFT) -> None:
    types = {
        "press": QEvent.Type.MouseButtonPress,
        "move": QEvent.Type.MouseMove,
        "release": QEvent.Type.MouseButtonRelease,
    }
    held = Qt.MouseButton.NoButton if kind == "release" else button
    event = QMouseEvent(
        types[kind],
        at,
        widget.mapToGlobal(at),
        button if kind != "move" else Qt.MouseButton.NoButton,
        held,
        Qt.KeyboardModifier.NoModifier,
    )
    QApplication.sendEvent(widget, event)


def click(widget, at: QPointF, button=LEFT) -> None:
    mouse(widget, "press", at, button)
    mouse(widget, "release", at, button)


def drag(widget, points: list[QPointF], qtbot=None) -> None:
    mouse(widget, "press", points[0])
    for p in points[1:]:
        mouse(widget, "move", p)
        if qtbot is not None:
            qtbot.wait(5)
    mouse(widget, "release", points[-1])


def pen(widget, kind: str, at: QPointF, pressure: float, tilt=(0.0, 0.0)) -> bool:
    types = {
        "press": QEvent.Type.TabletPress,
        "move": QEvent.Type.TabletMove,
        "release": QEvent.Type.TabletRelease,
    }
    buttons = Qt.MouseButton.NoButton if kind == "release" else LEFT
    event = QTabletEvent(
        types[kind],
        PEN,
        at,
        widget.mapToGlobal(at),
        pressure,
        tilt[0],
        tilt[1],
        0.0,
        0.0,
        0.0,
        Qt.KeyboardModifier.NoModifier,
        LEFT,
        buttons,
    )
    QApplication.sendEvent(widget, event)
    return event.isAccepted()


def screen_of(window: MainWindow, joint: str) -> QPointF:
    x, y = window.session.positions(window.session.shown_pose())[joint]
    return window.canvas.to_screen(x, y)


@pytest.fixture(autouse=True)
def no_questions(monkeypatch, tmp_path):
    """No modal box in these tests: unsaved work is given up when a window closes, an edit of
    the keys that changes takes goes ahead; and the recovery folder is the test's own."""
    monkeypatch.setattr(MainWindow, "ask", lambda self, title, text, buttons: "Discard")
    monkeypatch.setattr(Panel, "confirm", lambda self, title, text, yes: True)
    monkeypatch.setenv("XDG_STATE_HOME", str(tmp_path / "state"))


@pytest.fixture
def window(qtbot):
    w = make_window(None)
    qtbot.addWidget(w)
    w.resize(1280, 800)
    w.show()
    qtbot.waitExposed(w)
    yield w
    w.close()


def test_the_paper_walk_built_from_scratch_with_pointer_and_pen(window, qtbot, tmp_path) -> None:
    s, canvas, panel = window.session, window.canvas, window.panel
    assert s.mode == "draw" and s.rig is None
    # draw: hip, chest, head up from the hip; then two legs from the hip
    c = canvas.rect().center()
    hip, chest, head = (
        QPointF(c.x(), c.y()),
        QPointF(c.x(), c.y() - 100),
        QPointF(c.x(), c.y() - 160),
    )
    legs = [QPointF(c.x() - 50, c.y() + 120), QPointF(c.x() + 50, c.y() + 120)]
    for p in (hip, chest, head):
        click(canvas, p)
    for leg in legs:
        click(canvas, hip)  # select the hip: the next joint links to it
        click(canvas, leg)
    rig = s.rig
    assert rig is not None and len(rig.joints) == 5 and len(rig.links) == 4
    # a loose joint is explained in place, and undo takes it back
    canvas.selected = None
    click(canvas, QPointF(c.x() + 300, c.y() - 200))
    assert s.rig is None and "disconnected" in s.marks()[0].message
    window.undo()
    assert s.rig is not None
    # pick the root: the chest, then back to the hip
    window.root_tool()
    click(canvas, screen_of(window, "up_1"))
    assert s.rig.root == "up_1"
    window.root_tool()
    click(canvas, screen_of(window, "root"))
    assert s.rig.root == "root"
    # pose: pin one foot, drag the other by IK
    window.set_mode("pose")
    click(canvas, screen_of(window, "down_left_1"))
    assert s.state.pinned == {"down_left_1"}
    left_foot, right_foot = s.positions()["down_left_1"], s.positions()["down_right_1"]
    start = screen_of(window, "down_right_1")
    drag(canvas, [start, start + QPointF(30, -20), start + QPointF(60, -40)])
    assert s.positions()["down_left_1"] == pytest.approx(left_foot, abs=1e-3)  # pinned
    goal = canvas.to_rig(start + QPointF(60, -40))
    moved = s.positions()["down_right_1"]
    assert math.dist(moved, goal) < math.dist(right_foot, goal) / 2  # it went
    # bind that pose to the left block, a mirrored one to the right block
    ks = s.key_set
    click(panel, panel.block_centre((0, ks.rows // 2)))
    window.rest_pose()
    click(canvas, screen_of(window, "down_left_1"))  # release the left foot
    click(canvas, screen_of(window, "down_right_1"))  # pin the right one
    start = screen_of(window, "down_left_1")
    drag(canvas, [start, start + QPointF(-30, -20), start + QPointF(-60, -40)])
    click(panel, panel.block_centre((ks.cols - 1, ks.rows // 2)))
    assert len(s.key_set.keys) == 2
    # perform a stroke with the pen over the panel while recording: the legs swing
    window.timeline.layers.selectRow(0)
    s.set_layer(s.layer_name, mask={"down_left_1", "down_right_1"})
    window.timeline.record.click()
    assert s.recording is not None and s.mode == "perform"
    a, b = panel.block_centre((0, ks.rows // 2)), panel.block_centre((ks.cols - 1, ks.rows // 2))
    assert pen(panel, "press", a, 0.6, (10.0, 5.0))
    feet = []
    for i in range(40):
        f = 0.5 - 0.5 * math.cos(i / 6)
        pen(panel, "move", a + (b - a) * f, 0.7)
        qtbot.wait(8)
        feet.append(s.positions(s.shown_pose())["down_right_1"])
    pen(panel, "release", b, 0.0)
    window.timeline.record.click()
    limbs = s.layer(s.layer_name)
    assert s.recording is None and len(limbs.takes) == 1 and len(limbs.takes[0].samples) > 20
    assert np.ptp([f[0] for f in feet]) > 1.0  # the live character followed the pen
    assert limbs.takes[0].samples.tilt_x.max() > 0  # the pen's tilt was kept
    duration = s.show.duration
    # scrub back to the start: the slider moves the playhead and the composed pose follows
    window.timeline.slider.sliderMoved.emit(0)
    assert s.time() == pytest.approx(0.0, abs=1e-6)
    # a second layer: the root dragged across while the limbs play
    window.timeline.add_layer.click()
    mask_editor = window.timeline.layers.cellWidget(1, 1)
    assert isinstance(mask_editor, QLineEdit)
    mask_editor.setText("root_x, root_y")
    mask_editor.editingFinished.emit()
    assert s.layer(s.layer_name).mask == {"root_x", "root_y"}
    window.timeline.record.click()
    root = screen_of(window, "root")
    path = [root + QPointF(6 * i, 0) for i in range(40)]
    mouse(canvas, "press", path[0])
    for p in path[1:]:
        mouse(canvas, "move", p)
        qtbot.wait(8)
    mouse(canvas, "release", path[-1])
    window.timeline.record.click()
    travel = s.layer(s.layer_name)
    assert len(travel.takes) == 1 and travel.takes[0].joint == "root"
    # play from the start: the character travels and its legs swing
    window.timeline.slider.sliderMoved.emit(0)
    window.timeline.play.click()
    xs = []
    for _ in range(20):
        qtbot.wait(15)
        window.frame()
        xs.append(s.shown_pose().x)
    assert xs[-1] > xs[0] and s.show.duration >= duration
    window.timeline._on_pause()
    # save, reopen, compare
    path = tmp_path / "walker.json"
    assert window.save_to(path)
    saved = dumps_show(s.show)
    assert window.open_path(str(path))
    assert dumps_show(window.session.show) == saved == dumps_show(load_show_file(path))


def test_hovering_a_bound_block_previews_its_pose_and_double_click_picks_it(qtbot) -> None:
    w = make_window(load_show("walk"))
    qtbot.addWidget(w)
    w.resize(1280, 800)
    w.show()
    s, panel = w.session, w.panel
    key = s.key_set.keys[0]
    centre = panel.block_centre(key.block)
    mouse(panel, "move", centre, Qt.MouseButton.NoButton)
    assert w.canvas.preview is not None and w.canvas.preview == key.pose
    QApplication.sendEvent(
        panel,
        QMouseEvent(
            QEvent.Type.MouseButtonDblClick,
            centre,
            panel.mapToGlobal(centre),
            LEFT,
            LEFT,
            Qt.KeyboardModifier.NoModifier,
        ),
    )
    assert s.pose == key.pose
    # right-click clears a block; undo brings it back
    click(panel, centre, RIGHT)
    assert s.key_set.key_at(key.block) is None
    w.undo()
    assert s.key_set.key_at(key.block) is not None
    w.close()


def test_the_puppet_mirror_connects_follows_and_stops_on_escape(qtbot) -> None:
    w = make_window(load_show("walk"))
    qtbot.addWidget(w)
    w.show()
    assert w.puppet.connect_output()
    w.timeline.play.click()
    for _ in range(10):
        qtbot.wait(25)
        w.frame()
    out = w.puppet.output
    assert out.frames > 0 and re.match(r"sim \d+ frames \d+ Hz p99", w.puppet.status.text())
    qtbot.keyClick(w, Qt.Key.Key_Escape)
    assert not w.puppet.connected and out.stopped and "stopped" in w.puppet.status.text()
    w.puppet.spec.setCurrentText("link:/dev/nonexistent")
    assert not w.puppet.connect_output() and "cannot" in w.puppet.status.text()
    w.close()


def test_gui_screenshot_renders_the_window_to_a_png(tmp_path) -> None:
    png = tmp_path / "walk.png"
    result = run_cli("gui", "walk", "--screenshot", str(png))
    assert result.returncode == 0, result.stderr
    from PIL import Image

    with Image.open(png) as img:
        assert img.size == (1280, 800)
        colours = img.convert("RGB").getcolors(1 << 20)
    assert len(colours) > 50  # a real drawing, not a blank
    bad = run_cli("gui", "walk", "--screenshot", str(tmp_path / "no" / "such" / "x.png"))
    assert bad.returncode == 1 and "no folder" in bad.stderr
    missing = run_cli("gui", str(tmp_path / "missing.json"), "--screenshot", str(png))
    assert missing.returncode == 1 and "missing.json" in missing.stderr
    assert "Traceback" not in missing.stderr


def test_with_no_display_it_says_so_and_runs_the_headless_demo(tmp_path) -> None:
    env = {
        k: v
        for k, v in os.environ.items()
        if k not in ("DISPLAY", "WAYLAND_DISPLAY", "QT_QPA_PLATFORM")
    }
    out = tmp_path / "out"
    result = subprocess.run(
        [*CLI, "gui", "walk", "--demo-folder", str(out)],
        env=env,
        capture_output=True,
        text=True,
        timeout=300,
        check=False,
    )
    assert result.returncode == 0, result.stderr
    first = result.stderr.splitlines()[0]
    assert first == "penpuppet: no display: running the headless demo instead"
    assert (out / "child-ik.png").exists() and (out / "walk.gif").exists()


def test_bench_measures_the_app(tmp_path) -> None:
    result = run_cli("bench", "--only", "gui", "--quick")
    assert result.returncode == 0, result.stderr
    figures = json.loads(result.stdout)
    assert figures["gui_frame_ms"] > 0 and figures["gui_start_ms"] > 0
    assert figures["gui_hover_pose_ms"] > 0


def test_the_direct_hid_pen_source_drives_the_panel(qtbot) -> None:
    from penpuppet.pen.hid.builder import pen_report, standard_pen
    from penpuppet.pen.hid.sim import SimHid, SimTablet

    w = make_window(load_show("walk"))
    qtbot.addWidget(w)
    w.show()
    ks = w.session.key_set
    # a stroke across the tablet along the row of the keys
    row = ks.keys[0].block[1]
    y = int(32767 * (row + 0.5) / ks.rows)
    stroke = [
        pen_report(2, int(32767 * (0.2 + 0.6 * k / 60)), y, 4000, tip=True) for k in range(60)
    ]
    tablet = SimTablet(b"/dev/hidraw-sim9", 0x1234, 0x5678, standard_pen(max_y=32767), stroke)
    assert w.toggle_hid(True, backend=SimHid([tablet]))
    assert w.session.mode == "perform"
    w.timeline.record.click()
    deadline = time.monotonic() + 10
    while tablet.sent < len(stroke) and time.monotonic() < deadline:
        qtbot.wait(10)
        w.frame()
    for _ in range(30):  # the last samples, then the pen is gone
        qtbot.wait(10)
        w.frame()
    w.timeline.record.click()
    take = w.session.layer(w.session.layer_name).takes[-1]
    xs = take.samples.x
    assert len(xs) > 30 and xs[0] < 0.4 and xs[-1] > 0.6  # the stroke, on the panel
    assert w.session.live is None  # lifted when the samples stopped
    assert not w.toggle_hid(False) and w.hid_pen is None
    missing = make_window(load_show("walk"))
    qtbot.addWidget(missing)
    assert not missing.toggle_hid(True, backend=SimHid([]))  # no tablet: said, not raised
    assert "no pen tablet" in missing.statusBar().currentMessage()
    w.close()
    missing.close()


def test_an_image_on_a_bone_is_drawn_with_it_and_follows_the_pose(qtbot, tmp_path) -> None:
    from PIL import Image

    Image.new("RGB", (60, 16), (255, 0, 0)).save(tmp_path / "arm.png")
    w = make_window(load_show("walk"))
    qtbot.addWidget(w)
    w.resize(1280, 800)
    w.show()
    qtbot.waitExposed(w)
    s, canvas = w.session, w.canvas
    click(canvas, screen_of(w, "hand_l"))  # pose mode: picks the joint (and pins it)
    assert w.skin.joint == "hand_l" and w.skin.attach.isEnabled()
    assert w.skin.attach_image(str(tmp_path / "arm.png"))

    def red_at() -> QPointF:
        image = canvas.grab().toImage()
        reds = [
            (x, y)
            for x in range(0, image.width(), 2)
            for y in range(0, image.height(), 2)
            if image.pixelColor(x, y).red() > 200 and image.pixelColor(x, y).green() < 60
        ]
        assert reds, "the skin is not drawn"
        return QPointF(np.mean([r[0] for r in reds]), np.mean([r[1] for r in reds]))

    elbow, hand = screen_of(w, "elbow_l"), screen_of(w, "hand_l")
    centre = red_at()
    middle = (elbow + hand) / 2
    assert math.dist((centre.x(), centre.y()), (middle.x(), middle.y())) < 6  # on the bone
    w.skin.spins["offset_y"].setValue(20.0)  # moved across the bone, by the panel
    w.skin.spins["offset_y"].editingFinished.emit()
    assert s.skin_of("hand_l").offset[1] == 20.0
    assert math.dist((red_at().x(), red_at().y()), (centre.x(), centre.y())) > 5
    w.undo()
    assert s.skin_of("hand_l").offset[1] == 0.0
    w.close()


def test_the_paper_walk_with_a_mouse_alone_needs_no_typing(window, qtbot) -> None:
    """The issue's newcomer path: draw, two keys, perform the swing, slider back, drag the blue
    root, play. Every step is a click or a drag; no mask or name is typed."""
    s, canvas, panel, tl = window.session, window.canvas, window.panel, window.timeline
    c = canvas.rect().center()
    for dx, dy in ((0, 0), (0, -90), (0, -140)):
        click(canvas, QPointF(c.x() + dx, c.y() + dy))
    for dx in (-45, 45):
        click(canvas, QPointF(c.x(), c.y()))
        click(canvas, QPointF(c.x() + dx, c.y() + 110))
    window.mode_actions["pose"].trigger()
    ks = s.key_set
    for block, dx in (((0, 2), -50), ((ks.cols - 1, 2), 50)):
        window.rest_pose()
        for foot, sign in (("down_left_1", 1), ("down_right_1", -1)):
            p = screen_of(window, foot)
            drag(canvas, [p, p + QPointF(sign * dx / 2, -10), p + QPointF(sign * dx, -25)])
        click(panel, panel.block_centre(block))
    assert len(s.key_set.keys) == 2
    tl.record.click()
    a, b = panel.block_centre((0, 2)), panel.block_centre((ks.cols - 1, 2))
    mouse(panel, "press", a)
    for i in range(30):
        mouse(panel, "move", a + (b - a) * (0.5 - 0.5 * math.cos(i / 4)))
        qtbot.wait(8)
    mouse(panel, "release", b)
    tl.record.click()
    tl.slider.sliderMoved.emit(0)
    tl.record.click()
    root = screen_of(window, "root")
    mouse(canvas, "press", root)
    for i in range(1, 30):
        mouse(canvas, "move", root + QPointF(5 * i, 0))
        qtbot.wait(8)
    mouse(canvas, "release", root + QPointF(150, 0))
    tl.record.click()
    names = [layer.name for layer in s.state.layers]
    assert names == ["limbs", "travel"]
    assert s.layer("travel").mask == {"root_x", "root_y"}
    # the channels the two keys differ in
    assert s.layer("limbs").mask <= {"down_left_1", "down_right_1"}
    show = s.show
    end = show.duration
    start_pose, end_pose = show.composer.pose_at(0.0), show.composer.pose_at(end)
    dragged = canvas.to_rig(root + QPointF(145, 0))[0] - canvas.to_rig(root)[0]
    assert end_pose.x - start_pose.x == pytest.approx(dragged, rel=0.1)  # it travelled...
    legs = [show.composer.pose_at(t).angles[3] for t in np.linspace(0, end, 20)]
    assert np.ptp(legs) > 0.2  # ...swinging its legs


def test_dragging_a_joint_onto_another_links_them_and_moves_nothing(window) -> None:
    s, canvas = window.session, window.canvas
    c = canvas.rect().center()
    a, b = QPointF(c.x(), c.y()), QPointF(c.x() + 120, c.y())
    click(canvas, a)
    canvas.selected = None
    click(canvas, b)  # two loose joints
    depth = len(s.undo_stack)
    before = s.positions()
    drag(canvas, [a, a + QPointF(40, 0), a + QPointF(90, 0), b + QPointF(2, 1)])
    assert s.state.drawing.links == (("root", "right_1"),) and s.positions() == before
    assert len(s.undo_stack) == depth + 1  # one edit
    drag(canvas, [b, b + QPointF(0, 40), b + QPointF(0, 80)])  # into empty canvas: a move
    assert s.positions()["right_1"][1] < before["right_1"][1] and len(s.undo_stack) == depth + 2
    mouse(canvas, "press", a, Qt.MouseButton.MiddleButton)  # other buttons do nothing
    assert not s.dragging and s.undo()


def test_a_double_click_takes_the_keys_pose_back_not_the_edited_one(qtbot) -> None:
    w = make_window(load_show("walk"))
    qtbot.addWidget(w)
    w.show()
    s, panel = w.session, w.panel
    key = s.key_set.keys[1]
    s.drag_joint("hand_r", (30.0, 10.0))  # an edited pose unlike the key's
    centre = panel.block_centre(key.block)
    mouse(panel, "press", centre)  # as Qt delivers it: press, release, double-click, release
    mouse(panel, "release", centre)
    QApplication.sendEvent(
        panel,
        QMouseEvent(
            QEvent.Type.MouseButtonDblClick,
            centre,
            panel.mapToGlobal(centre),
            LEFT,
            LEFT,
            Qt.KeyboardModifier.NoModifier,
        ),
    )
    mouse(panel, "release", centre)
    assert s.key_set.key_at(key.block).pose == key.pose and s.pose == key.pose
    w.close()


def test_the_puppet_stops_when_the_character_changes_under_it(qtbot) -> None:
    w = make_window(load_show("walk"))
    qtbot.addWidget(w)
    w.show()
    assert w.puppet.connect_output()
    w._last_send = 0.0
    w.frame()
    assert w.puppet.output.frames == 1
    w.session.rename_joint("knee_l", "left_knee")  # a rename: the same servo, it goes on
    w._last_send = 0.0
    w.frame()
    assert w.puppet.connected and w.puppet.output.frames == 2
    w.session.remove_joint("head")
    w._last_send = 0.0
    w.frame()
    assert not w.puppet.connected and "character changed" in w.statusBar().currentMessage()
    w.close()


def test_editors_keep_their_values_and_leaving_a_field_edits_nothing(qtbot, tmp_path) -> None:
    from PIL import Image

    w = make_window(load_show("walk"))
    qtbot.addWidget(w)
    w.show()
    s = w.session
    weight = w.timeline.layers.cellWidget(0, 3)
    weight.setValue(0.7)  # an arrow click: one edit, and the editor stays
    assert s.layer("limbs").weight == pytest.approx(0.7)
    assert w.timeline.layers.cellWidget(0, 3) is weight
    depth = len(s.undo_stack)
    Image.new("RGB", (333, 7), (0, 0, 255)).save(tmp_path / "odd.png")
    click(w.canvas, screen_of(w, "hand_l"))
    assert w.skin.attach_image(str(tmp_path / "odd.png"))
    scale = s.skin_of("hand_l").scale
    for spin in w.skin.spins.values():
        spin.editingFinished.emit()  # focus passes through every field
    assert s.skin_of("hand_l").scale == scale and len(s.undo_stack) == depth + 2  # pin, attach
    w.skin.spins["rotation"].setValue(400.0)  # clamped by the field to the file's range
    w.skin.spins["rotation"].editingFinished.emit()
    assert s.skin_of("hand_l").rotation == 360.0
    w.close()


def test_keys_play_pause_record_and_switch_modes(qtbot) -> None:
    w = make_window(load_show("walk"))
    qtbot.addWidget(w)
    w.show()
    for other in QApplication.topLevelWidgets():  # earlier tests' windows: the keys are ours
        if other is not w and other.isWindow():
            other.close()
    w.windowHandle().requestActivate()
    qtbot.waitUntil(lambda: QApplication.activeWindow() is w, timeout=5000)
    w.canvas.setFocus()
    s = w.session
    qtbot.keyClick(w.canvas, Qt.Key.Key_Space)
    assert s.transport.playing and s.mode == "perform" and w.mode_actions["perform"].isChecked()
    qtbot.keyClick(w.canvas, Qt.Key.Key_Space)
    assert not s.transport.playing
    qtbot.keyClick(w.canvas, Qt.Key.Key_R)
    assert s.recording is not None
    qtbot.keyClick(w.canvas, Qt.Key.Key_Space)  # ends the recording
    assert s.recording is None
    qtbot.keyClick(w.canvas, Qt.Key.Key_D)
    assert s.mode == "draw" and w.mode_actions["draw"].isChecked()
    w.close()


def test_a_layer_is_removed_and_undo_brings_it_back(qtbot) -> None:
    w = make_window(load_show("walk"))
    qtbot.addWidget(w)
    w.show()
    s = w.session
    w.timeline.layers.selectRow(1)
    assert s.layer_name == "travel"
    w.timeline.remove_layer.click()
    assert [x.name for x in s.state.layers] == ["limbs"]
    assert w.timeline.layers.rowCount() == 1
    w.undo()
    assert [x.name for x in s.state.layers] == ["limbs", "travel"]
    assert w.timeline.layers.rowCount() == 2
    w.close()


@pytest.mark.parametrize("sig", ["SIGTERM", "SIGINT"])
def test_the_app_stops_cleanly_on_a_signal(sig) -> None:
    import signal

    proc = subprocess.Popen(
        [*CLI, "gui", "walk"],
        env={**os.environ, "QT_QPA_PLATFORM": "offscreen"},
        stderr=subprocess.PIPE,
        text=True,
    )
    time.sleep(2.0)  # up and running (the puppet connected, the frame timer ticking)
    assert proc.poll() is None
    proc.send_signal(getattr(signal, sig))
    try:
        code = proc.wait(timeout=20)
    except subprocess.TimeoutExpired:
        proc.kill()
        raise AssertionError(f"{sig} did not stop the app") from None
    err = proc.stderr.read()
    assert code == 130 and "Traceback" not in err, err


def test_the_app_exports_the_show_and_a_cancel_leaves_nothing(qtbot, tmp_path, monkeypatch) -> None:
    from PIL import Image
    from PySide6.QtWidgets import QProgressDialog

    w = make_window(load_show("walk"))
    qtbot.addWidget(w)
    w.show()
    gif = tmp_path / "walk.gif"
    assert w.export_to(str(gif), (160, 90))
    with Image.open(gif) as img:
        assert img.n_frames == 101 and img.size == (160, 90)  # 4 s at 25 fps
    assert w.export_to(str(tmp_path / "walk.csv"))
    assert (tmp_path / "walk.csv").read_text().startswith("t,")
    assert not w.export_to(str(tmp_path / "walk.avi"))
    # cancelled half way: no file, no temporary left
    monkeypatch.setattr(QProgressDialog, "wasCanceled", lambda self: self.value() >= 50)
    assert not w.export_to(str(tmp_path / "cut.gif"), (160, 90))
    assert "cancelled" in w.statusBar().currentMessage()
    assert sorted(p.name for p in tmp_path.iterdir()) == ["walk.csv", "walk.gif"]
    w.close()


def test_a_character_from_the_library_opens_ready_to_pose_and_perform(qtbot) -> None:
    w = make_window(None)
    qtbot.addWidget(w)
    w.show()
    index = w.library.findText("character: dog")
    assert index > 0
    w._on_library(index)
    s = w.session
    assert s.rig.name == "dog" and [x.name for x in s.state.layers] == ["limbs"]
    assert s.mode == "pose" and s.key_set.keys == ()
    w.close()


def test_a_right_click_on_a_link_removes_it_and_undo_puts_it_back(window) -> None:
    s, canvas = window.session, window.canvas
    c = canvas.rect().center()
    click(canvas, QPointF(c.x(), c.y()))
    click(canvas, QPointF(c.x() + 100, c.y()))
    assert s.state.drawing.links == (("root", "right_1"),)
    click(canvas, QPointF(c.x() + 50, c.y() + 3), RIGHT)  # on the line, between the joints
    assert s.state.drawing.links == () and len(s.state.drawing.joints) == 2
    window.undo()
    assert s.state.drawing.links == (("root", "right_1"),)
    click(canvas, QPointF(c.x() + 50, c.y() + 60), RIGHT)  # away from it: nothing
    assert s.state.drawing.links == (("root", "right_1"),)


def test_the_canvas_loads_skins_as_the_exports_do_no_external_files(tmp_path, qtbot) -> None:
    # issue 11: QImage(path) followed an SVG skin's external references (and text aborts
    # without fonts); the canvas now loads through render.load_skin_image
    from PIL import Image

    secret = tmp_path / "secret.png"
    Image.new("RGB", (8, 8), (0, 255, 0)).save(secret)
    (tmp_path / "peek.svg").write_text(
        '<svg xmlns="http://www.w3.org/2000/svg" xmlns:xlink="http://www.w3.org/1999/xlink" '
        f'width="8" height="8"><image xlink:href="file://{secret}" width="8" height="8"/></svg>'
    )
    (tmp_path / "ok.svg").write_text(
        '<svg xmlns="http://www.w3.org/2000/svg" width="10" height="4">'
        '<rect width="10" height="4" fill="#ff0000"/></svg>'
    )
    w = make_window(load_show("walk"))
    qtbot.addWidget(w)
    assert w.canvas.image(str(tmp_path / "peek.svg")).isNull()
    ok = w.canvas.image(str(tmp_path / "ok.svg"))
    assert not ok.isNull() and (ok.width(), ok.height()) == (10, 4)
    assert ok.pixelColor(5, 2).red() > 200 and ok.pixelColor(5, 2).green() < 60
    w.close()
