"""The timeline, the control panel and recording in the app, offscreen, driven by synthesized
pointer and tablet events as a user would: Record arms and the take starts at the first stroke,
the panel shows what it holds and follows a take, takes are clips on their layers' rows."""

from __future__ import annotations

import os

import numpy as np
import pytest

os.environ.setdefault("QT_QPA_PLATFORM", "offscreen")
pytest.importorskip("PySide6")
pytest.importorskip("pytestqt")

from PySide6.QtCore import QPointF, Qt
from PySide6.QtWidgets import QInputDialog
from test_gui import RIGHT, click, mouse, pen, screen_of

from penpuppet.gui.clips import ClipRow
from penpuppet.gui.curves import ALL, Curves
from penpuppet.gui.layer_table import NEW_PANEL, PANEL, PANEL_ACTIONS, TAKES
from penpuppet.gui.panel import PEN, PINK, Panel
from penpuppet.gui.timeline import STEPS
from penpuppet.gui.window import MainWindow, make_window
from penpuppet.show.files import load_show


@pytest.fixture(autouse=True)
def no_questions(monkeypatch, tmp_path):
    """No modal box: unsaved work is given up when a window closes; the recovery folder is
    the test's own."""
    monkeypatch.setattr(MainWindow, "ask", lambda self, title, text, buttons: "Discard")
    monkeypatch.setattr(Panel, "confirm", lambda self, title, text, yes: True)
    monkeypatch.setenv("XDG_STATE_HOME", str(tmp_path / "state"))


@pytest.fixture
def walk(qtbot):
    w = make_window(load_show("walk"))
    qtbot.addWidget(w)
    w.resize(1280, 800)
    w.show()
    qtbot.waitExposed(w)
    yield w
    w.close()


def status(w: MainWindow) -> str:
    return w.statusBar().currentMessage()


def test_record_arms_and_the_take_starts_at_the_first_stroke_on_the_panel(walk, qtbot) -> None:
    w, s, panel = walk, walk.session, walk.panel
    w.timeline.slider.sliderMoved.emit(0)
    w.timeline.record.click()
    assert s.recording is not None and s.recording.armed
    assert "armed" in status(w) and w.timeline.time_label.text().startswith("● armed at 0.00")
    qtbot.wait(120)  # reaching for the pen: the playhead waits
    w.frame()
    assert s.time() == 0.0
    a, b = QPointF(20, panel.height() / 2), QPointF(panel.width() - 20, panel.height() / 2)
    mouse(panel, "move", a, Qt.MouseButton.NoButton)  # a hover is shown, not recorded
    assert s.recording.armed and s.live is not None
    assert pen(panel, "press", a, 0.8)
    assert not s.recording.armed
    for i in range(1, 13):
        pen(panel, "move", a + (b - a) * (i / 12), 0.8)
        qtbot.wait(10)
    pen(panel, "release", b, 0.0)
    w.frame()
    label = w.timeline.time_label.text()
    take = s.take_time()
    assert take is not None and label.startswith(f"● REC {s.recording.layer} ")
    assert f"/ {s.show.duration:.2f}" not in label  # the take's own time, not the show's
    assert status(w) == f"recording into layer {s.recording.layer!r} from 0.00 s"
    held = s.shown_pose().angles
    qtbot.wait(150)  # the pen is up: the last performed pose stays until the take ends
    w.frame()
    assert np.allclose(s.shown_pose().angles, held)  # (the travel layer plays on)
    w.timeline.record.click()
    recorded = s.layer(s.layer_name).takes[-1]
    assert recorded.start == 0.0 and recorded.samples.t[0] == 0.0
    assert recorded.samples.duration == pytest.approx(take, abs=0.2)


