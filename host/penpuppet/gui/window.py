"""The main window (paper Fig. 7): toolbar on top, the white canvas in the middle, the control
panel and the puppet on the right, time control at the bottom.

The window owns no animation logic: it turns events into session edits and redraws. A frame
timer (60 Hz) moves the playhead, redraws what moves, and sends the shown pose to the puppet.

Nothing is lost (see ``recovery``): a take is journaled as it is performed, beside a copy of
the document in the recovery folder, and the copy follows the edits a few seconds after they
stop; what a crash leaves there is offered on the next start. Before anything replaces unsaved
work (New, Open, a Library pick, Quit, closing the window) the window asks Save / Discard /
Cancel; every question goes through :meth:`MainWindow.ask`. The title shows the file and a
modified marker.
"""

from __future__ import annotations

import os
import time
from pathlib import Path

from PySide6.QtCore import Qt, QTimer
from PySide6.QtGui import QAction, QActionGroup, QKeySequence, QShortcut
from PySide6.QtWidgets import (
    QComboBox,
    QFileDialog,
    QInputDialog,
    QLabel,
    QMainWindow,
    QMessageBox,
    QSplitter,
    QTabWidget,
    QVBoxLayout,
    QWidget,
)

from penpuppet.gui.canvas import Canvas
from penpuppet.gui.document import empty_state, show_of_rig, state_of
from penpuppet.gui.panel import Panel
from penpuppet.gui.puppet_panel import PuppetPanel
from penpuppet.gui.recording import TakeSink
from penpuppet.gui.recovery import Entry, JournalSink, pending_entries
from penpuppet.gui.session import Session
from penpuppet.gui.skin_panel import SkinPanel
from penpuppet.gui.timeline import Timeline
from penpuppet.perform.keys import INTERPOLATORS
from penpuppet.show.model import Show

FRAME_MS = 16
AUTOSAVE_MS = 3000  # the recovery copy is written after this long without an edit
MODES = (("draw", "Draw"), ("pose", "Pose"), ("perform", "Perform"))


def user_library() -> Path:
    """Where the user's own characters go: $XDG_DATA_HOME/penpuppet/characters."""
    base = os.environ.get("XDG_DATA_HOME") or os.path.join(Path.home(), ".local", "share")
    return Path(base) / "penpuppet" / "characters"


