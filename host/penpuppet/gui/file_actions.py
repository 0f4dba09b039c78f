"""Documents in the window: open, save, export, the character on its own; every file dialog."""

from __future__ import annotations

import os
from pathlib import Path

from PySide6.QtWidgets import (
    QApplication,
    QFileDialog,
    QInputDialog,
    QMessageBox,
    QProgressDialog,
)

from penpuppet.fileio import FileProblem, FormatError
from penpuppet.gui.document import empty_state, show_of_rig, state_of
from penpuppet.gui.window_parts import WindowParts
from penpuppet.rig.files import load_rig, save_rig
from penpuppet.show.model import Show
from penpuppet.show.recovery import open_show, recover


def user_library() -> Path:
    """Where the user's own characters go: $XDG_DATA_HOME/penpuppet/characters."""
    base = os.environ.get("XDG_DATA_HOME") or os.path.join(Path.home(), ".local", "share")
    return Path(base) / "penpuppet" / "characters"


class FileActions(WindowParts):
    """Opening, saving and exporting (part of :class:`~penpuppet.gui.window.MainWindow`)."""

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
            "click to place joints (each linked to the selected one; Esc: one on its own); "
            "drag joint to joint to link"
        )

    def open_dialog(self) -> None:
        if not self.may_replace():
            return
        path, _ = QFileDialog.getOpenFileName(
            self, "Open a show or a character", self.suggested(""), "penpuppet (*.json)"
        )
        if path:
            self.open_path(path, asked=True)

    def add_audio_dialog(self) -> None:
        """Edit > Add audio…: a sound file becomes a track of the show, copied beside it."""
        s = self.session
        if s.recording is not None:
            self.say("end the recording first")
            return
        if s.path is None:
            self.say("save the show first: its audio is copied beside it")
            return
        path, _ = QFileDialog.getOpenFileName(
            self, "Add audio", self.suggested(""), "sound (*.wav *.flac *.ogg *.mp3)"
        )
        if not path:
            return
        try:
            track = s.add_audio(path)
        except ValueError as e:
            self.say(str(e))
            return
        self.timeline.refresh()
        self.say(f"{track.file}: a track from the show's start (right-click it to mute or move)")
        self.on_changed()

    def open_path(self, path: str, asked: bool = False) -> bool:
        """Opens a show (or a character) file in place of the document, asking first about
        unsaved work (unless ``asked``) and about a recording cut off beside it."""
        if not asked and not self.may_replace():
            return False
        try:
            opened = open_show(path)
            show: Show | None = opened.show
            pending = opened.pending
            if pending is not None:
                show = self._offer_journal(Path(path), opened.show, pending)
                if show is None:
                    return False
            assert show is not None
            self.load(show, Path(path))
            if pending is not None and self.journal_note:
                self.say(self.journal_note)  # what recovery did, not just what was opened
            return True
        except (FormatError, FileProblem, ValueError, OSError) as e:
            try:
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
        without it leaves the journal as it is; Cancel opens nothing (None). What was done is
        said, and kept in ``journal_note`` (to be said again once the show is open)."""
        self.journal_note = None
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
            self.journal_note = f"{path.name}: its journal has gone: nothing to recover"
            self.say(self.journal_note)
            return show
        self.journal_note = done.describe(path)
        self.say(self.journal_note)
        return done.show if done.show is not None else show

    def save(self) -> bool:
        s = self.session
        if s.path is None:
            return self.save_as()
        return self.save_to(s.path)

    def suggested(self, name: str) -> str:
        """Where a file dialog starts: beside the show's file, else in the home folder (not
        wherever the app was started from)."""
        s = self.session
        folder = s.path.parent if s.path is not None else Path.home()
        return str(folder / name)

    def save_as(self) -> bool:
        path, _ = QFileDialog.getSaveFileName(
            self,
            "Save the show",
            self.suggested(f"{self.session.state.name}.json"),
            "penpuppet show (*.json)",
        )
        return bool(path) and self.save_to(Path(path))

    def save_to(self, path: Path) -> bool:
        try:
            self.session.save(path)
        except (OSError, ValueError, FileProblem) as e:
            self.say(f"cannot save {path}: {e}")
            return False
        self.say(f"saved {path}")
        self._forget_recovery()  # the file has it all
        self._update_title()
        return True

    def export_dialog(self) -> None:
        path, _ = QFileDialog.getSaveFileName(
            self,
            "Export the show",
            self.suggested(f"{self.session.state.name}.gif"),
            "Animated GIF (*.gif);;MP4 video (*.mp4);;Joint angles (*.csv)",
        )
        if path:
            self.export_to(path)

    def export_to(self, path: str, size: tuple[int, int] = (640, 360)) -> bool:
        """The show as a GIF, MP4 or CSV (by the name's ending), as ``penpuppet export`` makes
        it, with a progress dialog that can cancel (nothing half-written is left)."""
        from penpuppet import export  # Pillow and the encoders: loaded when an export is made

        show = self.session.show
        if show is None or not show.duration:
            self.say("nothing to export: record a take first")
            return False
        kind = Path(path).suffix.lower().lstrip(".")
        if kind not in ("gif", "mp4", "csv"):
            self.say(f"{path}: export makes .gif, .mp4 or .csv files")
            return False
        skeleton = self.canvas.skeleton  # as the View menu shows it: the skins alone, or not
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
                count = export.export_gif(show, path, 25.0, size, progress, skeleton)
            else:
                count = export.export_mp4(show, path, 25.0, size, progress, skeleton)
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
        rig = self.session.rig
        if rig is None:
            self.say("the character is not finished")
            return False
        path, _ = QFileDialog.getSaveFileName(
            self, "Save the character", self.suggested(f"{rig.name}.json"), "penpuppet rig (*.json)"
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

    def keep_character(self) -> None:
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
