"""The window itself, offscreen: the layout at the smallest size and on a large screen, the
puppet panel's Connect, STOP and status, the keys and where the focus goes, tooltips, Help (its
five steps followed to the walk), the panel's colours. The headless fallback: test_gui_headless."""

from __future__ import annotations

import math
import os

import pytest

os.environ.setdefault("QT_QPA_PLATFORM", "offscreen")
pytest.importorskip("PySide6")
pytest.importorskip("pytestqt")

from PySide6.QtCore import QPoint, QPointF, QRect, Qt
from PySide6.QtGui import QColor
from PySide6.QtWidgets import QApplication, QLineEdit, QWidget

from penpuppet.gui import palette
from penpuppet.gui.help import KEYS, STEPS
from penpuppet.gui.puppet_panel import status_lines
from penpuppet.gui.window import MINIMUM, MainWindow, make_window
from penpuppet.show.files import load_show


@pytest.fixture(autouse=True)
def no_questions(monkeypatch, tmp_path):
    monkeypatch.setattr(MainWindow, "ask", lambda self, title, text, buttons: "Discard")
    monkeypatch.setenv("XDG_STATE_HOME", str(tmp_path / "state"))


def opened(qtbot, show=None, size=(1280, 800)) -> MainWindow:
    w = make_window(show)
    qtbot.addWidget(w)
    w.resize(*size)
    w.show()
    qtbot.waitExposed(w)
    return w


def active(qtbot, w: MainWindow) -> None:
    """The window has the keyboard (earlier tests' windows closed)."""
    for other in QApplication.topLevelWidgets():
        if other is not w and other.isWindow():
            other.close()
    w.windowHandle().requestActivate()
    qtbot.waitUntil(lambda: QApplication.activeWindow() is w, timeout=5000)


def in_window(w: MainWindow, widget: QWidget) -> QRect:
    return QRect(widget.mapTo(w, QPoint(0, 0)), widget.size())


# -- layout --------------------------------------------------------------------------------------


def named_widgets(w: MainWindow) -> dict[str, QWidget]:
    t, p = w.timeline, w.puppet
    named: dict[str, QWidget] = {
        "menu bar": w.menuBar(),
        "canvas": w.canvas,
        "panel": w.panel,
        "tab bar": w.tabs.tabBar(),
        "output": p.spec,
        "Connect": p.connect_button,
        "puppet status": p.status,
        "STOP": p.stop_button,
        "Record": t.record,
        "Play": t.play,
        "Pause": t.pause,
        "slider": t.slider,
        "layers": t.layers,
        "status bar": w.statusBar(),
    }
    bar = w.toolbar
    for a in bar.actions():
        if not a.isSeparator():
            widget = bar.widgetForAction(a)
            named[f"toolbar {a.text() or widget.__class__.__name__}"] = widget
    return named


@pytest.mark.parametrize("size", [MINIMUM, (1920, 1080)])
def test_nothing_overlaps_and_everything_is_inside_the_window(qtbot, size) -> None:
    w = opened(qtbot, load_show("walk"), size)
    QApplication.processEvents()
    assert (w.width(), w.height()) == size  # the layout's minimum fits the smallest window
    whole = w.rect()
    rects = {}
    for name, widget in named_widgets(w).items():
        assert widget.isVisible(), f"{name} is hidden (the toolbar overflowed?)"
        r = in_window(w, widget)
        assert whole.contains(r), f"{name} {r} is outside the window {whole}"
        assert r.width() > 0 and r.height() > 0, name
        rects[name] = r
    assert not w.toolbar.findChild(QWidget, "qt_toolbar_ext_button").isVisible()  # no »
    names = list(rects)
    widgets = named_widgets(w)
    for i, a in enumerate(names):
        for b in names[i + 1 :]:
            if widgets[a].isAncestorOf(widgets[b]) or widgets[b].isAncestorOf(widgets[a]):
                continue  # STOP in its holder on the toolbar
            overlap = rects[a].intersected(rects[b])
            assert overlap.isEmpty(), f"{a} {rects[a]} overlaps {b} {rects[b]}"
    w.close()


def test_the_window_cannot_be_made_smaller_than_its_minimum(qtbot) -> None:
    w = opened(qtbot, load_show("walk"))
    w.resize(800, 500)
    QApplication.processEvents()
    assert (w.width(), w.height()) == MINIMUM
    w.close()


