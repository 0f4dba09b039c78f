"""The canvas as a user meets it (offscreen, driven through QTest): a camera that moves only
when asked, a drawing tool that says what a click does, names shown and changed in place, and
skins placed along their bones with handles."""

from __future__ import annotations

import math
import os

import numpy as np
import pytest

os.environ.setdefault("QT_QPA_PLATFORM", "offscreen")
pytest.importorskip("PySide6")
pytest.importorskip("pytestqt")

from PySide6.QtCore import QEvent, QPoint, QPointF, Qt
from PySide6.QtGui import QColor, QInputDevice, QPointingDevice, QTabletEvent, QWheelEvent
from PySide6.QtWidgets import QApplication

from penpuppet.gui.canvas_paint import (
    HINT,
    INK,
    PROBLEM,
    SELECTED,
    caption,
    caption_at,
    draw_hint,
)
from penpuppet.gui.window import MainWindow, make_window
from penpuppet.show.files import load_show

LEFT, MIDDLE = Qt.MouseButton.LeftButton, Qt.MouseButton.MiddleButton


@pytest.fixture(autouse=True)
def no_questions(monkeypatch, tmp_path):
    monkeypatch.setattr(MainWindow, "ask", lambda self, title, text, buttons: "Discard")
    monkeypatch.setenv("XDG_STATE_HOME", str(tmp_path / "state"))


def open_window(qtbot, show=None) -> MainWindow:
    w = make_window(show)
    qtbot.addWidget(w)
    w.resize(1280, 800)
    w.show()
    qtbot.waitExposed(w)
    for other in QApplication.topLevelWidgets():  # earlier tests' windows: the keys are ours
        if other is not w and other.isWindow():
            other.close()
    w.windowHandle().requestActivate()
    qtbot.waitUntil(lambda: QApplication.activeWindow() is w, timeout=5000)
    w.canvas.setFocus()
    return w


def at(p: QPointF) -> QPoint:
    return QPoint(round(p.x()), round(p.y()))


def joint_on_screen(w: MainWindow, joint: str) -> QPoint:
    return at(w.canvas.to_screen(*w.canvas.positions()[joint]))


def drag(qtbot, widget, points: list[QPoint], button=LEFT) -> None:
    qtbot.mousePress(widget, button, pos=points[0])
    for p in points[1:]:
        qtbot.mouseMove(widget, p)
    qtbot.mouseRelease(widget, button, pos=points[-1])


def colours(w: MainWindow) -> list[QColor]:
    image = w.canvas.grab().toImage()
    return [
        image.pixelColor(x, y)
        for x in range(0, image.width(), 2)
        for y in range(0, image.height(), 2)
    ]


def near(c: QColor, ref: QColor, tol: int = 30) -> bool:
    return (
        max(abs(c.red() - ref.red()), abs(c.green() - ref.green()), abs(c.blue() - ref.blue()))
        <= tol
    )


# -- the camera ----------------------------------------------------------------------------------


def test_the_view_stays_put_across_every_mode_change(qtbot) -> None:
    w = open_window(qtbot, load_show("walk"))
    s, canvas = w.session, w.canvas
    view = canvas.view.transform
    rig_box = [canvas.to_screen(*p) for p in canvas.positions().values()]
    assert all(0 <= p.x() <= canvas.width() and 0 <= p.y() <= canvas.height() for p in rig_box)
    steps = [
        lambda: qtbot.keyClick(canvas, Qt.Key.Key_F),  # perform
        lambda: qtbot.keyClick(canvas, Qt.Key.Key_P),  # pose
        lambda: qtbot.keyClick(canvas, Qt.Key.Key_D),  # draw
        lambda: w.set_mode("perform"),
        lambda: qtbot.keyClick(canvas, Qt.Key.Key_Space),  # play
        lambda: qtbot.keyClick(canvas, Qt.Key.Key_Space),  # pause
        lambda: qtbot.keyClick(canvas, Qt.Key.Key_R),  # record
        lambda: qtbot.keyClick(canvas, Qt.Key.Key_R),  # and stop
        lambda: w.mode_actions["pose"].trigger(),
        lambda: w.timeline.play.click(),
        lambda: w.timeline._on_pause(),
        lambda: w.mode_actions["draw"].trigger(),
        lambda: w.mode_actions["perform"].trigger(),
    ]
    modes = set()
    for step in steps:
        step()
        w.frame()
        modes.add(s.mode)
        assert canvas.view.transform == view
    assert modes == {"draw", "pose", "perform"}
    # a second layer that moves the root: the figure stays on the canvas when it plays,
    # because Fit frames everywhere the show takes it
    for t in np.linspace(0.0, s.show.duration, 9):
        s.seek(float(t))
        for x, y in canvas.positions().values():
            p = canvas.to_screen(x, y)
            assert 0 <= p.x() <= canvas.width() and 0 <= p.y() <= canvas.height()
    w.close()


