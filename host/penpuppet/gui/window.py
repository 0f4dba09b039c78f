"""The main window (paper Fig. 7): toolbar on top, the white canvas in the middle, the control
panel and the puppet on the right, time control at the bottom.

The window owns no animation logic: it turns events into session edits and redraws. A frame
timer (60 Hz) moves the playhead, redraws what moves, and sends the shown pose to the puppet.

Its parts: ``menus`` (the toolbar with STOP at its end, the menus, the library), ``help`` (the
keys and the Help window), ``palette`` (the colours and the smallest window), ``file_actions``
(open, save, export and their dialogs) and ``unsaved`` (asking before work is lost, the recovery
copy); this module holds the window itself, its layout, its edits and its frame.
"""

from __future__ import annotations

import time
from dataclasses import replace
from pathlib import Path
from typing import Any

from PySide6.QtCore import Qt, QTimer
from PySide6.QtGui import QKeySequence, QShortcut
from PySide6.QtWidgets import (
    QApplication,
    QFrame,
    QInputDialog,
    QLabel,
    QScrollArea,
    QSplitter,
    QTabWidget,
    QVBoxLayout,
    QWidget,
)

from penpuppet.gui import palette
from penpuppet.gui.canvas import Canvas
from penpuppet.gui.cues import PoseCue
from penpuppet.gui.document import empty_state, state_of
from penpuppet.gui.file_actions import FileActions
from penpuppet.gui.help import KEYS
from penpuppet.gui.hid_pen import HidPen
from penpuppet.gui.menus import Menus
from penpuppet.gui.panel import Panel
from penpuppet.gui.playback import ShowSound
from penpuppet.gui.puppet_panel import PuppetPanel
from penpuppet.gui.recovery import Entry
from penpuppet.gui.session import Session
from penpuppet.gui.skin_panel import SkinPanel
from penpuppet.gui.timeline import Timeline
from penpuppet.gui.unsaved import AUTOSAVE_MS, Unsaved
from penpuppet.gui.window_parts import FocusReturn
from penpuppet.pen.hid.decoder import NoPen
from penpuppet.pen.hid.device import TabletError
from penpuppet.perform.keys import INTERPOLATORS
from penpuppet.perform.layers import Layer
from penpuppet.show.model import Show

FRAME_MS = 16
MINIMUM = palette.WINDOW_MIN