def test_a_large_screen_gives_the_canvas_and_the_timeline_the_room(qtbot) -> None:
    small = opened(qtbot, load_show("walk"), MINIMUM)
    big = opened(qtbot, load_show("walk"), (1920, 1080))
    QApplication.processEvents()
    assert big.canvas.width() > 2.5 * big.panel.width()  # the canvas is the work area
    assert big.timeline.height() > small.timeline.height() + 100  # more layer rows shown
    assert big.tabs.height() >= small.tabs.height()
    assert big.puppet.stop_button.height() < 0.06 * big.height()  # prominent, proportionate
    small.close()
    big.close()


# -- the puppet panel ----------------------------------------------------------------------------


def said(p) -> str:
    """The puppet's status as one line (the label breaks it between values)."""
    return p.status.text().replace("\n", " ")


def draw_three_joints(w: MainWindow) -> None:
    s = w.session
    a = s.add_joint(0.0, 0.0)
    b = s.add_joint(0.0, -50.0, a)
    s.add_joint(30.0, -80.0, b)
    w.on_changed()


def test_connect_waits_for_a_new_character_and_goes_through_once_it_can_pose(qtbot) -> None:
    w = opened(qtbot)
    p = w.puppet
    assert not p.stop_button.isEnabled() and not w.stop_key.isEnabled()
    assert "nothing is connected" in p.stop_button.toolTip()
    assert not p.connect_output(wait_in_draw=True)  # as the app's start does
    assert p.waiting and "a character to pose" in said(p)
    assert p.connect_button.text() == "Cancel" and not p.stop_button.isEnabled()
    draw_three_joints(w)
    assert w.session.show is not None and not p.connected  # still drawing
    assert "Pose or Perform" in said(p)
    w.set_mode("pose")
    assert p.connected and "sim: connected" in said(p)
    assert p.stop_button.isEnabled() and w.stop_key.isEnabled()
    assert p.connect_button.text() == "Connect"
    w.close()


def test_the_connect_button_connects_a_newly_drawn_character_at_once(qtbot) -> None:
    w = opened(qtbot)
    p = w.puppet
    p.connect_button.click()  # nothing drawn: it waits and says for what
    assert not p.connected and p.waiting and "character" in said(p)
    p.connect_button.click()  # Cancel
    assert not p.waiting and "called off" in said(p)
    draw_three_joints(w)
    assert not p.connected  # called off: drawing does not connect
    p.connect_button.click()  # in Draw, on a valid character: now
    assert p.connected and w.session.mode == "draw"
    w.close()


def test_stop_is_disabled_with_a_reason_and_esc_stops_while_connected(qtbot) -> None:
    w = opened(qtbot, load_show("walk"))
    active(qtbot, w)
    p = w.puppet
    assert not p.stop_button.isEnabled()
    assert p.connect_output()
    out = p.output
    assert p.stop_button.isEnabled() and "Esc" in p.stop_button.toolTip()
    qtbot.keyClick(w.canvas, Qt.Key.Key_Escape)
    assert not p.connected and out.stopped and "stopped" in said(p)
    assert not p.stop_button.isEnabled() and not w.stop_key.isEnabled()
    assert "nothing is connected" in p.stop_button.toolTip()
    assert palette.ERROR not in p.status.styleSheet()  # a stop asked for is no error
    p.spec.setCurrentText("link:/dev/nonexistent")
    assert not p.connect_output() and "cannot connect" in said(p)
    assert palette.ERROR in p.status.styleSheet()  # an error: the one red
    p.spec.setCurrentText("sim")
    assert p.connect_output() and palette.ERROR not in p.status.styleSheet()
    w.close()