def test_the_wheel_zooms_about_the_pointer_and_panning_moves_the_picture(qtbot) -> None:
    w = open_window(qtbot, load_show("walk"))
    canvas = w.canvas
    view = canvas.view.transform
    cursor = QPointF(canvas.width() * 0.3, canvas.height() * 0.6)
    under = canvas.to_rig(cursor)
    for notches in (1, 1, -3, 2):
        event = QWheelEvent(
            cursor,
            canvas.mapToGlobal(cursor),
            QPoint(0, 0),
            QPoint(0, 120 * notches),
            Qt.MouseButton.NoButton,
            Qt.KeyboardModifier.NoModifier,
            Qt.ScrollPhase.NoScrollPhase,
            False,
        )
        QApplication.sendEvent(canvas, event)
        assert canvas.to_rig(cursor) == pytest.approx(under, abs=1e-6)  # it stays under it
    assert canvas.view.scale == pytest.approx(view[2] * 1.25, rel=1e-6)  # four notches net one
    # the middle button drags the picture along with the pointer
    joint = canvas.positions()["head"]
    before = canvas.to_screen(*joint)
    drag(qtbot, canvas, [QPoint(400, 300), QPoint(430, 310), QPoint(460, 340)], MIDDLE)
    after = canvas.to_screen(*canvas.positions()["head"])
    assert (after.x() - before.x(), after.y() - before.y()) == pytest.approx((60, 40))
    assert not w.session.dragging and w.session.undo_stack == []  # nothing edited
    # Space held: a left drag pans too, and nothing plays
    qtbot.keyPress(canvas, Qt.Key.Key_Space)
    drag(qtbot, canvas, [QPoint(300, 300), QPoint(280, 300), QPoint(250, 290)])
    qtbot.keyRelease(canvas, Qt.Key.Key_Space)
    again = canvas.to_screen(*canvas.positions()["head"])
    assert (again.x() - after.x(), again.y() - after.y()) == pytest.approx((-50, -10))
    assert not w.session.transport.playing and w.session.undo_stack == []
    # Home fits again, as it did on opening
    qtbot.keyClick(canvas, Qt.Key.Key_Home)
    assert canvas.view.transform == pytest.approx(view)
    w.close()


def test_zoom_keys_and_the_view_menu_zoom_about_the_middle(qtbot) -> None:
    from penpuppet.gui.help import KEYS, keys_html

    w = open_window(qtbot, load_show("walk"))
    canvas = w.canvas
    fitted = canvas.view.transform
    middle = QPointF(canvas.width() / 2, canvas.height() / 2)
    under = canvas.to_rig(middle)
    view_menu = [a.text() for a in w.view_menu.actions()]
    assert {"Zoom in", "Zoom out", "Fit"} <= set(view_menu)
    zoom_in, zoom_out = w.zoom_actions
    assert "(+)" in zoom_in.toolTip() and "(-)" in zoom_out.toolTip()
    assert w.view_menu.toolTipsVisible()
    qtbot.keyClick(canvas, Qt.Key.Key_Plus)
    assert canvas.view.scale == pytest.approx(fitted[2] * 1.25)
    qtbot.keyClick(canvas, Qt.Key.Key_Equal)  # "+" without Shift
    qtbot.keyClick(canvas, Qt.Key.Key_Plus, Qt.KeyboardModifier.ControlModifier)
    assert canvas.view.scale == pytest.approx(fitted[2] * 1.25**3)
    assert canvas.to_rig(middle) == pytest.approx(under, abs=1e-6)  # about the middle
    qtbot.keyClick(canvas, Qt.Key.Key_Minus)
    zoom_out.trigger()  # the menu's entry
    assert canvas.view.scale == pytest.approx(fitted[2] * 1.25)
    w.set_mode("draw")  # modes leave the zoom as it is
    assert canvas.view.scale == pytest.approx(fitted[2] * 1.25)
    qtbot.keyClick(canvas, getattr(Qt.Key, f"Key_{KEYS['fit'][0]}"))
    assert canvas.view.transform == pytest.approx(fitted)
    # a text field keeps its "-": typing a negative number is not a zoom
    field = w.timeline.layers.cellWidget(0, 1)
    field.setFocus()
    qtbot.waitUntil(field.hasFocus, timeout=2000)
    qtbot.keyClick(field, Qt.Key.Key_Minus)
    assert canvas.view.transform == pytest.approx(fitted) and "-" in field.text()
    assert "Zoom in" in keys_html() and "+" in keys_html()
    w.close()