class MainWindow(Menus, FileActions, Unsaved):
    def __init__(self, session: Session, output: str = "sim") -> None:
        super().__init__()
        self.session = session
        self.setWindowTitle("penpuppet")
        self.canvas = Canvas(session)
        self.panel = Panel(session)
        self.timeline = Timeline(session)
        self.puppet = PuppetPanel(session, output)
        self.skin = SkinPanel(session)
        self.pose_cue = PoseCue(session, self.canvas)  # which pose the canvas shows
        self.setStyleSheet(palette.sheet())
        self.setMinimumSize(*MINIMUM)
        panel_box = QWidget()
        column = QVBoxLayout(panel_box)
        column.setContentsMargins(6, 4, 4, 0)
        column.setSpacing(2)
        title = QLabel("Control panel")
        title.setObjectName("hint")
        column.addWidget(title)
        column.addWidget(self.panel, 1)
        self.tabs = QTabWidget()
        self.tabs.setDocumentMode(True)
        self.tabs.addTab(scrolled(self.puppet, whole=True), "Puppet")
        self.tabs.addTab(scrolled(self.skin), "Skin")
        self.right = QSplitter(Qt.Orientation.Vertical)  # panel over tabs: no overlap
        self.right.setChildrenCollapsible(False)
        self.right.addWidget(panel_box)
        self.right.addWidget(self.tabs)
        self.right.setStretchFactor(0, 3)
        self.right.setStretchFactor(1, 1)
        split = QSplitter(Qt.Orientation.Horizontal)
        split.setChildrenCollapsible(False)
        split.addWidget(self.canvas)
        split.addWidget(self.right)
        split.setStretchFactor(0, 3)
        split.setStretchFactor(1, 1)
        self.canvas.setMinimumSize(320, 240)
        vertical = QSplitter(Qt.Orientation.Vertical)
        vertical.setChildrenCollapsible(False)
        vertical.addWidget(split)
        vertical.addWidget(self.timeline)
        vertical.setStretchFactor(0, 4)
        vertical.setStretchFactor(1, 1)
        self.setCentralWidget(vertical)
        self.splits = (split, vertical)
        self._placed = False  # the splitters get their first sizes when the window shows
        self.help = None
        self._build_toolbar()
        self._build_menus()
        for w in (self.canvas, self.panel, self.timeline, self.puppet, self.skin):
            w.message.connect(self.say)
        for w in (self.canvas, self.panel, self.timeline, self.skin):
            w.changed.connect(self.on_changed)
        self.canvas.selection.connect(self.skin.show_joint)
        self.canvas.play_pause.connect(self.play_pause)  # Space tapped over the canvas
        self.panel.hovered.connect(self.on_hover)
        session.listeners.append(self._on_state)
        session.recorder = self._start_journal
        self.recovery: Entry | None = None  # this document's recovery entry, made when needed
        self._stale_journal = False  # a take's journal kept because its copy failed to save
        self.journal_note: str | None = None  # what recovering an opened show's journal did
        self.quit_without_asking = False  # set by a signal: close now, keep the recovery copy
        self._closed = False
        self.autosave_timer = QTimer(self)
        self.autosave_timer.setSingleShot(True)
        self.autosave_timer.setInterval(AUTOSAVE_MS)
        self.autosave_timer.timeout.connect(self.autosave)
        self.stop_key = QShortcut(QKeySequence(KEYS["stop"][0]), self, self.puppet.stop)
        self.stop_key.setContext(Qt.ShortcutContext.ApplicationShortcut)
        self.stop_key.setEnabled(False)  # with nothing connected Esc is the focused widget's
        self.puppet.armed.connect(self.stop_key.setEnabled)
        self.puppet.character_changed()
        QShortcut(QKeySequence(KEYS["play"][0]), self, self.play_pause)
        QShortcut(QKeySequence(KEYS["record"][0]), self, self.timeline.record.click)
        self.focus_return = FocusReturn(self.canvas)
        app = QApplication.instance()
        assert isinstance(app, QApplication)  # a window needs one
        app.focusChanged.connect(self.focus_return.focus_changed)
        self._layers_seen: tuple[Layer, ...] | None = None
        self._mode_seen = session.mode
        self._last_send = self._last_status = 0.0
        self.hid_pen: HidPen | None = None  # the direct HID source, when on
        self._hid_last = 0.0
        self.timer = QTimer(self)
        self.timer.setInterval(FRAME_MS)
        self.timer.timeout.connect(self.frame)
        self.timer.start()
        self.set_mode(session.mode)
        self.on_changed()
        self.say("draw, pose, bind poses to blocks, then perform (Help: the walk in five steps)")

    # -- edits ---------------------------------------------------------------------------------

    def undo(self) -> None:
        if self.session.undo():
            self.on_changed()

    def redo(self) -> None:
        if self.session.redo():
            self.on_changed()

    def set_mode(self, mode: str) -> None:
        s = self.session
        if s.recording is not None and mode != "perform":
            self.timeline.record.setChecked(False)
        s.mode = self._mode_seen = mode  # the view stays: only Fit moves it
        if mode != "perform":
            s.pause()
            s.lift()
        self.mode_actions[mode].setChecked(True)
        self.canvas.root_tool = False
        self.on_changed()

    def play_pause(self) -> None:
        if self.session.transport.playing or self.session.recording is not None:
            self.timeline._on_pause()
        else:
            self.timeline._on_play()

    def root_tool(self) -> None:
        self.set_mode("draw")
        self.canvas.root_tool = True
        self.say("click the joint that is to be the root")

    def rest_pose(self) -> None:
        self.session.reset_pose()
        self.on_changed()

    def _on_interpolator(self, name: str) -> None:
        if name != self.session.key_set.interpolator:
            ks = replace(self.session.key_set, interpolator=name)
            clips = self.session.takes_changed_by(ks) if name in INTERPOLATORS else []
            self.session.set_interpolator(name)
            self.panel.said(f"the keys are interpolated by {name}", clips)
            self.on_changed()

    def panel_size(self) -> None:
        ks = self.session.key_set
        text, ok = QInputDialog.getText(
            self, "Panel size", "columns x rows:", text=f"{ks.cols}x{ks.rows}"
        )
        if not ok:
            return
        try:
            cols, rows = (int(v) for v in text.lower().split("x"))
            if not (1 <= cols <= 12 and 1 <= rows <= 12):
                raise ValueError
        except ValueError:
            self.say(f"expected columns x rows from 1 to 12, got {text!r}")
            return
        clips = self.panel.ask_key_edit(
            self.session.resized(cols, rows), "Resize the panel", "Resize"
        )  # a smaller panel drops the keys outside it: the takes they play change
        if clips is None:
            return
        self.session.set_panel_size(cols, rows)
        self.panel.said(f"the panel is {cols}x{rows}", clips)
        self.on_changed()

    def toggle_hid(self, on: bool, backend: Any = None) -> bool:
        """The direct HID pen source drives the panel (performing), or stops doing so."""
        if self.hid_pen is not None:
            self.hid_pen.stop()
            self.hid_pen = None
        if on:
            ks = self.session.key_set
            show = self.session.show
            pen = HidPen(show.pen if show else None, ks.cols / ks.rows, backend=backend)
            try:
                name = pen.start()
            except (TabletError, NoPen, OSError) as e:
                self.say(str(e))
                self.hid_action.setChecked(False)
                return False
            self.hid_pen = pen
            self.set_mode("perform")
            self.say(f"reading {name} directly: the pen drives the panel")
        self.hid_action.setChecked(self.hid_pen is not None)
        return self.hid_pen is not None

    def _hid_frame(self) -> None:
        pen = self.hid_pen
        assert pen is not None  # (the frame calls this only then)
        while not pen.messages.empty():  # the reader's news: unplugged, back
            self.say(pen.messages.get_nowait())
        samples = pen.drain()
        s = self.session
        now = time.monotonic()
        if samples and s.mode != "perform":
            self.set_mode("perform")
        for p in samples:  # each at its own time: the frame tick would bunch them
            self.panel.pen_at = (p.x, p.y)
            s.perform(p.x, p.y, p.pressure, p.buttons, (p.tilt_x, p.tilt_y), at=p.t)
        if samples:
            self._hid_last = now
            self.panel.update()
        elif s.live is not None and now - self._hid_last > 0.2:  # the pen left the panel
            s.lift()
            self.panel.pen_at = None
            self.panel.update()

    def on_hover(self, pose) -> None:
        self.canvas.preview = pose if self.session.mode != "perform" else None
        self.canvas.update()

    def _on_state(self) -> None:
        self._update_title()
        if self.session.modified and self.session.recording is None:
            self.autosave_timer.start()  # restarted by every edit: written once they stop
        if self.session.state.layers is not self._layers_seen:
            self._layers_seen = self.session.state.layers
            self.timeline.refresh()
        self.timeline.audio.sync()  # its tracks added or removed (an edit, an undo)
        self.timeline.audio.update()

    def on_changed(self) -> None:
        s = self.session
        self._on_state()
        if s.mode != self._mode_seen:  # the timeline's play and record switch to perform
            self._mode_seen = s.mode
            self.mode_actions[s.mode].setChecked(True)
        names = {j.name for j in s.state.drawing.joints}
        if self.canvas.selected is not None and self.canvas.selected not in names:
            self.canvas.selected = None  # undone, or removed
        if self.skin.joint is not None and self.skin.joint not in names:
            self.skin.show_joint(None)
        self.puppet.character_changed()  # a waiting Connect goes through, its status
        self.undo_action.setEnabled(bool(s.undo_stack))
        self.redo_action.setEnabled(bool(s.redo_stack))
        if self.interpolator.currentText() != s.key_set.interpolator:
            self.interpolator.blockSignals(True)
            self.interpolator.setCurrentText(s.key_set.interpolator)
            self.interpolator.blockSignals(False)
        self.canvas.update()
        self.panel.update()
        self.timeline.tick()
        self.pose_cue.refresh()
        if self.skin.joint is not None:
            self.skin.refresh()

    def say(self, text: str) -> None:
        self.statusBar().showMessage(text, 8000)

    # -- the frame -----------------------------------------------------------------------------

    def frame(self) -> None:
        s = self.session
        if self.hid_pen is not None:
            self._hid_frame()
        moving = s.transport.playing or s.recording is not None or s.live is not None
        if s.transport.playing and s.recording is None and s.transport.finished(s.clock()):
            s.pause()
        if s.sound is not None and s.sound.problem:  # (said once)
            self.say(s.sound.problem)
            s.sound.problem = None
        if moving:
            self.canvas.update()
            self.panel.update()  # the pen's dot follows the take
            self.timeline.tick()
        now = time.monotonic()
        if self.puppet.connected and now - self._last_send >= 0.02:
            show = s.show
            rig = self.puppet.rig
            if show is None or rig is None or not same_tree(rig, show.rig):  # its channels
                self.puppet.stop()  # are the old joints': going on would drive the wrong servos
                self.say("the character changed: the puppet stopped; connect again")
                return
            self._last_send = now
            self.puppet.send(s.shown_pose())
            if now - self._last_status >= 0.25:
                self._last_status = now
                self.puppet.refresh()

    def showEvent(self, event) -> None:
        super().showEvent(event)
        if not self._placed:
            self._placed = True
            self.place_splitters()

    def place_splitters(self) -> None:
        """Sizes for the window's size: the canvas gets what the panel, the tabs and the
        timeline leave, each of which has at least what it needs (at 1024x640, just that)."""
        split, vertical = self.splits
        height = vertical.height()
        timeline = max(self.timeline.minimumSizeHint().height(), int(0.3 * height))
        vertical.setSizes([height - timeline, timeline])
        width = split.width()
        right = min(460, max(self.right.minimumSizeHint().width(), 300, int(0.24 * width)))
        split.setSizes([width - right, right])
        column = height - timeline
        tabs = max(self.tabs.minimumSizeHint().height(), int(0.32 * column))
        self.right.setSizes([column - tabs, tabs])

    def closeEvent(self, event) -> None:
        """Closing asks about unsaved work (Cancel keeps the window open); closed by a signal,
        it asks nothing: the recovery copy is written and kept for the next start."""
        if self._closed:
            super().closeEvent(event)
            return
        self._end_recording()
        keep = False
        if self.quit_without_asking:
            keep = self.session.modified and (self.autosave() or self._has_copy())
        elif not self.may_replace():
            event.ignore()
            return
        self.timer.stop()
        self.autosave_timer.stop()
        if self.hid_pen is not None:
            self.hid_pen.stop()
        self.puppet.stop()
        if self.session.sound is not None:
            self.session.sound.close()  # the audio device let go
        if self.recovery is not None:
            self.recovery.release(keep=keep or self._stale_journal)
            self.recovery = None
        self._closed = True
        super().closeEvent(event)

    def _has_copy(self) -> bool:
        return self.recovery is not None and self.recovery.copy.exists()

    def _end_recording(self) -> None:
        """A recording going on ends: its take joins the document (as the Record button
        does when it is released)."""
        if self.session.recording is not None:
            self.timeline.record.setChecked(False)
        if self.session.recording is not None:  # started without the button
            self.session.stop_recording()
            self.on_changed()