def test_recording_a_root_drag_says_the_layer_it_goes_to(walk, qtbot) -> None:
    w, s = walk, walk.session
    w.timeline.layers.selectRow(0)  # limbs: panel takes; the root's take needs its own layer
    assert s.layer_name == "limbs"
    w.set_mode("perform")
    w.timeline.slider.sliderMoved.emit(0)
    w.timeline.record.click()
    root = screen_of(w, "neck")
    mouse(w.canvas, "press", root)
    for i in range(1, 20):
        mouse(w.canvas, "move", root + QPointF(5 * i, 0))
        qtbot.wait(5)
    w.frame()
    layer = s.recording.layer
    assert layer != "limbs" and layer == s.layer_name
    assert status(w) == f"recording into layer {layer!r} from 0.00 s"
    assert w.timeline.time_label.text().startswith(f"● REC {layer} ")
    x = s.shown_pose().x
    mouse(w.canvas, "release", root + QPointF(95, 0))
    qtbot.wait(50)
    w.frame()
    assert s.shown_pose().x == pytest.approx(x)  # no snap back when the drag ends
    w.timeline.record.click()
    assert s.layer(layer).takes and np.isfinite(s.show.duration)


def red_pixels(widget) -> int:
    """How much of the pen's dot colour a widget shows."""
    image = widget.grab().toImage()
    return sum(
        1
        for y in range(0, image.height())
        for x in range(0, image.width())
        if image.pixelColor(x, y).name() == PEN.name()
    )


def test_each_bound_block_shows_a_thumbnail_of_its_pose_redrawn_when_it_changes(walk) -> None:
    w, s, panel = walk, walk.session, walk.panel
    w.set_mode("pose")
    panel.repaint()
    keys = s.key_set.keys
    assert set(panel._thumbs) == {k.block for k in keys}
    first = {block: entry[3] for block, entry in panel._thumbs.items()}
    panel.repaint()  # drawn once: a repaint reuses them
    assert all(panel._thumbs[b][3] is first[b] for b in first)
    a, b = (first[k.block].toImage() for k in keys[:2])
    assert a != b  # two poses, two drawings
    ink = sum(
        1 for y in range(a.height()) for x in range(a.width()) if a.pixelColor(x, y).alpha() > 0
    )
    assert ink > 50  # the bones are drawn
    # a pose bound over the first key: its block is drawn again, the other one is not
    s.drag_joint("hand_r", (30.0, 40.0))
    click(panel, panel.block_centre(keys[0].block))
    panel.repaint()
    assert panel._thumbs[keys[0].block][3] is not first[keys[0].block]
    assert panel._thumbs[keys[1].block][3] is first[keys[1].block]
    # right-click clears a block: its thumbnail goes
    click(panel, panel.block_centre(keys[1].block), RIGHT)
    panel.repaint()
    assert keys[1].block not in panel._thumbs