def test_status_lines_break_between_values_only() -> None:
    text = (
        "pca9685: running, 143 frames  40.7 Hz (p99 period error 10.52 ms), 12 channels; "
        "app  50 poses/s, send p99  0.05 ms, 0 errors"
    )

    def pieces(line: str) -> list[str]:
        return [v.strip(" ,;") for v in line.replace(";", ",").replace(" (", ", (").split(", ")]

    values = pieces(text)
    for width in range(28, 90):  # the longest value fits: lines hold whole values
        lines = status_lines(text, width)
        assert " ".join(lines) == text
        for line in lines:
            assert len(line) <= width
            assert all(piece in values for piece in pieces(line)), (width, line)
    prose = "cannot connect: cannot open sim: [Errno 2] could not open port sim"
    lines = status_lines(prose, 20)  # prose longer than a line: between words
    assert " ".join(lines) == prose and all(len(line) <= 20 for line in lines)
    sim = "sim: 21 frames  50.0 Hz root=(0.0,0.0) head= +90.0 hand_l= +18.0 hand_r= -19.0"
    lines = status_lines(sim, 20)  # the simulated puppet's angles: each name with its value
    assert not any(line.rstrip().endswith("=") for line in lines)
    assert any(line.startswith("hand_l=\u00a0+18.0") for line in lines)
    # seen on Xvfb at 1024x640: "... p99 22.28" on one line and "ms, 7 channels" on the next
    sim = "sim 338 frames 27 Hz p99 22.28 ms, 7 channels, up_2 +0.0°, down_left_2 +28.6°"
    lines = [line.replace("\u00a0", " ") for line in status_lines(sim, 32)]
    assert any("p99 22.28 ms" in line for line in lines) and all(len(x) <= 32 for x in lines)
    assert any("338 frames" in line for line in lines) and any("27 Hz" in x for x in lines)


def test_the_puppet_status_fits_its_label_at_the_smallest_window(qtbot) -> None:
    w = opened(qtbot, load_show("walk"), MINIMUM)
    QApplication.processEvents()
    p = w.puppet
    p.spec.setCurrentText("pca9685:sim")
    assert p.connect_output()
    for _ in range(5):
        p.send(w.session.shown_pose())
    p.refresh()
    metrics = p.status.fontMetrics()
    lines = p.status.text().split("\n")
    assert len(lines) >= 2 and "pca9685" in lines[0]
    for line in lines:
        assert metrics.horizontalAdvance(line) <= p.status.contentsRect().width(), line
    assert metrics.lineSpacing() * len(lines) <= p.status.height() + metrics.leading()
    p.stop()
    w.close()


# -- keys, focus, tooltips, help -----------------------------------------------------------------


def test_enter_or_esc_in_a_text_field_gives_the_keys_back(qtbot) -> None:
    w = opened(qtbot, load_show("walk"))
    active(qtbot, w)
    s = w.session
    edit = w.puppet.spec.lineEdit()
    assert isinstance(edit, QLineEdit)
    w.tabs.setCurrentIndex(0)
    edit.setFocus()
    qtbot.waitUntil(lambda: QApplication.focusWidget() in (edit, w.puppet.spec), timeout=2000)
    edit.selectAll()
    qtbot.keyClicks(edit, "pdx")  # typed, not shortcuts
    assert w.puppet.spec.currentText() == "pdx" and s.mode == "pose"
    qtbot.keyClick(edit, Qt.Key.Key_Return)
    qtbot.waitUntil(lambda: w.canvas.hasFocus(), timeout=2000)
    qtbot.keyClick(w.canvas, Qt.Key.Key_D)
    assert s.mode == "draw"
    edit.setFocus()
    qtbot.waitUntil(lambda: QApplication.focusWidget() in (edit, w.puppet.spec), timeout=2000)
    qtbot.keyClick(edit, Qt.Key.Key_Escape)  # nothing connected: Esc is the field's
    qtbot.waitUntil(lambda: w.canvas.hasFocus(), timeout=2000)
    qtbot.keyClick(w.canvas, Qt.Key.Key_E)
    assert s.mode == "perform"
    qtbot.keyClick(w.canvas, Qt.Key.Key_P)
    assert s.mode == "pose"
    w.close()


def test_the_keys_table_is_what_the_keys_do(qtbot) -> None:
    w = opened(qtbot, load_show("walk"))
    active(qtbot, w)
    w.canvas.setFocus()
    s = w.session
    for mode in ("draw", "perform", "pose"):
        qtbot.keyClick(w.canvas, getattr(Qt.Key, f"Key_{KEYS[mode][0]}"))
        assert s.mode == mode
    with qtbot.waitSignal(w.fit_action.triggered, timeout=1000):
        qtbot.keyClick(w.canvas, getattr(Qt.Key, f"Key_{KEYS['fit'][0]}"))
    qtbot.keyClick(w.canvas, getattr(Qt.Key, f"Key_{KEYS['play'][0]}"))
    assert s.transport.playing
    qtbot.keyClick(w.canvas, getattr(Qt.Key, f"Key_{KEYS['play'][0]}"))
    assert not s.transport.playing
    w.close()