def scrolled(page: QWidget, whole: bool = False) -> QScrollArea:
    """A tab's page that scrolls when the tab is shorter than the page: never squeezed.
    ``whole``: the tab is never shorter than the page's minimum (it never scrolls)."""
    area = QScrollArea()
    if whole:
        area.setMinimumHeight(page.minimumSizeHint().height())
    area.setWidget(page)
    area.setWidgetResizable(True)
    area.setFrameShape(QFrame.Shape.NoFrame)
    area.setHorizontalScrollBarPolicy(Qt.ScrollBarPolicy.ScrollBarAlwaysOff)
    return area


def same_tree(a, b) -> bool:
    """Whether two rigs drive a puppet alike: the same joints in the same places, each with
    the same parent, the same root. Names aside: a renamed joint is the same servo (poses go
    by a joint's place in the rig), so a rename does not stop the puppet."""
    if a is b:
        return True
    if [(j.x, j.y) for j in a.joints] != [(j.x, j.y) for j in b.joints]:
        return False
    return list(a.parent) == list(b.parent) and a.index[a.root] == b.index[b.root]


def make_window(
    show: Show | None, output: str = "sim", path: Path | None = None, audio_device: str = "default"
) -> MainWindow:
    """The app's window on ``show`` (None: a new character), the puppet on ``output``, the
    show's audio on ``audio_device`` (as ``--audio-device`` names one; ``null``: silent, the
    same clock)."""
    session = Session(state_of(show) if show is not None else empty_state(), time.monotonic)
    session.path = path
    session.attach_sound(ShowSound(audio_device, time.monotonic))
    window = MainWindow(session, output)
    if show is None:
        window.set_mode("draw")
    return window