# -- drawing -------------------------------------------------------------------------------------


def test_the_paper_walk_skeleton_built_with_the_mouse_alone(qtbot) -> None:
    walk = load_show("walk").rig
    w = open_window(qtbot)
    s, canvas = w.session, w.canvas
    assert s.mode == "draw"
    c = canvas.rect().center()

    def spot(name: str) -> QPoint:  # where the walk has the joint, drawn 2.5 px a unit
        j = walk.joints[walk.index[name]]
        return QPoint(round(c.x() + 2.5 * j.x), round(c.y() - 2.5 * (j.y + 52)))

    def click(name: str) -> None:
        qtbot.mouseClick(canvas, LEFT, pos=spot(name))

    # neck then head: the first joint starts a chain
    click("neck")
    click("head")
    # a click on a joint goes on from it: the arms hang from the shoulders
    click("neck")
    for name in ("shoulders", "elbow_l", "hand_l"):
        click(name)
    click("shoulders")
    for name in ("elbow_r", "hand_r"):
        click(name)
    click("neck")
    # before the click, a rubber band shows the link it makes
    qtbot.mouseMove(canvas, spot("pelvis"))
    assert canvas.band() == ("root", QPointF(spot("pelvis")))  # from the neck
    for name in ("pelvis", "knee_l", "foot_l"):
        click(name)
    # Esc: the next joints stand alone; then dragged joint to joint, they are linked
    qtbot.keyClick(canvas, Qt.Key.Key_Escape)
    assert canvas.band() == (None, None)
    click("knee_r")
    click("foot_r")
    assert len(s.state.drawing.links) == 9
    drag(qtbot, canvas, [spot("pelvis"), spot("pelvis") + QPoint(8, -20), spot("knee_r")])
    drag(qtbot, canvas, [spot("knee_r"), spot("knee_r") + QPoint(0, -30), spot("foot_r")])
    rig = s.rig
    assert rig is not None and rig.root == rig.joints[0].name
    assert rig.parent == walk.parent  # the walk's tree, joint for joint
    x0, y0 = rig.joints[0].x, rig.joints[0].y
    drawn = [(j.x - x0, j.y - y0) for j in rig.joints]
    scale = drawn[1][1] / walk.joints[1].y
    for (x, y), theirs in zip(drawn, walk.joints, strict=True):  # where they were clicked
        assert (x, y) == pytest.approx((scale * theirs.x, scale * theirs.y), abs=0.5)
    # named in place: double-click, type, Enter
    for mine, theirs in zip(rig.joints, walk.joints, strict=True):
        qtbot.mouseDClick(canvas, LEFT, pos=joint_on_screen(w, mine.name))
        editor = canvas._editor
        assert editor is not None and editor.text() == mine.name and editor.hasSelectedText()
        qtbot.keyClicks(editor, theirs.name)
        qtbot.keyClick(editor, Qt.Key.Key_Return)
    assert s.rig.joint_names == walk.joint_names and s.rig.root == "neck"
    assert sorted(map(sorted, s.rig.links)) == sorted(map(sorted, walk.links))
    w.close()