class MainWindow(QMainWindow):
    def __init__(self, session: Session, output: str = "sim") -> None:
        super().__init__()
        self.session = session
        self.setWindowTitle("penpuppet")
        self.canvas = Canvas(session)
        self.panel = Panel(session)
        self.timeline = Timeline(session)
        self.puppet = PuppetPanel(session, output)
        self.skin = SkinPanel(session)
        right = QWidget()
        column = QVBoxLayout(right)
        column.setContentsMargins(4, 4, 4, 4)
        column.addWidget(QLabel("<b>Control panel</b>"))
        column.addWidget(self.panel, 3)
        self.tabs = QTabWidget()
        self.tabs.addTab(self.puppet, "Puppet")
        self.tabs.addTab(self.skin, "Skin")
        column.addWidget(self.tabs, 2)
        split = QSplitter(Qt.Orientation.Horizontal)
        split.addWidget(self.canvas)
        split.addWidget(right)
        split.setStretchFactor(0, 3)
        split.setStretchFactor(1, 1)
        vertical = QSplitter(Qt.Orientation.Vertical)
        vertical.addWidget(split)
        vertical.addWidget(self.timeline)
        vertical.setStretchFactor(0, 4)
        vertical.setStretchFactor(1, 1)
        self.setCentralWidget(vertical)
        self._build_toolbar()
        self._build_menus()
        for w in (self.canvas, self.panel, self.timeline, self.puppet, self.skin):
            w.message.connect(self.say)
        for w in (self.canvas, self.panel, self.timeline, self.skin):
            w.changed.connect(self.on_changed)
        self.canvas.selection.connect(self.skin.show_joint)
        self.panel.hovered.connect(self.on_hover)
        session.listeners.append(self._on_state)
        session.recorder = self._start_journal
        self.recovery: Entry | None = None  # this document's recovery entry, made when needed
        self._stale_journal = False  # a take's journal kept because its copy failed to save
        self.quit_without_asking = False  # set by a signal: close now, keep the recovery copy
        self._closed = False
        self.autosave_timer = QTimer(self)
        self.autosave_timer.setSingleShot(True)
        self.autosave_timer.setInterval(AUTOSAVE_MS)
        self.autosave_timer.timeout.connect(self.autosave)
        QShortcut(QKeySequence(Qt.Key.Key_Escape), self, self.puppet.stop).setContext(
            Qt.ShortcutContext.ApplicationShortcut
        )
        QShortcut(QKeySequence(Qt.Key.Key_Space), self, self.play_pause)  # the usual keys
        QShortcut(QKeySequence(Qt.Key.Key_R), self, self.timeline.record.click)
        for key, mode in (
            (Qt.Key.Key_D, "draw"),
            (Qt.Key.Key_P, "pose"),
            (Qt.Key.Key_F, "perform"),
        ):
            QShortcut(QKeySequence(key), self, lambda m=mode: self.set_mode(m))
        self._layers_seen = None
        self._mode_seen = session.mode
        self._last_send = self._last_status = 0.0
        self.hid_pen = None  # the direct HID source, when on
        self._hid_last = 0.0
        self.timer = QTimer(self)
        self.timer.setInterval(FRAME_MS)
        self.timer.timeout.connect(self.frame)
        self.timer.start()
        self.set_mode(session.mode)
        self.on_changed()
        self.say("draw, pose, bind poses to blocks, then perform: press Record to keep it")

    # -- toolbar -------------------------------------------------------------------------------

    def _build_toolbar(self) -> None:
        bar = self.addToolBar("main")
        bar.setMovable(False)

        def action(text: str, slot, shortcut=None, tip: str = "") -> QAction:
            a = QAction(text, self)
            if shortcut is not None:
                a.setShortcut(shortcut)
            a.setToolTip(tip or text)
            a.triggered.connect(slot)
            bar.addAction(a)
            return a

        action("New", self.new_character, QKeySequence.StandardKey.New, "draw a new character")
        action("Open…", self.open_dialog, QKeySequence.StandardKey.Open)
        action("Save", self.save, QKeySequence.StandardKey.Save)
        action("Save as…", self.save_as, QKeySequence.StandardKey.SaveAs)
        self.library = QComboBox()
        self.library.setToolTip("the character library: bundled characters and shows, and yours")
        self._fill_library()
        self.library.activated.connect(self._on_library)
        bar.addWidget(self.library)
        action("Keep character", self.keep_character, tip="add this character to your library")
        bar.addSeparator()
        self.undo_action = action("Undo", self.undo, QKeySequence.StandardKey.Undo)
        self.redo_action = action("Redo", self.redo, QKeySequence.StandardKey.Redo)
        bar.addSeparator()
        group = QActionGroup(self)
        self.mode_actions: dict[str, QAction] = {}
        for mode, text in MODES:
            a = QAction(text, self)
            a.setCheckable(True)
            a.triggered.connect(lambda _=False, m=mode: self.set_mode(m))
            group.addAction(a)
            bar.addAction(a)
            self.mode_actions[mode] = a
        self.root_action = action(
            "Set root", self.root_tool, tip="click a joint to make it the root"
        )
        action("Rest pose", self.rest_pose, tip="back to the pose as drawn")
        action("Fit", self.canvas.fit, tip="frame the character")
        bar.addSeparator()
        bar.addWidget(QLabel(" interpolator "))
        self.interpolator = QComboBox()
        self.interpolator.addItems(INTERPOLATORS)
        self.interpolator.setCurrentText(self.session.key_set.interpolator)
        self.interpolator.currentTextChanged.connect(self._on_interpolator)
        bar.addWidget(self.interpolator)
        action("Panel size…", self.panel_size, tip="columns and rows of the control panel")
        self.hid_action = action(
            "HID tablet", self.toggle_hid, tip="read the tablet directly (hidapi) for the panel"
        )
        self.hid_action.setCheckable(True)

    def _build_menus(self) -> None:
        menu = self.menuBar().addMenu("&File")
        for text, slot in (
            ("New character", self.new_character),
            ("Open…", self.open_dialog),
            ("Save", self.save),
            ("Save as…", self.save_as),
            ("Save character as…", self.save_character_as),
            ("Export…", self.export_dialog),
            ("Keep character in my library…", self.keep_character),
        ):
            menu.addAction(text, slot)
        menu.addAction("Recover…", lambda: self.offer_recovery(everything=True))
        menu.addSeparator()
        quit_action = menu.addAction("Quit", self.close)
        quit_action.setShortcut(QKeySequence.StandardKey.Quit)  # Ctrl-Q: asks, as closing does
        quit_action.setShortcutContext(Qt.ShortcutContext.ApplicationShortcut)
        edit = self.menuBar().addMenu("&Edit")
        edit.addAction(self.undo_action)
        edit.addAction(self.redo_action)

    def export_dialog(self) -> None:
        path, _ = QFileDialog.getSaveFileName(
            self,
            "Export the show",
            f"{self.session.state.name}.gif",
            "Animated GIF (*.gif);;MP4 video (*.mp4);;Joint angles (*.csv)",
        )
        if path:
            self.export_to(path)

    def export_to(self, path: str, size: tuple[int, int] = (640, 360)) -> bool:
        """The show as a GIF, MP4 or CSV (by the name's ending), as ``penpuppet export`` makes
        it, with a progress dialog that can cancel (nothing half-written is left)."""
        from PySide6.QtWidgets import QApplication, QProgressDialog

        from penpuppet import export

        show = self.session.show
        if show is None or not show.duration:
            self.say("nothing to export: record a take first")
            return False
        kind = Path(path).suffix.lower().lstrip(".")
        if kind not in ("gif", "mp4", "csv"):
            self.say(f"{path}: export makes .gif, .mp4 or .csv files")
            return False
        dialog = QProgressDialog(f"Exporting {Path(path).name}…", "Cancel", 0, 100, self)
        dialog.setMinimumDuration(300)

        class Cancelled(Exception):
            pass

        def progress(done: int, total: int) -> None:
            dialog.setValue(round(100 * done / max(total, 1)))
            QApplication.processEvents()
            if dialog.wasCanceled():
                raise Cancelled

        try:
            if kind == "csv":
                count = export.export_csv(show, path)
            elif kind == "gif":
                count = export.export_gif(show, path, 25.0, size, progress)
            else:
                count = export.export_mp4(show, path, 25.0, size, progress)
        except Cancelled:
            self.say("export cancelled")
            return False
        except (OSError, RuntimeError, ValueError) as e:
            self.say(f"cannot export {path}: {e}")
            return False
        finally:
            dialog.close()
        self.say(f"exported {path} ({count} {'rows' if kind == 'csv' else 'frames'})")
        return True

    def save_character_as(self) -> bool:
        from penpuppet.rig.files import save_rig

        rig = self.session.rig
        if rig is None:
            self.say("the character is not finished")
            return False
        path, _ = QFileDialog.getSaveFileName(
            self, "Save the character", f"{rig.name}.json", "penpuppet rig (*.json)"
        )
        if not path:
            return False
        try:
            save_rig(rig, path)
        except OSError as e:
            self.say(f"cannot save {path}: {e}")
            return False
        self.say(f"saved the character to {path}")
        return True

    def _fill_library(self) -> None:
        from penpuppet.rig.files import library_names as rigs
        from penpuppet.show.files import library_names as shows

        self.library.clear()
        self.library.addItem("Library…", None)
        for name in shows():
            self.library.addItem(f"show: {name}", ("show", name))
        for name in rigs():
            self.library.addItem(f"character: {name}", ("rig", name))
        folder = user_library()
        if folder.is_dir():
            for path in sorted(folder.glob("*.json")):
                self.library.addItem(f"mine: {path.stem}", ("file", str(path)))

    def _on_library(self, index: int) -> None:
        item = self.library.itemData(index)
        self.library.setCurrentIndex(0)
        if not item or not self.may_replace():
            return
        kind, name = item
        try:
            if kind == "show":
                from penpuppet.show.files import load_show

                self.load(load_show(name), None)
            else:
                from penpuppet.rig.files import load_rig

                rig = load_rig(name)
                self.load(show_of_rig(rig), None)
        except Exception as e:  # a user's file may be anything: say so, keep what is open
            self.say(f"cannot open {name}: {e}")

    # -- documents -----------------------------------------------------------------------------

    def load(self, show: Show, path: Path | None, modified: bool = False) -> None:
        """Opens ``show`` in place of the document (ask first: see ``may_replace``);
        ``modified``: it is not what ``path`` holds (restored after a crash)."""
        self.puppet.stop()
        s = self.session
        s.mode = "pose"
        s.open_document(state_of(show), path, modified)
        self._forget_recovery()
        self.canvas.forget_images()  # another show's, or changed on disk since
        self.canvas.fit()
        self.set_mode("pose")
        self.on_changed()
        self.say(f"{show.name}: {len(show.rig.joints)} joints, {len(show.layers)} layers")

    def new_character(self) -> None:
        if not self.may_replace():
            return
        self.puppet.stop()
        self.session.open_document(empty_state(), None)
        self._forget_recovery()
        self.canvas.fit()
        self.set_mode("draw")
        self.say(
            "click to place joints (each linked to the selected one); drag joint to joint to link"
        )

    def open_dialog(self) -> None:
        if not self.may_replace():
            return
        path, _ = QFileDialog.getOpenFileName(
            self, "Open a show or a character", "", "penpuppet (*.json)"
        )
        if path:
            self.open_path(path, asked=True)

    def open_path(self, path: str, asked: bool = False) -> bool:
        """Opens a show (or a character) file in place of the document, asking first about
        unsaved work (unless ``asked``) and about a recording cut off beside it."""
        from penpuppet.fileio import FileProblem, FormatError
        from penpuppet.show.recovery import open_show

        if not asked and not self.may_replace():
            return False
        try:
            opened = open_show(path)
            show = opened.show
            pending = opened.pending
            if pending is not None:
                show = self._offer_journal(Path(path), show, pending)
                if show is None:
                    return False
            self.load(show, Path(path))
            return True
        except (FormatError, FileProblem, ValueError, OSError) as e:
            try:
                from penpuppet.rig.files import load_rig

                rig = load_rig(path)
                self.load(show_of_rig(rig), None)
                return True
            except (FormatError, FileProblem, ValueError, OSError):
                pass
            QMessageBox.warning(self, "penpuppet", f"cannot open {path}:\n{e}")
            return False

    def _offer_journal(self, path: Path, show: Show, pending) -> Show | None:
        """A show with a journal beside it (a recording cut off): Recover folds the take into
        the show file (``recovery.recover``: validated, read back, then the journal goes), Open
        without it leaves the journal as it is; Cancel opens nothing (None)."""
        from penpuppet.fileio import FileProblem
        from penpuppet.show.recovery import recover

        if pending.holder is not None:
            self.say(pending.describe())
            return show
        if pending.problem is not None:
            answer = self.ask(
                "A recording cut off",
                f"{pending.describe()}\n\nOpen the show without it?",
                ("Open without it", "Cancel"),
            )
            return show if answer == "Open without it" else None
        what = (
            f"{path.name} has a take that was cut off: {pending.samples} samples "
            f"({pending.seconds:.2f} s) for layer {pending.layer!r}."
            if pending.samples
            else f"{path.name} has the journal of a recording that holds no sample."
        )
        if pending.dropped:
            what += f"\n({pending.dropped})"
        answer = self.ask(
            "A recording cut off",
            what + "\n\nRecover it into the show?",
            ("Recover", "Open without it", "Cancel"),
        )
        if answer == "Cancel":
            return None
        if answer != "Recover":
            return show
        try:
            done = recover(path)
        except FileProblem as e:
            self.ask("Recovery failed", f"{e}", ("OK",))
            return None
        if done is None:
            return show
        self.say(done.describe(path))
        return done.show if done.show is not None else show

    def save(self) -> bool:
        s = self.session
        if s.path is None:
            return self.save_as()
        return self.save_to(s.path)

    def save_as(self) -> bool:
        path, _ = QFileDialog.getSaveFileName(
            self, "Save the show", f"{self.session.state.name}.json", "penpuppet show (*.json)"
        )
        return bool(path) and self.save_to(Path(path))

    def save_to(self, path: Path) -> bool:
        from penpuppet.fileio import FileProblem

        try:
            self.session.save(path)
        except (OSError, ValueError, FileProblem) as e:
            self.say(f"cannot save {path}: {e}")
            return False
        self.say(f"saved {path}")
        self._forget_recovery()  # the file has it all
        self._update_title()
        return True

    # -- unsaved work and recovery -------------------------------------------------------------

    def ask(self, title: str, text: str, buttons: tuple[str, ...]) -> str:
        """Every question the window asks: the text of the button pressed (the last one, the
        safe choice, if the box is closed). Tests replace this method."""
        box = QMessageBox(QMessageBox.Icon.Question, title, text, parent=self)
        pressed = {box.addButton(b, QMessageBox.ButtonRole.ActionRole): b for b in buttons}
        box.setDefaultButton(next(iter(pressed)))
        box.setEscapeButton(list(pressed)[-1])
        box.exec()
        return pressed.get(box.clickedButton(), buttons[-1])

    def may_replace(self) -> bool:
        """Whether the document may be replaced: no unsaved work, or the user saved it or
        gave it up (Save / Discard / Cancel). A recording going on ends first."""
        s = self.session
        self._end_recording()
        if not s.modified:
            return True
        name = s.path.name if s.path is not None else s.state.name
        answer = self.ask(
            "Unsaved changes",
            f"{name} has changes that are not saved. Save them?",
            ("Save", "Discard", "Cancel"),
        )
        if answer == "Save":
            return self.save()
        # Discard: the recovery copy goes when the document is replaced (load, New, close): if
        # what follows is cancelled (a file dialog, a broken file), the work stays, guarded
        return answer == "Discard"

    def _entry(self) -> Entry:
        if self.recovery is None:
            self.recovery = Entry()
        return self.recovery

    def _forget_recovery(self) -> None:
        """The document's recovery copy is not needed (saved, given up, or replaced)."""
        self.autosave_timer.stop()
        if self.recovery is not None and self.session.recording is None:
            self.recovery.clear()
            if self._stale_journal:
                self.recovery.journal_file.unlink(missing_ok=True)
                self._stale_journal = False

    def autosave(self) -> bool:
        """Writes the recovery copy of the document now (the timer calls this a few seconds
        after the last edit). Not during a drag or a recording (the copy the journal goes with
        must stay as it is); an unmodified document needs none. A drawing that is not a valid
        rig cannot be saved as a show: the last valid copy stays, and that is said."""
        s = self.session
        if s.dragging or s.recording is not None:
            self.autosave_timer.start()
            return False
        if not s.modified:
            self._forget_recovery()
            return False
        show = s.show
        if show is None:  # an unfinished drawing: the last valid copy (if any) is kept
            return False
        from penpuppet.fileio import FileProblem

        try:
            entry = self._entry()
            entry.save(show, s.path)
        except (FileProblem, OSError, ValueError) as e:
            self.say(f"cannot write the recovery copy: {e}")
            return False
        if self._stale_journal:  # the copy has the take now
            entry.journal_file.unlink(missing_ok=True)
            self._stale_journal = False
        return True

    def _start_journal(self, show: Show, layer, take: dict) -> TakeSink | None:
        """The session's recorder: a copy of the show as the take starts, then its journal
        beside it. When that cannot be (a full disk...), the take is recorded in memory only,
        and that is said."""
        from penpuppet.fileio import FileProblem
        from penpuppet.show.journal import layer_header

        self.autosave_timer.stop()
        try:
            entry = self._entry()
            if self._stale_journal:
                raise FileProblem(entry.journal_file, None, "an earlier take is still in it")
            header = {"layer": layer_header(layer), "take": take}
            journal = entry.journal(show, self.session.path, header)
        except (FileProblem, OSError, ValueError) as e:
            self.say(f"cannot journal the take ({e}): it is recorded in memory only")
            return None

        def finished(sink: JournalSink) -> None:
            self._stale_journal = sink.kept
            if not self.session.modified:
                self._forget_recovery()

        sink = JournalSink(entry, journal, self.say, finished)
        return sink

    def offer_recovery(self, everything: bool = False) -> bool:
        """Offers what a crash left in the recovery folder: Restore (opens it, modified, its
        original file the save target), Discard (removes it) or Later (keeps it). Returns
        whether a document was restored; after one, the rest wait (unless ``everything``,
        from the menu, which shows them all; a restore still ends it)."""
        from penpuppet.fileio import FileProblem

        found = pending_entries()  # this window's own entry is locked: not among them
        if not found and everything:
            self.say("nothing to recover")
        for entry in found:
            answer = self.ask(
                "Recover unsaved work",
                f"penpuppet stopped before this was saved:\n{entry.describe()}",
                ("Restore", "Discard", "Later"),
            )
            if answer == "Discard":
                entry.discard()
                continue
            if answer != "Restore":
                continue
            if not self.may_replace():
                return False
            whole = True
            try:
                show, said = entry.restore()
            except (FileProblem, OSError, ValueError) as e:
                try:  # the take cannot be folded in: the document may still be
                    show, said = entry.restore(with_take=False)
                except (FileProblem, OSError, ValueError):
                    self.ask("Recovery failed", f"{e}\n\nThe recovery copy is kept.", ("OK",))
                    continue
                answer = self.ask(
                    "Recovery failed",
                    f"{e}\n\nRestore the document without the take? (The take's journal "
                    "is kept in the recovery folder.)",
                    ("Restore without the take", "Later"),
                )
                if answer != "Restore without the take":
                    continue
                whole = False
            self.load(show, entry.original, modified=True)
            if self.autosave() and whole:  # this window's own copy has it: the old entry goes
                entry.discard()
            if said:
                self.say(said)
            self._update_title()
            return True
        return False

    def _update_title(self) -> None:
        s = self.session
        name = s.path.name if s.path is not None else "untitled"
        title = f"{name}[*] — penpuppet"
        if self.windowTitle() != title:
            self.setWindowTitle(title)
        if self.isWindowModified() != s.modified:
            self.setWindowModified(s.modified)

    def keep_character(self) -> None:
        from penpuppet.rig.files import save_rig

        rig = self.session.rig
        if rig is None:
            self.say("the character is not finished")
            return
        name, ok = QInputDialog.getText(self, "Keep character", "Name:", text=rig.name)
        if not ok or not name.strip():
            return
        folder = user_library()
        folder.mkdir(parents=True, exist_ok=True)
        safe = "".join(c if c.isalnum() or c in "-_" else "_" for c in name.strip())
        save_rig(rig, folder / f"{safe}.json")
        self._fill_library()
        self.say(f"{name} is in your library ({folder})")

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
        refit = (self._mode_seen == "perform") != (mode == "perform")  # the view: the motion
        s.mode = self._mode_seen = mode
        if mode != "perform":
            s.pause()
            s.lift()
        self.mode_actions[mode].setChecked(True)
        self.canvas.root_tool = False
        if refit:
            self.canvas.fit()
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
            self.session.set_interpolator(name)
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
        self.session.set_panel_size(cols, rows)
        self.on_changed()

    def toggle_hid(self, on: bool, backend=None) -> bool:
        """The direct HID pen source drives the panel (performing), or stops doing so."""
        from penpuppet.gui.hid_pen import HidPen
        from penpuppet.pen.hid.decoder import NoPen
        from penpuppet.pen.hid.device import TabletError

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

    def on_changed(self) -> None:
        s = self.session
        self._on_state()
        if s.mode != self._mode_seen:  # the timeline's play and record switch to perform
            refit = (s.mode == "perform") != (self._mode_seen == "perform")
            self._mode_seen = s.mode
            self.mode_actions[s.mode].setChecked(True)
            if refit:
                self.canvas.fit()
        names = {j.name for j in s.state.drawing.joints}
        if self.canvas.selected is not None and self.canvas.selected not in names:
            self.canvas.selected = None  # undone, or removed
        if self.skin.joint is not None and self.skin.joint not in names:
            self.skin.show_joint(None)
        self.undo_action.setEnabled(bool(s.undo_stack))
        self.redo_action.setEnabled(bool(s.redo_stack))
        if self.interpolator.currentText() != s.key_set.interpolator:
            self.interpolator.blockSignals(True)
            self.interpolator.setCurrentText(s.key_set.interpolator)
            self.interpolator.blockSignals(False)
        self.canvas.update()
        self.panel.update()
        self.timeline.tick()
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
        if moving:
            self.canvas.update()
            self.timeline.tick()
        now = time.monotonic()
        if self.puppet.connected and now - self._last_send >= 0.02:
            show = s.show
            if show is None or not same_tree(self.puppet.output.rig, show.rig):  # its channels
                self.puppet.stop()  # are the old joints': going on would drive the wrong servos
                self.say("the character changed: the puppet stopped; connect again")
                return
            self._last_send = now
            self.puppet.send(s.shown_pose())
            if now - self._last_status >= 0.25:
                self._last_status = now
                self.puppet.refresh()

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


def same_tree(a, b) -> bool:
    """Whether two rigs drive a puppet alike: the same joints, drawn alike, and links."""
    return a is b or (a.joints, a.links, a.root) == (b.joints, b.links, b.root)


def make_window(show: Show | None, output: str = "sim", path: Path | None = None) -> MainWindow:
    session = Session(state_of(show) if show is not None else empty_state(), time.monotonic)
    session.path = path
    window = MainWindow(session, output)
    if show is None:
        window.set_mode("draw")
    return window
