"""Unsaved work and recovery in the window.

Nothing is lost (see ``recovery``): a take is journaled as it is performed, beside a copy of
the document in the recovery folder, and the copy follows the edits a few seconds after they
stop; what a crash leaves there is offered on the next start. Before anything replaces unsaved
work (New, Open, a Library pick, Quit, closing the window) the window asks Save / Discard /
Cancel; every question goes through :meth:`Unsaved.ask`. The title shows the file and a
modified marker.
"""

from __future__ import annotations

import time

from PySide6.QtWidgets import QMessageBox

from penpuppet.fileio import FileProblem
from penpuppet.gui.recording import TakeSink
from penpuppet.gui.recovery import Entry, Found, JournalSink, nothing_to_recover, pending_entries
from penpuppet.gui.window_parts import WindowParts
from penpuppet.show.journal import layer_header
from penpuppet.show.model import Show

AUTOSAVE_MS = 3000  # the recovery copy is written after this long without an edit


class Unsaved(WindowParts):
    """Asking before work is lost, and the recovery copy (part of
    :class:`~penpuppet.gui.window.MainWindow`)."""

    # -- unsaved work and recovery -------------------------------------------------------------

    def ask(self, title: str, text: str, buttons: tuple[str, ...]) -> str:
        """Every question the window asks: the text of the button pressed (the last one, the
        safe choice, if the box is closed). Tests replace this method."""
        box = QMessageBox(QMessageBox.Icon.Question, title, text, parent=self)
        pressed = {box.addButton(b, QMessageBox.ButtonRole.ActionRole): b for b in buttons}
        box.setDefaultButton(next(iter(pressed)))
        box.setEscapeButton(list(pressed)[-1])
        box.exec()
        clicked = box.clickedButton()
        return next((b for button, b in pressed.items() if button == clicked), buttons[-1])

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
        """Offers, one after another, what crashes left in the recovery folder: Restore (opens
        it, modified, its original file the save target), Discard (removes it) or Later (keeps
        it). Once one is restored the window holds it, so each one after it is offered to be
        kept for later (File > Recover...) or discarded. Says what was done, or (asked from
        the menu, ``everything``) why there is nothing. Whether a document was restored."""
        found = pending_entries()  # this window's own entry is locked: not among them
        if not found:
            if everything:
                self.say(nothing_to_recover())
            return False
        restored: str | None = None
        done: list[str] = []
        kept = discarded = 0
        for i, entry in enumerate(found, 1):
            title = "Recover unsaved work" + (f" ({i} of {len(found)})" if len(found) > 1 else "")
            if restored is not None:
                answer = self.ask(
                    title,
                    f"penpuppet also stopped before this was saved:\n{entry.describe()}\n\n"
                    f"The window holds {restored} now. Keep this for later (File > Recover… "
                    "offers it again), or discard it?",
                    ("Keep for later", "Discard"),
                )
                if answer == "Discard":
                    entry.discard()
                    discarded += 1
                else:
                    kept += 1
                continue
            answer = self.ask(
                title,
                f"penpuppet stopped before this was saved:\n{entry.describe()}",
                ("Restore", "Discard", "Later"),
            )
            if answer == "Discard":
                entry.discard()
                discarded += 1
                continue
            if answer != "Restore" or not self.may_replace():
                kept += 1
                continue
            result = self._restore(entry)
            if result is None:
                kept += 1  # (its copy stays: said in the question that followed)
                continue
            restored = entry.original.name if entry.original is not None else repr(entry.name)
            done.append(result)
        if kept:
            them = "them" if kept > 1 else "it"
            done.append(f"{kept} kept for later (File > Recover… offers {them})")
        if discarded:
            done.append(f"{discarded} discarded")
        self.say("; ".join(done) if done else "nothing restored")
        return restored is not None

    def _restore(self, entry: Found) -> str | None:
        """Opens a recovery entry (its take folded in when it has one), asking what to do when
        the take cannot be; what was restored, in words, or None when nothing was."""
        whole = True
        try:
            show, said = entry.restore()
        except (FileProblem, OSError, ValueError) as e:
            try:  # the take cannot be folded in: the document may still be
                show, said = entry.restore(with_take=False)
            except (FileProblem, OSError, ValueError):
                self.ask("Recovery failed", f"{e}\n\nThe recovery copy is kept.", ("OK",))
                return None
            answer = self.ask(
                "Recovery failed",
                f"{e}\n\nRestore the document without the take? (The take's journal "
                "is kept in the recovery folder.)",
                ("Restore without the take", "Later"),
            )
            if answer != "Restore without the take":
                return None
            whole = False
        self.load(show, entry.original, modified=True)
        if self.autosave() and whole:  # this window's own copy has it: the old entry goes
            entry.discard()
        self._update_title()
        when = time.strftime("%H:%M", time.localtime(entry.saved))
        what = entry.original.name if entry.original is not None else repr(entry.name)
        text = f"restored {what} as it was at {when}, not saved yet"
        if said:
            text += f" ({said})"
        elif not whole:
            text += " without its take (its journal is kept)"
        return text

    def _update_title(self) -> None:
        s = self.session
        name = s.path.name if s.path is not None else (s.state.name or "untitled")
        title = f"{name}[*] — penpuppet"
        if self.windowTitle() != title:
            self.setWindowTitle(title)
        if self.isWindowModified() != s.modified:
            self.setWindowModified(s.modified)