def test_eight_clicks_after_esc_place_eight_joints_on_their_own(qtbot) -> None:
    w = open_window(qtbot)
    s, canvas = w.session, w.canvas
    c = canvas.rect().center()
    qtbot.mouseClick(canvas, LEFT, pos=c)
    qtbot.mouseClick(canvas, LEFT, pos=c + QPoint(60, 0))  # a chain of two
    assert len(s.state.drawing.links) == 1
    qtbot.keyClick(canvas, Qt.Key.Key_Escape)
    assert canvas.selected is None
    for k in range(8):
        qtbot.mouseClick(canvas, LEFT, pos=c + QPoint(-200 + 50 * k, 60 * (k % 2) - 150))
    assert len(s.state.drawing.joints) == 10 and len(s.state.drawing.links) == 1
    w.close()


def test_an_empty_canvas_explains_the_drawing_tool_in_neutral_words(qtbot) -> None:
    w = open_window(qtbot)
    drawn = colours(w)
    hint = [c for c in drawn if near(c, HINT, 40) and c != QColor(Qt.GlobalColor.white)]
    assert len(hint) > 200  # the words in the middle
    assert not [c for c in drawn if near(c, PROBLEM, 40)]  # not red: nothing is wrong
    qtbot.mouseClick(w.canvas, LEFT, pos=w.canvas.rect().center())
    assert "linked to root" in draw_hint(w.canvas)  # what the next click does, at the foot
    w.close()


def test_names_show_on_hover_and_beside_the_selected_joint(qtbot) -> None:
    w = open_window(qtbot, load_show("walk"))
    canvas = w.canvas
    w.set_mode("pose")
    plain = canvas.grab().toImage()
    qtbot.mouseMove(canvas, joint_on_screen(w, "knee_l"))
    assert canvas.hover == "knee_l"
    hovered = canvas.grab().toImage()
    knee = joint_on_screen(w, "knee_l")
    changed = [
        (x, y)
        for x in range(knee.x(), min(knee.x() + 90, canvas.width()))
        for y in range(max(0, knee.y() - 45), knee.y())
        if hovered.pixelColor(x, y) != plain.pixelColor(x, y)
    ]
    assert len(changed) > 40  # its name, up and to the right of it
    qtbot.mouseClick(canvas, LEFT, pos=joint_on_screen(w, "pelvis"))
    qtbot.mouseMove(canvas, QPoint(5, 5))  # away: the selected joint keeps its name shown
    assert canvas.hover is None and canvas.selected == "pelvis"
    image = canvas.grab().toImage()
    pelvis = joint_on_screen(w, "pelvis")
    green = [
        (x, y)
        for x in range(pelvis.x(), min(pelvis.x() + 90, canvas.width()))
        for y in range(max(0, pelvis.y() - 45), pelvis.y())
        if near(image.pixelColor(x, y), SELECTED, 50)
    ]
    assert len(green) > 20
    w.close()