def test_the_pen_dot_and_the_pink_block_follow_the_take_while_scrubbing(walk, qtbot) -> None:
    w, s, panel = walk, walk.session, walk.panel
    take = s.layer("limbs").takes[0]
    ks = s.key_set
    seen = set()
    for value in range(0, STEPS, STEPS // 20):
        w.timeline.slider.sliderMoved.emit(value)  # scrubbing
        t = s.time()
        x, y, pressure, buttons = take.samples.at(t - take.start)
        shown = panel.shown_pen()
        assert shown == pytest.approx((x, y, pressure if buttons & 1 else 0.0))
        seen.add(ks.block_at(x, y))
    assert len(seen) >= 2  # the pink block moves with the take
    image = panel.grab().toImage()
    corner = panel.block_rect(ks.block_at(*panel.shown_pen()[:2])).topLeft() + QPointF(10, 10)
    assert image.pixelColor(corner.toPoint()).name() == PINK.name()
    # while it plays, the frame moves the dot
    w.timeline.slider.sliderMoved.emit(0)
    w.timeline.play.click()
    before = panel.shown_pen()
    qtbot.wait(300)
    w.frame()
    assert panel.shown_pen() != before
    w.timeline._on_pause()


def test_the_dot_is_as_large_as_the_pen_presses(walk) -> None:
    panel = walk.panel
    walk.set_mode("perform")
    at = QPointF(panel.width() * 0.3, panel.height() * 0.3)
    pen(panel, "press", at, 0.1)
    light = red_pixels(panel)
    pen(panel, "move", at, 1.0)
    hard = red_pixels(panel)
    pen(panel, "release", at, 0.0)
    assert hard > 2 * light > 0


def lane_of(w: MainWindow, layer: str):
    row = [w.session.state.layers[i].name for i in range(len(w.session.state.layers))].index(layer)
    return w.timeline.layers.cellWidget(row, TAKES)


def test_each_take_is_a_clip_on_its_layers_row_moved_trimmed_and_deleted(walk, qtbot) -> None:
    w, s = walk, walk.session
    lane = lane_of(w, "limbs")
    assert isinstance(lane, ClipRow) and lane.isVisible()
    ((clip, rect),) = lane.clip_rects()
    take = s.take(clip)
    assert rect.left() == pytest.approx(lane.to_x(take.start))
    assert rect.right() == pytest.approx(lane.to_x(take.end))
    middle = rect.center()
    mouse(lane, "press", middle)
    assert w.timeline.selected == ("limbs", 0) and s.layer_name == "limbs"
    shift = lane.to_x(0.5) - lane.to_x(0.0)
    for k in range(1, 6):
        mouse(lane, "move", middle + QPointF(shift * k / 5, 0))
    mouse(lane, "release", middle + QPointF(shift, 0))
    assert s.take(clip).start == pytest.approx(take.start + 0.5, abs=0.02)
    assert "moved" in status(w)
    w.undo()  # the drag was one edit
    assert s.take(clip) is take
    # the right edge trims the end
    ((_, rect),) = lane.clip_rects()
    edge = QPointF(rect.right() - 2, rect.center().y())
    cut = QPointF(lane.to_x(take.end - 1.0), edge.y())
    mouse(lane, "press", edge)
    mouse(lane, "move", (edge + cut) / 2)
    mouse(lane, "move", cut)
    mouse(lane, "release", cut)
    assert s.take(clip).end == pytest.approx(take.end - 1.0, abs=0.02)
    assert s.take(clip).start == take.start
    w.undo()
    assert s.take(clip) is take
    # Delete removes the selected clip; undo brings it back
    mouse(lane, "press", middle)
    mouse(lane, "release", middle)
    qtbot.keyClick(lane, Qt.Key.Key_Delete)
    assert not s.layer("limbs").takes and w.timeline.selected is None
    assert lane.clip_rects() == []
    w.undo()
    assert s.layer("limbs").takes == (take,)


def test_a_drag_on_an_empty_row_marks_the_loop_and_speed_is_chosen(walk, qtbot) -> None:
    w, s, tl = walk, walk.session, walk.timeline
    s.remove_take(("travel", 0))  # an empty row to mark the loop on
    w.on_changed()
    lane = lane_of(w, "travel")
    y = lane.height() / 2
    a, b = QPointF(lane.to_x(1.0), y), QPointF(lane.to_x(2.0), y)
    mouse(lane, "press", a)
    mouse(lane, "move", (a + b) / 2)
    mouse(lane, "release", b)
    assert s.loop == pytest.approx((1.0, 2.0), abs=0.02) and tl.loop.isChecked()
    tl.speed.setCurrentText("2x")
    assert s.transport.speed == 2.0 and s.transport.loop == s.loop
    tl.loop.setChecked(False)
    assert s.loop is None and s.transport.loop is None
    # Loop with the clip selected loops over it
    ((clip, rect),) = lane_of(w, "limbs").clip_rects()
    mouse(lane_of(w, "limbs"), "press", rect.center())
    mouse(lane_of(w, "limbs"), "release", rect.center())
    tl.loop.setChecked(True)
    take = s.take(clip)
    assert s.loop == (take.start, take.end)
    # a click on an empty row moves the playhead there
    mouse(lane, "press", QPointF(lane.to_x(1.5), y))
    mouse(lane, "release", QPointF(lane.to_x(1.5), y))
    assert s.time() == pytest.approx(1.5, abs=0.02)


def test_layers_are_renamed_reordered_and_duplicated_from_the_table(walk) -> None:
    w, s, tl = walk, walk.session, walk.timeline
    names = lambda: [x.name for x in s.state.layers]  # noqa: E731
    item = tl.layers.item(0, 0)
    assert item.flags() & Qt.ItemFlag.ItemIsEditable  # double-click edits it
    item.setText("legs")
    assert names() == ["legs", "travel"] and "'legs' now" in status(w)
    tl.layers.item(1, 0).setText("legs")  # taken: said, and the name stays
    assert names() == ["legs", "travel"] and "already" in status(w)
    assert tl.layers.item(1, 0).text() == "travel"
    tl.layers.selectRow(1)
    tl.layer_up.click()
    assert names() == ["travel", "legs"] and tl.layers.item(0, 0).text() == "travel"
    tl.layers.selectRow(1)
    tl.duplicate_layer.click()
    assert names() == ["travel", "legs", "legs copy"] and s.layer_name == "legs copy"
    assert tl.layers.rowCount() == 3 and lane_of(w, "legs copy").clip_rects()
    # every row is whole on screen (the table has room for them or scrolls)
    table = tl.layers
    for row in range(2):
        assert table.visualRect(table.model().index(row, 0)).bottom() <= table.viewport().height()
    w.undo()
    w.undo()
    w.undo()
    assert names() == ["limbs", "travel"]


def menu_entry(menu, *path: str):
    """The action at ``path`` in a menu (submenus by their titles)."""
    for text in path[:-1]:
        menu = next(a.menu() for a in menu.actions() if a.text() == text)
    return next(a for a in menu.actions() if a.text() == path[-1])


def test_a_layer_has_a_colour_on_its_row_and_clips_chosen_from_its_menu(walk, tmp_path) -> None:
    from penpuppet.gui import palette
    from penpuppet.show.files import load_show_file

    w, s, tl = walk, walk.session, walk.timeline
    table = tl.layers
    blue, orange = palette.LAYER_COLOURS[0][1], palette.LAYER_COLOURS[1][1]
    assert table.item(0, 0).data(Qt.ItemDataRole.UserRole) == blue  # by its place
    assert table.item(1, 0).data(Qt.ItemDataRole.UserRole) == orange
    icon = table.item(0, 0).icon()  # a swatch beside the name, untinted in a selected row
    selected = icon.pixmap(12, 12, icon.Mode.Selected).toImage()
    assert selected.pixelColor(6, 6).name() == blue
    lane = lane_of(w, "travel")
    rect = lane.clip_rects()[0][1]
    image = lane.grab().toImage()
    inside = image.pixelColor(round(rect.center().x()), round(rect.top() + 4))
    assert inside.name() == palette.tint(orange, 0.78)  # the clip is filled in it
    # the row's menu (a right-click): rename, colour, weight from, duplicate, move, remove
    menu = table.menu_for("travel")
    assert [a.text() for a in menu.actions() if a.text()] == [
        "Rename",
        "Colour",
        "Weight from",
        "Duplicate",
        "Move up (earlier)",
        "Move down (later)",
        "Remove",
    ]
    menu_entry(menu, "Weight from", "pen pressure").trigger()
    assert s.layer("travel").weight_from == "pressure"
    menu = table.menu_for("travel")
    assert menu_entry(menu, "Weight from", "pen pressure").isChecked()
    menu_entry(menu, "Weight from", "its weight alone").trigger()
    assert s.layer("travel").weight_from is None
    green = dict(palette.LAYER_COLOURS)["green"]
    menu_entry(menu, "Colour", "green").trigger()
    assert s.layer("travel").colour == green and "green" in status(w)
    w.on_changed()
    assert table.item(1, 0).data(Qt.ItemDataRole.UserRole) == green
    image = lane.grab().toImage()
    inside = image.pixelColor(round(rect.center().x()), round(rect.top() + 4))
    assert inside.name() == palette.tint(green, 0.78)
    # it is the show's: saved, and undone like any edit
    assert w.save_to(tmp_path / "coloured.json")
    assert load_show_file(tmp_path / "coloured.json").layer("travel").colour == green
    w.undo()
    assert s.layer("travel").colour is None
    w.redo()
    menu_entry(table.menu_for("travel"), "Colour", "By its place").trigger()
    assert s.layer("travel").colour is None
    # moved up, a layer without its own colour takes its new place's
    table.selectRow(1)
    menu_entry(table.menu_for("travel"), "Move up (earlier)").trigger()
    w.on_changed()
    assert [x.name for x in s.state.layers] == ["travel", "limbs"]
    assert table.item(0, 0).data(Qt.ItemDataRole.UserRole) == blue
    with pytest.raises(ValueError, match="#rrggbb"):
        s.set_layer("limbs", colour="red")


def test_key_sets_are_renamed_and_removed_from_the_panel_column(walk, monkeypatch) -> None:
    from penpuppet.gui import layer_table
    from penpuppet.gui.layer_table import REMOVE_PANEL, RENAME_PANEL

    w, s, tl = walk, walk.session, walk.timeline
    names: list[str | None] = ["steps"]
    monkeypatch.setattr(layer_table, "ask_text", lambda *a: names.pop(0))

    def choose(row: int, text: str) -> None:
        box = tl.layers.cellWidget(row, PANEL)
        box.setCurrentText(text)
        box.activated.emit(box.currentIndex())

    tl.layers.selectRow(0)
    choose(0, RENAME_PANEL)
    assert [k.name for k in s.state.key_sets] == ["steps"] and s.key_set_name == "steps"
    assert {t.key_set for t in s.layer("limbs").takes} == {"steps"}  # its takes follow
    assert "'stride' is 'steps' now" in status(w)
    assert tl.layers.cellWidget(0, PANEL).currentText() == "steps"
    assert s.show.composer.pose_at(1.0) == load_show("walk").composer.pose_at(1.0)
    choose(0, REMOVE_PANEL)  # played by a take: it stays, and why is said
    assert "stays" in status(w) and "1 take in layer 'limbs'" in status(w)
    choose(0, NEW_PANEL)
    assert s.key_set_name == "keys 2"
    names[:] = ["steps"]
    choose(0, RENAME_PANEL)  # a name taken: said, nothing changes
    assert "already" in status(w) and s.key_set_name == "keys 2"
    choose(0, REMOVE_PANEL)  # no take plays it: it goes
    assert [k.name for k in s.state.key_sets] == ["steps"] and "removed" in status(w)
    assert s.key_set_name == "steps"
    box = tl.layers.cellWidget(0, PANEL)
    assert [box.itemText(i) for i in range(box.count())] == ["steps", "", *PANEL_ACTIONS]
    from penpuppet.gui.document import empty_state
    from penpuppet.gui.session import Session

    with pytest.raises(ValueError, match="'keys' is the only key set: the panel needs one"):
        Session(empty_state(), lambda: 0.0).remove_key_set("keys")
    w.undo()  # the removal
    assert [k.name for k in s.state.key_sets] == ["steps", "keys 2"]
    w.undo()  # the new key set
    w.undo()  # the rename: the takes play through stride again
    assert [k.name for k in s.state.key_sets] == ["stride"] and s.key_set_name == "stride"
    assert {t.key_set for t in s.layer("limbs").takes} == {"stride"}
    # the Edit menu does the same to the panel's key set
    edit = w.menuBar().actions()[1].menu()
    names[:] = ["gait"]
    menu_entry(edit, "Rename key set…").trigger()
    assert s.key_set_name == "gait"


def test_the_curves_have_a_legend_and_a_channel_picker(walk) -> None:
    tl = walk.timeline
    tl.layers.selectRow(0)
    picks = [tl.channel.itemText(i) for i in range(tl.channel.count())]
    limbs = walk.session.layer("limbs").mask
    assert picks[0] == ALL and set(picks[1:]) == set(limbs)
    data = tl.curves.curves()
    assert {name for name, _, _ in tl.curves.shown(data)} == set(limbs)
    tl.channel.setCurrentText("knee_l")
    assert [name for name, _, _ in tl.curves.shown(data)] == ["knee_l"]
    colour = next(c for n, _, c in tl.curves.shown(data))
    image = tl.curves.grab().toImage()
    legend = [image.pixelColor(x, y).name() for x in range(0, 20) for y in range(0, 20)]
    assert colour.name() in legend  # the legend's swatch, in the line's colour
    tl.layers.selectRow(1)  # another layer: its own channels
    assert tl.channel.findText("root_x") > 0 and tl.curves.channel == ALL


def test_the_curves_legend_keeps_to_one_line_at_the_smallest_window(qtbot) -> None:
    # seen at 1024x640: the legend's names crowded over the curves, clipped by one another
    from PySide6.QtWidgets import QApplication

    from penpuppet.gui.window import MINIMUM

    w = make_window(load_show("walk"))
    qtbot.addWidget(w)
    w.resize(*MINIMUM)
    w.show()
    qtbot.waitExposed(w)
    s, curves = w.session, w.timeline.curves
    s.set_layer("limbs", mask=None)  # every channel: more names than the strip has room for
    w.on_changed()
    w.timeline.layers.selectRow(0)
    image = curves.grab().toImage()
    data = curves.curves()
    lines = curves.shown(data)
    assert len(lines) == 14 and curves.legend == [name for name, _, _ in lines]  # all fit
    # a narrower strip: the names that fit, the rest counted at the line's end
    narrow = Curves(s)
    qtbot.addWidget(narrow)
    narrow.resize(400, 60)
    narrow.grab()
    assert 0 < len(narrow.legend) < 14
    assert narrow.legend == [name for name, _, _ in lines[: len(narrow.legend)]]
    # the curves start under the legend: nothing drawn on the legend's line but the legend
    top = curves.top()
    assert top < curves.height() / 2
    for _, v, _ in lines:
        lo, hi = float(np.min(v)), float(np.max(v))
        if hi > lo:  # (a flat line lies at the foot)
            assert curves.to_y(hi, lo, hi - lo) == pytest.approx(top)
    below = {image.pixelColor(x, round(top) + 2).name() for x in range(image.width())}
    assert len(below) > 3  # curves there
    # the pointer over a curve names it, with its value and time
    _, v, _ = lines[5]
    i = len(data["t"]) // 3
    x = curves.width() * i / (len(data["t"]) - 1)
    lo, hi = float(np.min(v)), float(np.max(v))
    found = curves.curve_at(x, curves.to_y(float(v[i]), lo, max(hi - lo, 1e-6)))
    assert found is not None and found[2] == pytest.approx(float(v[i]), abs=15)
    assert curves.curve_at(x, -50) is None
    QApplication.processEvents()
    w.close()


def test_an_edit_of_the_keys_names_the_takes_it_changes_before_and_after(walk, monkeypatch) -> None:
    w, s, panel = walk, walk.session, walk.panel
    w.set_mode("pose")
    key = s.key_set.keys[0]
    played = [s.show.composer.pose_at(t).values for t in (0.5, 1.5)]
    asked: list[tuple[str, str, str]] = []
    answer = [False]

    def confirm(self, title, text, yes):
        asked.append((title, text, yes))
        return answer[0]

    monkeypatch.setattr(Panel, "confirm", confirm)
    click(panel, panel.block_centre(key.block), RIGHT)  # clear: asked first, by name
    ((title, text, yes),) = asked
    assert title == "Clear the block" and yes == "Clear"
    assert "'limbs' take 1 (0.00 to 4.00 s)" in text and "'travel'" not in text
    assert s.key_set.key_at(key.block) is key and status(w) == "nothing changed"  # cancelled
    answer[0] = True
    click(panel, panel.block_centre(key.block), RIGHT)
    assert s.key_set.key_at(key.block) is None
    assert "changed 'limbs' take 1" in status(w) and "Undo restores" in status(w)
    w.undo()  # the take plays as it did
    assert s.key_set.key_at(key.block) is not None
    for t, values in zip((0.5, 1.5), played, strict=True):
        assert np.allclose(s.show.composer.pose_at(t).values, values)
    # a free block bound: said after (nothing is lost, nothing asked)
    asked.clear()
    a, b = (k.block for k in s.key_set.keys)
    between = ((a[0] + b[0]) // 2, a[1])  # on the take's path, between its two keys
    assert s.key_set.key_at(between) is None
    click(panel, panel.block_centre(between))
    assert not asked and "changed 'limbs' take 1" in status(w)
    w.undo()
    # a smaller panel drops keys: asked, by name, through the Panel size dialog
    monkeypatch.setattr(QInputDialog, "getText", lambda *a, **k: ("1x1", True))
    w.panel_size()
    assert asked and asked[-1][0] == "Resize the panel" and "'limbs' take 1" in asked[-1][1]
    assert (s.key_set.cols, s.key_set.rows) == (1, 1)
    w.undo()
    assert np.allclose(s.show.composer.pose_at(0.5).values, played[0])
    # a larger panel moves the keys' places on it: that changes the takes too
    monkeypatch.setattr(QInputDialog, "getText", lambda *a, **k: ("6x6", True))
    count = len(asked)
    w.panel_size()
    assert len(asked) == count + 1 and "changed 'limbs' take 1" in status(w)
    w.undo()
    # an edit that changes no take says nothing of takes (the take never goes near it)
    click(panel, panel.block_centre((0, 0)))
    assert status(w) == "pose bound to block (0, 0)"


def test_pose_mode_says_the_canvas_shows_the_pose_being_edited(walk) -> None:
    w, s = walk, walk.session
    w.timeline.slider.sliderMoved.emit(STEPS // 2)  # the show at 2 s, performing
    assert not w.pose_cue.isVisible()
    w.set_mode("pose")
    assert w.pose_cue.isVisible()
    assert w.pose_cue.text() == "Editing a pose, not the show at 2.00 s"
    assert not np.allclose(s.shown_pose().values, s.show.composer.pose_at(2.0).values)
    cue = w.pose_cue.geometry()
    assert w.canvas.rect().contains(cue)  # on the canvas, whole
    w.timeline.play.click()  # the show plays: the canvas shows it, and the cue goes
    assert not w.pose_cue.isVisible()
    w.timeline._on_pause()
    w.set_mode("draw")
    assert w.pose_cue.isVisible() and w.pose_cue.text().startswith("Drawing the character")


def test_several_key_sets_each_layer_performed_with_its_own(walk, qtbot) -> None:
    w, s, tl, panel = walk, walk.session, walk.timeline, walk.panel
    tl.add_layer.click()
    row = tl.layers.rowCount() - 1
    layer = s.layer_name
    box = tl.layers.cellWidget(row, PANEL)
    assert box.currentText() == "stride"  # a new layer takes the panel as it is
    box.setCurrentText(NEW_PANEL)
    box.activated.emit(box.currentIndex())
    assert [k.name for k in s.state.key_sets] == ["stride", "keys 2"]
    assert s.key_set_name == "keys 2" and not s.key_set.keys
    panel.repaint()
    assert panel._thumbs == {}  # the panel shows the new, empty key set
    w.set_mode("pose")
    s.drag_joint("hand_r", (20.0, 30.0))
    click(panel, panel.block_centre((0, 0)))
    s.reset_pose()
    click(panel, panel.block_centre((2, 0)))
    assert len(s.key_set.keys) == 2 and s.key_set.name == "keys 2"
    assert len(s.state.key_sets[0].keys) == 2  # stride is as it was
    tl.layers.selectRow(0)  # limbs: the panel shows stride again
    assert s.key_set_name == "stride"
    assert tl.layers.cellWidget(row, PANEL).currentText() == "keys 2"
    tl.layers.selectRow(row)
    assert s.key_set_name == "keys 2"
    # a take recorded in that layer plays through its key set
    w.timeline.slider.sliderMoved.emit(0)
    w.timeline.record.click()
    a, b = panel.block_centre((0, 0)), panel.block_centre((2, 0))
    pen(panel, "press", a, 0.8)
    for i in range(1, 10):
        pen(panel, "move", a + (b - a) * (i / 9), 0.8)
        qtbot.wait(5)
    pen(panel, "release", b, 0.0)
    w.timeline.record.click()
    assert s.layer(layer).takes[-1].key_set == "keys 2"
    # undo the take, the keys and poses, the key set: the panel column follows
    for _ in range(6):
        w.undo()
    assert [k.name for k in s.state.key_sets] == ["stride"] and s.key_set_name == "stride"
    box = tl.layers.cellWidget(row, PANEL)
    assert [box.itemText(i) for i in range(box.count())] == ["stride", "", *PANEL_ACTIONS]


def test_a_take_being_recorded_grows_on_its_layers_row(walk, qtbot) -> None:
    w, s, panel = walk, walk.session, walk.panel
    w.timeline.slider.sliderMoved.emit(0)
    w.timeline.record.click()
    lane = lane_of(w, s.layer_name)
    a = QPointF(20, panel.height() / 2)
    pen(panel, "press", a, 0.8)
    for i in range(1, 15):
        pen(panel, "move", a + QPointF(10 * i, 0), 0.8)
        qtbot.wait(10)
    w.frame()
    image = lane.grab().toImage()
    grown = lane.to_x(s.take_time())
    assert grown > 4
    y = lane.height() // 2
    assert image.pixelColor(round(grown / 2), 3).name() == "#dc283c"  # the red edge
    assert image.pixelColor(round(grown / 2), y) != image.pixelColor(round(grown) + 20, y)
    pen(panel, "release", a, 0.0)
    w.timeline.record.click()


def test_a_mask_is_picked_from_a_list_and_shown_whole(walk, monkeypatch) -> None:
    from PySide6.QtWidgets import QLineEdit, QMenu

    from penpuppet.gui import mask_picker
    from penpuppet.gui.mask_picker import EVERY

    tl = walk.timeline
    field = tl.layers.cellWidget(1, 1)  # travel's mask: root_x, root_y
    assert isinstance(field, QLineEdit) and field.actions(), "the arrow at its end"
    assert walk.session.layer("travel").mask == frozenset({"root_x", "root_y"})
    shown: list[list[tuple[str, bool]]] = []

    def exec_(menu: QMenu, field: QLineEdit):  # the list as it would open, a click on knee_l
        entries = [(a.text(), a.isChecked()) for a in menu.actions() if a.text()]
        shown.append(entries)
        return next(a for a in menu.actions() if a.text() == "knee_l")

    monkeypatch.setattr(mask_picker, "show_menu", exec_)
    field.actions()[0].trigger()  # the arrow: the list opens under the field
    entries = dict(shown[0])
    assert entries[EVERY] is False and entries["root_x"] and entries["root_y"]
    assert not entries["knee_l"] and set(entries) >= set(walk.session.rig.joint_names)
    assert walk.session.layer("travel").mask == frozenset({"root_x", "root_y", "knee_l"})
    tl.refresh()
    assert "knee_l, root_x, root_y" in field.toolTip()  # the whole mask, however narrow
    assert field.cursorPosition() == 0  # and the field shows its start
    tl.layers.pick_mask("travel", field, "knee_l")  # clicked again: taken away
    assert walk.session.layer("travel").mask == frozenset({"root_x", "root_y"})
    tl.layers.pick_mask("travel", field, EVERY)
    assert walk.session.layer("travel").mask is None
    walk.undo()
    assert walk.session.layer("travel").mask == frozenset({"root_x", "root_y"})  # each an edit