def test_tooltips_say_what_a_control_does_and_its_key(qtbot) -> None:
    w = opened(qtbot, load_show("walk"))
    bar = w.toolbar
    for a in bar.actions():
        if a.isSeparator() or not a.text():
            continue
        tip = a.toolTip()
        assert tip and tip.lower() != a.text().lower().rstrip("…"), a.text()
        if not a.shortcut().isEmpty():
            assert f"({a.shortcut().toString()})" in tip, (a.text(), tip)
    for widget in (w.library, w.interpolator, w.puppet.spec, w.puppet.connect_button):
        assert widget.toolTip()
    w.close()


def test_help_shows_the_five_steps_and_the_keys_beside_the_window(qtbot) -> None:
    w = opened(qtbot, load_show("walk"))
    titles = [a.text() for a in w.help_menu.actions()]
    assert titles == ["The walk in five steps", "Keys"]
    w.help_menu.actions()[0].trigger()
    assert w.help is not None and w.help.isVisible() and not w.help.isModal()
    steps = w.help.pages["steps"].toPlainText()
    assert len(STEPS) == 5 and all(title in steps for title, _ in STEPS)
    w.help_menu.actions()[1].trigger()
    keys = w.help.pages["keys"].toPlainText()
    assert all(key in keys and what in keys for key, what in KEYS.values())
    # beside the window, not over the canvas (seen on an X server), where the screen has room
    w.help.close()
    room = w.screen().availableGeometry()
    w.setMinimumSize(200, 200)  # (the offscreen screen is small: a small window leaves room)
    w.resize(300, 300)
    w.move(room.left(), room.top())
    w.help_menu.actions()[0].trigger()
    assert not w.help.frameGeometry().intersects(w.frameGeometry())
    assert w.help.frameGeometry().left() > w.frameGeometry().right()
    w.help.close()
    w.move(room.right() - w.frameGeometry().width(), room.top())
    w.help_menu.actions()[0].trigger()
    assert w.help.frameGeometry().right() < w.frameGeometry().left()  # on its left now
    w.close()


# -- the panel's colours -------------------------------------------------------------------------


def test_candidate_and_bound_blocks_are_outlined_not_flooded(qtbot) -> None:
    w = opened(qtbot, load_show("walk"))
    w.set_mode("perform")
    panel, ks = w.panel, w.session.key_set
    bound = ks.keys[0].block
    free = next(
        (c, r)
        for c in range(ks.cols)
        for r in range(ks.rows)
        if (c, r) not in {k.block for k in ks.keys}
        and abs(c - bound[0]) <= 1
        and abs(r - bound[1]) <= 1
        and (c, r) != bound
    )
    centre = panel.block_centre(bound)
    panel.pen_at = panel.to_panel(centre)  # on the bound block: free neighbours are candidates
    image = panel.grab().toImage()
    rect = panel.block_rect(free).adjusted(3, 3, -3, -3)
    inside = QColor(image.pixel(rect.center().toPoint()))
    edge = QColor(image.pixel(QPoint(int(rect.center().x()), round(rect.top()))))
    assert inside == QColor(palette.FREE)  # a candidate is a tint...
    assert edge.lightness() < 90  # ...edged black
    beside = (centre + QPointF(0, panel.block_rect(bound).height() / 3)).toPoint()  # not the dot
    assert QColor(image.pixel(beside)) == QColor(palette.PINK)  # the current block
    panel.pen_at = None
    w.set_mode("pose")  # (performing, the pink block follows the take at the playhead)
    image = panel.grab().toImage()
    assert QColor(image.pixel(beside)) == QColor(palette.BLUE_TINT)  # bound: a tint
    w.close()