def test_a_rename_carries_through_masks_takes_skins_and_puppets_and_undoes(qtbot, tmp_path) -> None:
    from PIL import Image

    Image.new("RGB", (20, 60), (255, 0, 0)).save(tmp_path / "shin.png")
    w = open_window(qtbot, load_show("walk"))
    s, canvas = w.session, w.canvas
    s.attach_skin("foot_l", str(tmp_path / "shin.png"), (20, 60))
    before = s.state
    w.set_mode("draw")
    qtbot.mouseDClick(canvas, LEFT, pos=joint_on_screen(w, "knee_l"))
    qtbot.keyClicks(canvas._editor, "knee_left")
    qtbot.keyClick(canvas._editor, Qt.Key.Key_Return)
    assert canvas._editor is None and s.rig is not None and "knee_left" in s.rig.index
    assert "knee_left" in s.layer("limbs").mask and "knee_l" not in s.layer("limbs").mask
    assert s.skin_of("foot_l").link == ("knee_left", "foot_l")
    for puppet in s.state.puppet.values():
        assert "knee_left" in [c.drive for c in puppet.channels]
    assert [k.pose for k in s.key_set.keys] == [k.pose for k in before.key_sets[0].keys]
    # the root too: the travel layer's take drags it by its new name
    qtbot.mouseDClick(canvas, LEFT, pos=joint_on_screen(w, "neck"))
    qtbot.keyClicks(canvas._editor, "torso")
    qtbot.keyClick(canvas._editor, Qt.Key.Key_Return)
    assert s.rig.root == "torso" and s.layer("travel").takes[0].joint == "torso"
    assert s.show.composer.pose_at(2.0) == before.show.composer.pose_at(2.0)  # plays alike
    # a taken name is refused with the reason; Esc leaves the name alone
    qtbot.mouseDClick(canvas, LEFT, pos=joint_on_screen(w, "head"))
    qtbot.keyClicks(canvas._editor, "torso")
    qtbot.keyClick(canvas._editor, Qt.Key.Key_Return)
    assert "head" in s.rig.index and "already" in w.statusBar().currentMessage()
    qtbot.mouseDClick(canvas, LEFT, pos=joint_on_screen(w, "head"))
    qtbot.keyClicks(canvas._editor, "skull")
    qtbot.keyClick(canvas._editor, Qt.Key.Key_Escape)
    assert canvas._editor is None and "head" in s.rig.index
    # saved and read back under the new names; each rename one undo
    path = tmp_path / "renamed.json"
    assert w.save_to(path)
    again = load_show(str(path))
    assert again.rig.root == "torso" and "knee_left" in again.layer("limbs").mask
    w.undo()
    w.undo()
    assert s.rig.joint_names == before.drawing.rig.joint_names
    assert s.layer("limbs").mask == before.layers[0].mask
    w.close()


def tap(widget, p: QPointF) -> None:
    """A pen's tap: down and up at ``p``."""
    pen = QPointingDevice(
        "test pen",
        8,
        QInputDevice.DeviceType.Stylus,
        QPointingDevice.PointerType.Pen,
        QInputDevice.Capability.Position | QInputDevice.Capability.Pressure,
        1,
        2,
    )
    for kind, pressure in ((QEvent.Type.TabletPress, 0.5), (QEvent.Type.TabletRelease, 0.0)):
        held = LEFT if kind == QEvent.Type.TabletPress else Qt.MouseButton.NoButton
        event = QTabletEvent(
            kind, pen, p, widget.mapToGlobal(p), pressure, 0.0, 0.0, 0.0, 0.0, 0.0,
            Qt.KeyboardModifier.NoModifier, LEFT, held,
        )  # fmt: skip
        QApplication.sendEvent(widget, event)


def test_two_pen_taps_on_a_joint_name_it_as_a_double_click_does(qtbot) -> None:
    w = open_window(qtbot, load_show("walk"))
    s, canvas = w.session, w.canvas
    w.set_mode("draw")
    knee = QPointF(joint_on_screen(w, "knee_r"))
    tap(canvas, knee)
    assert canvas.renaming is None and canvas.selected == "knee_r"  # one tap selects
    tap(canvas, knee)
    assert canvas.renaming == "knee_r"
    qtbot.keyClicks(canvas._editor, "knee right")
    tap(canvas, QPointF(5, 5))  # the pen elsewhere: the name is kept (and a joint placed there)
    assert canvas.renaming is None and "knee right" in [j.name for j in s.state.drawing.joints]
    w.close()


def test_the_canvas_says_which_pose_it_shows(qtbot) -> None:
    w = open_window(qtbot, load_show("walk"))
    s, canvas = w.session, w.canvas
    w.set_mode("pose")
    s.seek(1.5)
    assert s.shown_pose() == s.pose and "being edited" in caption(canvas)
    assert caption_at(canvas) is None  # the pose cue says it (it showed through the cue)
    canvas.preview = s.key_set.keys[0].pose  # the pointer over a bound block
    text, y = caption_at(canvas)
    assert "block's pose" in text and y > w.pose_cue.geometry().bottom()  # under the cue
    canvas.preview = None
    w.timeline.play.click()
    assert "the show at" in caption(canvas)
    w.timeline._on_pause()
    w.set_mode("perform")
    s.seek(1.5)
    assert (
        s.shown_pose() == s.show.composer.pose_at(1.5) and caption(canvas) == "the show at 1.50 s"
    )
    image = canvas.grab().toImage()
    words = [
        (x, y)
        for x in range(10, 160)
        for y in range(4, 22)
        if near(image.pixelColor(x, y), HINT, 40)
    ]
    assert len(words) > 30  # written at the top left
    w.close()


