"""The app's recovery folder: what a crash would otherwise lose. No Qt here.

Each open document has an entry in ``$XDG_STATE_HOME/penpuppet/recovery`` (by default
``~/.local/state/penpuppet/recovery``), named ``<id>``:

- ``<id>.json``: a copy of the document, written with ``save_show`` (validated by the loader,
  written atomically) at the start of each recording and after edits (the window debounces it);
- ``<id>.json.journal``: the journal of the take being recorded, beside that copy, so that
  ``recovery.recover(copy)`` folds the take into it exactly as ``penpuppet recover`` would;
- ``<id>.meta.json``: which file the document came from (its save target), its name, when the
  copy was written, and the folder its relative skin images are in;
- ``<id>.lock``: held (``flock``) by the window that owns the entry for as long as it lives,
  so that another window or process never offers an entry that is still in use.

An entry whose lock is free and whose journal (if any) nobody records into belongs to a process
that is gone: :func:`pending_entries` finds them, and the app offers them on its next start.
A clean save, a discard or a clean quit removes the entry.
"""

from __future__ import annotations

import contextlib
import fcntl
import json
import math
import os
import secrets
import time
from collections.abc import Callable
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

from penpuppet.fileio import FileProblem, read_json, write_atomic
from penpuppet.show.files import load_show_file, save_show
from penpuppet.show.journal import MAX_VALUE, journal_path
from penpuppet.show.model import Show
from penpuppet.show.recording import Journal
from penpuppet.show.recovery import Pending, inspect, recover

META_FORMAT = "penpuppet-recovery"


def recovery_dir() -> Path:
    """$XDG_STATE_HOME/penpuppet/recovery (default ~/.local/state/penpuppet/recovery)."""
    base = os.environ.get("XDG_STATE_HOME") or os.path.join(Path.home(), ".local", "state")
    return Path(base) / "penpuppet" / "recovery"


def _lock(path: Path, exclusive: bool) -> int | None:
    """An open, flocked descriptor of ``path`` (created), or None when another holds it."""
    fd = os.open(path, os.O_RDWR | os.O_CREAT | os.O_CLOEXEC | os.O_NOFOLLOW, 0o600)
    try:
        fcntl.flock(fd, (fcntl.LOCK_EX if exclusive else fcntl.LOCK_SH) | fcntl.LOCK_NB)
    except BlockingIOError:
        os.close(fd)
        return None
    return fd


class Entry:
    """The recovery entry of one open document; its lock is held until :meth:`release`."""

    def __init__(self, folder: Path | None = None, ident: str | None = None) -> None:
        self.folder = folder if folder is not None else recovery_dir()
        self.folder.mkdir(parents=True, exist_ok=True)
        self.ident = ident or f"{os.getpid()}-{int(time.time())}-{secrets.token_hex(3)}"
        fd = _lock(self.folder / f"{self.ident}.lock", exclusive=True)
        if fd is None:
            raise FileProblem(self.folder / f"{self.ident}.lock", None, "is in use")
        self._fd: int | None = fd
        self.original: Path | None = None  # the document's file, its save target

    @property
    def copy(self) -> Path:
        return self.folder / f"{self.ident}.json"

    @property
    def journal_file(self) -> Path:
        return journal_path(self.copy)

    @property
    def meta(self) -> Path:
        return self.folder / f"{self.ident}.meta.json"

    def save(self, show: Show, original: Path | None) -> None:
        """Writes the copy of the document, then its sidecar. Raises FileProblem (or the
        loader's FormatError) when it cannot; the entry is then as it was."""
        save_show(show, self.copy)
        self.original = original
        meta = {
            "format": META_FORMAT,
            "version": 1,
            "original": None if original is None else os.fspath(Path(original).absolute()),
            "name": show.name,
            "folder": show.folder,
            "saved": time.time(),
            "pid": os.getpid(),
        }
        write_atomic(self.meta, json.dumps(meta, indent=1) + "\n", kind=META_FORMAT)

    def journal(self, show: Show, original: Path | None, header: dict[str, Any]) -> Journal:
        """Starts the journal of a take, beside a fresh copy of ``show`` (a journal always
        has its show: the copy is what recovery folds the take into)."""
        self.save(show, original)
        return Journal(self.journal_file, header, show=self.copy)

    def clear(self) -> None:
        """Removes the copy and its sidecar (the document is safe in its file, or given up);
        a journal still there is left alone (only its recorder removes it)."""
        for p in (self.meta, self.copy):
            with contextlib.suppress(FileNotFoundError):
                p.unlink()

    def release(self, keep: bool) -> None:
        """Lets the entry go: kept (to be offered on the next start) or removed."""
        if self._fd is None:
            return
        if not keep or not self.copy.exists():
            self.clear()
            with contextlib.suppress(FileNotFoundError):
                (self.folder / f"{self.ident}.lock").unlink()
        os.close(self._fd)
        self._fd = None