def test_the_help_steps_build_the_paper_walk_with_the_mouse_and_keys(qtbot) -> None:
    """Help's five steps, done as they read: no mask typed, no layer made by hand."""
    from test_gui import click, drag, mouse, pen, screen_of  # the pointer and pen

    w = opened(qtbot)
    active(qtbot, w)
    s, canvas, panel = w.session, w.canvas, w.panel
    canvas.setFocus()
    # 1. draw: hip, chest, head; the hip again, a knee and a foot; again for the other leg
    c = canvas.rect().center()
    at = {
        "hip": QPointF(c.x(), c.y()),
        "chest": QPointF(c.x(), c.y() - 90),
        "head": QPointF(c.x(), c.y() - 140),
        "knee_l": QPointF(c.x() - 30, c.y() + 70),
        "foot_l": QPointF(c.x() - 40, c.y() + 140),
        "knee_r": QPointF(c.x() + 30, c.y() + 70),
        "foot_r": QPointF(c.x() + 40, c.y() + 140),
    }
    for name in ("hip", "chest", "head"):
        click(canvas, at[name])
    for leg in ("l", "r"):
        click(canvas, at["hip"])
        click(canvas, at[f"knee_{leg}"])
        click(canvas, at[f"foot_{leg}"])
    rig = s.rig
    assert rig is not None and len(rig.joints) == 7 and len(rig.links) == 6
    hip, foot_l, foot_r = rig.root, "down_left_2", "down_right_2"
    assert hip == "root" and set(rig.effector_names) >= {foot_l, foot_r}
    # 2. and 3. pose a step each way, each bound to a block
    qtbot.keyClick(canvas, Qt.Key.Key_P)
    ks = s.key_set
    left, right = (0, ks.rows // 2), (ks.cols - 1, ks.rows // 2)
    for pinned, moved, dx, block in ((foot_r, foot_l, -50, left), (foot_l, foot_r, 50, right)):
        w.rest_pose()
        click(canvas, screen_of(w, pinned))
        start = screen_of(w, moved)
        drag(canvas, [start + QPointF(dx * f / 4, -20 * f / 4) for f in range(5)])
        click(canvas, screen_of(w, pinned))  # unpinned again
        click(panel, panel.block_centre(block))
    assert {k.block for k in s.key_set.keys} == {left, right}
    # 4. record the legs: strokes across the panel
    canvas.setFocus()
    qtbot.keyClick(canvas, Qt.Key.Key_R)
    a, b = panel.block_centre(left), panel.block_centre(right)
    pen(panel, "press", a, 0.6)
    for i in range(60):
        f = 0.5 - 0.5 * math.cos(i / 5)
        pen(panel, "move", a + (b - a) * f, 0.7)
        qtbot.wait(8)
    pen(panel, "release", a, 0.0)
    canvas.setFocus()
    qtbot.keyClick(canvas, Qt.Key.Key_R)
    assert s.recording is None
    legs = [layer for layer in s.state.layers if layer.takes]
    assert len(legs) == 1
    # 5. the slider back, record the root dragged across while the legs play
    w.timeline.slider.sliderMoved.emit(0)
    qtbot.keyClick(canvas, Qt.Key.Key_R)
    start = screen_of(w, hip)
    path = [start + QPointF(5 * i, 0) for i in range(50)]
    mouse(canvas, "press", path[0])
    for p in path[1:]:
        mouse(canvas, "move", p)
        qtbot.wait(8)
    mouse(canvas, "release", path[-1])
    qtbot.keyClick(canvas, Qt.Key.Key_R)
    layers = [layer for layer in s.state.layers if layer.takes]
    assert len(layers) == 2  # a layer of its own, made by the take
    # Space plays the walk: the character travels and its legs swing
    w.timeline.slider.sliderMoved.emit(0)
    qtbot.keyClick(canvas, Qt.Key.Key_Space)
    xs, feet = [], []
    for _ in range(25):
        qtbot.wait(15)
        w.frame()
        pose = s.shown_pose()
        xs.append(pose.x)
        feet.append(s.positions(pose)[foot_l][0] - s.positions(pose)[hip][0])
    qtbot.keyClick(canvas, Qt.Key.Key_Space)
    assert xs[-1] > xs[0] + 5  # travels
    assert max(feet) - min(feet) > 2  # the legs swing as it goes
    w.close()


def test_file_dialogs_start_beside_the_show_or_at_home(qtbot, monkeypatch, tmp_path) -> None:
    # seen on Xvfb: Save as offered untitled.json in the folder the app was started from
    from pathlib import Path

    from PySide6.QtWidgets import QFileDialog

    asked: list[str] = []
    monkeypatch.setattr(
        QFileDialog,
        "getSaveFileName",
        lambda parent, title, start, kinds: asked.append(start) or ("", ""),
    )
    w = opened(qtbot, load_show("walk"))
    assert not w.save_as()
    assert asked[-1] == str(Path.home() / "walk.json")
    w.session.path = tmp_path / "mine.json"
    w.export_dialog()
    assert asked[-1] == str(tmp_path / "walk.gif")
    w.close()