# -- skins ---------------------------------------------------------------------------------------


def red_pixels(w: MainWindow) -> np.ndarray:
    image = w.canvas.grab().toImage()
    return np.array(
        [
            (x, y)
            for x in range(0, image.width(), 2)
            for y in range(0, image.height(), 2)
            if image.pixelColor(x, y).red() > 180 and image.pixelColor(x, y).green() < 90
        ],
        dtype=float,
    )


def test_an_upright_image_lies_along_its_bone_sized_to_it(qtbot, tmp_path) -> None:
    from PIL import Image

    Image.new("RGB", (40, 120), (255, 0, 0)).save(tmp_path / "leg.png")  # drawn standing
    w = open_window(qtbot, load_show("walk"))
    s, canvas = w.session, w.canvas
    w.set_mode("pose")
    skin = s.attach_skin("knee_l", str(tmp_path / "leg.png"), (40, 120))
    length = s.rig.lengths[s.rig.index["knee_l"]]
    assert skin.rotation == 90.0 and 120 * skin.scale == pytest.approx(1.2 * length)
    w.skeleton_action.setChecked(False)  # the skin alone
    reds = red_pixels(w)
    assert len(reds) > 50
    hip, knee = canvas.positions()["pelvis"], canvas.positions()["knee_l"]
    a, b = canvas.to_screen(*hip), canvas.to_screen(*knee)
    bone = np.array([b.x() - a.x(), b.y() - a.y()])
    spread = np.cov((reds - reds.mean(axis=0)).T)
    values, vectors = np.linalg.eigh(spread)
    main = vectors[:, np.argmax(values)]
    assert abs(float(main @ bone) / np.linalg.norm(bone)) > 0.97  # along the bone
    extent = float(np.ptp(reds @ main))
    assert extent == pytest.approx(1.2 * np.linalg.norm(bone), rel=0.12)  # as long as it
    middle = np.array([(a.x() + b.x()) / 2, (a.y() + b.y()) / 2])
    assert np.linalg.norm(reds.mean(axis=0) - middle) < 6
    w.close()


def test_a_large_image_drawn_small_is_scaled_smoothly(qtbot, tmp_path) -> None:
    from PIL import Image

    stripes = np.zeros((600, 1800, 3), dtype=np.uint8)
    stripes[:, ::2] = (255, 0, 0)  # one-pixel red and blue stripes
    stripes[:, 1::2] = (0, 0, 255)
    Image.fromarray(stripes).save(tmp_path / "fine.png")
    w = open_window(qtbot, load_show("walk"))
    s = w.session
    w.set_mode("pose")
    s.attach_skin("knee_l", str(tmp_path / "fine.png"), (1800, 600))
    w.skeleton_action.setChecked(False)
    image = w.canvas.grab().toImage()
    inside = [
        image.pixelColor(x, y)
        for x in range(image.width())
        for y in range(image.height())
        if image.pixelColor(x, y).red() > 40
        and image.pixelColor(x, y).blue() > 40
        and image.pixelColor(x, y).green() < 60
    ]
    assert len(inside) > 100  # the stripes averaged into purple, not picked one by one
    pure = [c for c in inside if abs(c.red() - c.blue()) > 150]
    assert len(pure) < 0.1 * len(inside)
    w.close()