@dataclass(frozen=True)
class Found:
    """An entry left by a process that is gone."""

    folder: Path
    ident: str
    original: Path | None
    name: str
    saved: float
    folder_of_images: str | None
    pending: Pending | None  # its journal: a take cut off

    @property
    def copy(self) -> Path:
        return self.folder / f"{self.ident}.json"

    def describe(self) -> str:
        what = f"{self.name!r}" + (f" ({self.original})" if self.original else " (never saved)")
        when = time.strftime("%Y-%m-%d %H:%M", time.localtime(self.saved))
        text = f"{what}, as it was at {when}"
        if self.pending is not None and self.pending.samples:
            p = self.pending
            text += f", with a take cut off: {p.samples} samples ({p.seconds:.2f} s)"
            if p.layer:
                text += f" for layer {p.layer!r}"
        if self.pending is not None and self.pending.problem:
            text += f"; its take cannot be recovered: {self.pending.problem}"
        return text

    def restore(self, with_take: bool = True) -> tuple[Show, str | None]:
        """The document, with the take of its journal folded in (``recovery.recover``: checked
        by the loader and read back before the journal goes), its skin images where they
        were; and what recovery said, if anything. Raises FileProblem (the entry is kept).
        ``with_take=False``: the copy as it is, the journal left alone."""
        said = None
        if with_take and os.path.lexists(journal_path(self.copy)):
            done = recover(self.copy)
            if done is not None and done.already:
                said = "its take was in it already"
            elif done is not None and done.samples:
                said = f"with the take that was cut off: {done.samples} samples"
                said += f"; {done.dropped}" if done.dropped else ""
            elif done is not None:
                said = "its journal held no sample"
        show = load_show_file(self.copy)
        if self.folder_of_images is not None:
            show = replace(show, folder=self.folder_of_images)
        return show, said

    def discard(self) -> None:
        """Removes the entry (the journal too: its take is given up)."""
        for p in (
            journal_path(self.copy),
            self.copy,
            self.folder / f"{self.ident}.meta.json",
            self.folder / f"{self.ident}.lock",
        ):
            with contextlib.suppress(FileNotFoundError):
                p.unlink()


def nothing_to_recover(folder: Path | None = None) -> str:
    """Why there is nothing to recover, in one line: no entry at all, or those there belong to
    windows still open (or takes being recorded now). Only reads."""
    folder = folder if folder is not None else recovery_dir()
    waiting = len(pending_entries(folder))
    if waiting:
        return f"{waiting} to recover in {folder}"
    busy = len(list(folder.glob("*.meta.json"))) if folder.is_dir() else 0
    if busy:
        windows = "a window" if busy == 1 else f"{busy} windows"
        return f"nothing to recover: the copies in {folder} belong to {windows} open now"
    return f"nothing to recover: no unsaved work was left behind (in {folder})"


def pending_entries(folder: Path | None = None) -> list[Found]:
    """The entries whose process is gone (their lock free, nobody recording into their
    journal), newest first. Only reads (taking and dropping a shared lock)."""
    folder = folder if folder is not None else recovery_dir()
    if not folder.is_dir():
        return []
    out: list[Found] = []
    for meta in folder.glob("*.meta.json"):
        ident = meta.name.removesuffix(".meta.json")
        copy = folder / f"{ident}.json"
        lock = folder / f"{ident}.lock"
        if lock.exists():
            fd = _lock(lock, exclusive=False)
            if fd is None:
                continue  # its window is open
            os.close(fd)
        if not copy.exists():
            continue
        pending = inspect(copy)
        if pending is not None and pending.holder is not None:
            continue  # being recorded into right now
        try:
            data = read_json(meta)
        except FileProblem:
            data = {}
        if not isinstance(data, dict):
            data = {}
        original = data.get("original")
        saved = data.get("saved")
        folder_of_images = data.get("folder")
        out.append(
            Found(
                folder,
                ident,
                Path(original) if isinstance(original, str) else None,
                str(data.get("name", ident))[:200],
                float(saved) if isinstance(saved, int | float) else copy.stat().st_mtime,
                folder_of_images if isinstance(folder_of_images, str) else None,
                pending,
            )
        )
    out.sort(key=lambda f: -f.saved)
    return out


class JournalSink:
    """A take's samples into the entry's journal (a ``session.TakeSink``). A journal that
    cannot be written says so once through ``say`` and the take goes on in memory."""

    def __init__(
        self,
        entry: Entry,
        journal: Journal,
        say: Callable[[str], None],
        finished: Callable[[JournalSink], None] | None = None,
    ) -> None:
        self.entry, self.journal, self.say, self.finished = entry, journal, say, finished
        self.failed = False
        self.last = -math.inf  # the time of the last sample written
        self.kept = False  # the journal stayed: the copy with the take could not be written

    def add(self, t: float, *values: float) -> None:
        # the journal's reader stops at the first sample not later than the one before (or
        # before the take, or not a number): such a sample is left out here, so that the
        # ones after it are not lost with it
        if self.failed or not (t >= 0 and t > self.last and all(map(math.isfinite, values))):
            return
        self.last = t
        try:
            self.journal.add(t, *(min(max(v, -MAX_VALUE), MAX_VALUE) for v in values))
        except FileProblem as e:
            self.failed = True
            self.journal.close()  # what is in it is kept, for recovery
            self.say(f"{e}: the take goes on in memory only")

    def finish(self, show: Show | None) -> None:
        self._finish(show)
        if self.finished is not None:
            self.finished(self)

    def _finish(self, show: Show | None) -> None:
        """The take is in the document (``show``; None: no take was kept): the copy is
        written with it, then the journal goes. If the copy cannot be written, the journal
        is kept beside the old copy, whole, so that the take can still be recovered."""
        if show is not None:
            try:
                self.entry.save(show, self.entry.original)
            except (FileProblem, OSError, ValueError) as e:
                self.journal.close()
                self.kept = True
                self.say(f"cannot write the recovery copy ({e}): the take's journal is kept")
                return
        if self.failed:  # closed already; the copy has what it held (or it was given up)
            with contextlib.suppress(FileNotFoundError):
                self.journal.path.unlink()
            return
        self.journal.discard()