def test_a_skins_handles_move_turn_and_scale_it_each_drag_one_edit(qtbot, tmp_path) -> None:
    from PIL import Image

    from penpuppet.gui.skin_handles import skin_box

    Image.new("RGB", (60, 20), (255, 0, 0)).save(tmp_path / "arm.png")
    w = open_window(qtbot, load_show("walk"))
    s, canvas = w.session, w.canvas
    w.set_mode("pose")
    qtbot.mouseClick(canvas, LEFT, pos=joint_on_screen(w, "elbow_l"))  # a middle joint: selected
    assert canvas.selected == "elbow_l"
    s.attach_skin("elbow_l", str(tmp_path / "arm.png"), (60, 20))

    def box():
        return skin_box(canvas.positions(), s.skin_of("elbow_l"), (60, 20), canvas.view.scale)

    depth = len(s.undo_stack)
    pose = s.pose
    centre = at(canvas.to_screen(*box().centre))
    drag(qtbot, canvas, [centre, centre + QPoint(10, 5), centre + QPoint(30, 20)])
    moved = canvas.to_screen(*box().centre)
    assert (moved.x(), moved.y()) == pytest.approx((centre.x() + 30, centre.y() + 20), abs=1.5)
    assert s.pose == pose and len(s.undo_stack) == depth + 1  # the skin moved, not the arm
    scale = s.skin_of("elbow_l").scale
    corner = at(canvas.to_screen(*box().corners[1]))
    middle = canvas.to_screen(*box().centre)
    out = QPoint(
        round(middle.x() + 2 * (corner.x() - middle.x())),
        round(middle.y() + 2 * (corner.y() - middle.y())),
    )
    drag(qtbot, canvas, [corner, (corner + out) / 2, out])
    assert s.skin_of("elbow_l").scale == pytest.approx(2 * scale, rel=0.05)
    assert len(s.undo_stack) == depth + 2
    turn = s.skin_of("elbow_l").rotation
    knob = canvas.to_screen(*box().knob)
    middle = canvas.to_screen(*box().centre)
    r = math.dist((knob.x(), knob.y()), (middle.x(), middle.y()))
    angle = math.atan2(knob.y() - middle.y(), knob.x() - middle.x())
    path = [
        at(QPointF(middle.x() + r * math.cos(angle + a), middle.y() + r * math.sin(angle + a)))
        for a in np.linspace(0.0, math.radians(40), 8)
    ]
    drag(qtbot, canvas, path)
    # 40 degrees clockwise on the screen is 40 degrees less in the rig (y up)
    assert s.skin_of("elbow_l").rotation == pytest.approx(turn - 40, abs=2)
    assert len(s.undo_stack) == depth + 3
    w.undo()
    w.undo()
    w.undo()
    assert s.skin_of("elbow_l").offset == pytest.approx(
        (s.rig.lengths[s.rig.index["elbow_l"]] / 2, 0)
    )
    w.close()


def test_the_view_menu_hides_the_bones_over_the_skins_and_the_export_follows(
    qtbot, tmp_path
) -> None:
    from PIL import Image

    Image.new("RGB", (60, 20), (255, 0, 0)).save(tmp_path / "arm.png")
    w = open_window(qtbot, load_show("walk"))
    s = w.session
    w.set_mode("pose")
    s.attach_skin("hand_l", str(tmp_path / "arm.png"), (60, 20))
    ink = [c for c in colours(w) if near(c, INK, 12)]
    assert len(ink) > 100
    w.skeleton_action.setChecked(False)
    assert not [c for c in colours(w) if near(c, INK, 12)] and len(red_pixels(w)) > 20
    w.set_mode("draw")  # drawing shows the bones whatever the toggle says
    assert [c for c in colours(w) if near(c, INK, 12)]
    gif = tmp_path / "skins.gif"
    assert w.export_to(str(gif), (160, 120))
    with Image.open(gif) as img:
        img.seek(0)
        frame = np.array(img.convert("RGB"), dtype=int)
    dark = (np.abs(frame - np.array(INK.getRgb()[:3])).max(axis=2) < 25).sum()
    red = ((frame[:, :, 0] > 180) & (frame[:, :, 1] < 90)).sum()
    assert red > 10 and dark == 0
    w.close()


def test_the_draw_hint_fits_the_canvas_at_the_smallest_window(qtbot) -> None:
    # seen at 1024x640 on an X server: the hint at the canvas's foot was cut ("rig...")
    from PySide6.QtGui import QFont, QFontMetricsF

    from penpuppet.gui.window import MINIMUM

    w = make_window(None)
    qtbot.addWidget(w)
    w.resize(*MINIMUM)
    w.show()
    qtbot.waitExposed(w)
    canvas = w.canvas
    metrics = QFontMetricsF(QFont(canvas.font().family(), 10))  # as it is painted
    for selected in (None, "down_right_2"):
        canvas.selected = selected
        assert metrics.horizontalAdvance(draw_hint(canvas)) <= canvas.width() - 20
    w.close()
