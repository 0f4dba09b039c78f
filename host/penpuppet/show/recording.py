"""Recording that survives a crash: a take goes into its show file, its samples into a journal
beside the show as they arrive (the journal's format, lock and reading: ``journal``).

- Every sample is handed to the operating system as it is added, so killing the process
  (``kill -9``) loses nothing that was added; a background thread syncs the file to the disk
  every ``SYNC_SECONDS``, so a power cut loses at most ``SYNC_PROMISE`` of the take.
- The journal is locked before it is touched (``journal.Lock``); a take cut off stays in it
  for ``penpuppet recover`` (``recovery``).
"""

from __future__ import annotations

import json
import math
import os
import socket
import threading
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

from penpuppet.fileio import FileProblem, check_writable, output_target
from penpuppet.perform.layers import Layer
from penpuppet.perform.takes import (
    ChannelSamples,
    ChannelTake,
    DirectTake,
    PenTake,
    Samples,
    Take,
)
from penpuppet.show.attached import save_show_as
from penpuppet.show.files import save_show
from penpuppet.show.journal import (
    JOURNAL_FORMAT,
    JOURNAL_VERSION,
    MAX_START,
    MAX_VALUE,
    JournalError,
    Lock,
    journal_path,
    layer_header,
    read_journal,
)
from penpuppet.show.model import Show
from penpuppet.show.recovery import inspect, recover

SYNC_PROMISE = 0.25  # the longest a sample may wait in the page cache before it is on the disk
SYNC_SECONDS = 0.2  # how often the thread syncs: room under the promise for a slow fsync


class Journal:
    """Appends samples to a journal file; see the module's docstring for what is promised."""

    def __init__(
        self,
        path: Path,
        header: dict[str, Any],
        clock: Callable[[], float] = time.monotonic,
        *,
        sync_seconds: float = SYNC_SECONDS,
        show: str | os.PathLike[str] | None = None,
        lock: Lock | None = None,
    ) -> None:
        self.path = Path(path)
        self._clock = clock
        self._sync_seconds = sync_seconds
        self._lock = threading.Lock()
        self._held = lock if lock is not None else Lock(self.path, show)
        self._fd = self._held.fd
        self._dirty = False
        self._error: OSError | None = None
        self.synced_at = clock()
        self.samples = 0
        head = {
            "format": JOURNAL_FORMAT,
            "version": JOURNAL_VERSION,
            **header,
            "pid": os.getpid(),
            "host": socket.gethostname(),
            "started": time.time(),
        }
        try:
            if not self._held.empty():
                raise JournalError(
                    self.path,
                    None,
                    "holds a take that was not recovered: run `penpuppet recover "
                    f"{show or self.path.name.removesuffix('.journal')}` first",
                )
            os.ftruncate(self._fd, 0)  # nothing in it to lose: empty, or cut off in its header
            self._write((json.dumps(head) + "\n").encode())
            os.fsync(self._fd)
        except OSError as e:
            self._held.release(remove=True)
            raise JournalError(
                self.path, None, f"cannot start the journal: {e.strerror or e}"
            ) from None
        except BaseException:
            self._held.release(remove=self._held.created)
            raise
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._syncer, name="journal-sync", daemon=True)
        self._thread.start()

    @property
    def error(self) -> OSError | None:
        """A write or sync that failed (the recording's journal is not whole on disk)."""
        return self._error

    def _write(self, data: bytes) -> None:
        view = memoryview(data)
        while view:
            n = os.write(self._fd, view)
            view = view[n:]

    def add(self, t: float, *values: float) -> None:
        """Writes one sample through to the operating system; raises JournalError if it cannot
        (a full disk, an I/O error), so that the recording stops loudly."""
        line = "[" + ",".join(repr(float(v)) for v in (t, *values)) + "]\n"
        with self._lock:
            if self._error is not None:
                raise self._failed(self._error)
            try:
                self._write(line.encode())
            except OSError as e:
                self._error = e
                raise self._failed(e) from None
            self._dirty = True
            self.samples += 1

    def _failed(self, e: OSError) -> JournalError:
        return JournalError(
            self.path,
            None,
            f"cannot write the journal ({e.strerror or e}): the recording stopped after "
            f"{self.samples} samples",
        )

    def sync(self) -> None:
        with self._lock:
            if self._fd < 0 or self._error is not None:
                return
            if self._dirty:
                try:
                    os.fsync(self._fd)
                except OSError as e:
                    self._error = e
                    return
                self._dirty = False
            self.synced_at = self._clock()

    def _syncer(self) -> None:
        due = time.monotonic() + self._sync_seconds
        while not self._stop.wait(max(0.0, due - time.monotonic())):
            self.sync()
            due = max(due + self._sync_seconds, time.monotonic())  # late: never a burst

    def seal(self) -> None:
        """Stops the background sync and syncs what was added; the lock is still held (so
        that no recovery can fold the take in while its recorder saves it)."""
        if self._fd < 0:
            return
        self._stop.set()
        if self._thread.is_alive():
            self._thread.join()
        self.sync()

    def close(self) -> None:
        """Syncs and closes the journal, keeping it on disk (the lock is released)."""
        if self._fd < 0:
            return
        self.seal()
        with self._lock:
            self._held.release()
            self._fd = -1

    def discard(self) -> None:
        """Removes the journal (its take is safe elsewhere), then closes it. Raises
        JournalError when it cannot be removed (the take is safe: say so)."""
        if self._fd < 0:
            return
        self.seal()
        with self._lock:
            problem = self._held.release(remove=True)
            self._fd = -1
        if problem:
            raise JournalError(self.path, None, problem)


class NotSaved(FileProblem):
    """A take that could not be saved into its show; it is kept in the journal."""


class Recorder:
    """Records one take into ``layer`` of ``show``, saved at ``path``.

    The journal is locked first (``lock``: a lock the caller took before it loaded the show),
    so a second recorder of the same show is refused before anything is written; then the
    show (with the layer, if new) is saved, so that a journal always has its show. ``add``
    takes samples with times relative to the take's start; ``finish`` adds the take, saves
    the show atomically and removes the journal. If that save fails, the journal stays, whole,
    for ``penpuppet recover``.
    """

    def __init__(
        self,
        show: Show,
        path: str | Path,
        layer: Layer,
        *,
        start: float,
        key_set: str | None = None,
        joint: str | None = None,
        channels: tuple[str, ...] | None = None,
        clock: Callable[[], float] = time.monotonic,
        lock: Lock | None = None,
    ) -> None:
        if sum(x is not None for x in (key_set, joint, channels)) != 1:
            raise ValueError("a take drives a key set, a joint, or channels")
        if not (math.isfinite(start) and 0 <= start <= MAX_START):
            raise ValueError(f"a take starts from 0 to {MAX_START:g} s, not at {start:g}")
        self.channels = channels
        output_target(path)  # an output that cannot be written is refused before anything
        self.path = Path(path)
        self.start = start
        self.key_set, self.joint = key_set, joint
        self.layer_name = layer.name
        try:
            show.layer(layer.name)
        except KeyError:
            show = show.with_layer(layer)
        self.show = show
        if channels is not None:
            take = {"kind": "channels", "channels": list(channels), "start": start}
        elif key_set is not None:
            take = {"kind": "pen", "key_set": key_set, "start": start}
        else:
            take = {"kind": "direct", "joint": joint, "start": start}
        self._journal = Journal(
            journal_path(self.path),
            {"layer": layer_header(show.layer(layer.name)), "take": take},
            clock,
            show=self.path,
            lock=lock,
        )
        self.warning: str | None = None  # the take is safe, but something else went wrong
        try:  # into another folder, the files the show names go with it
            self.show = save_show_as(show, self.path)
        except BaseException:
            self._journal.discard()
            raise
        self._rows: list[tuple[float, ...]] = []
        self.finished = False

    @property
    def journal(self) -> Journal:
        return self._journal

    def add(
        self,
        t: float,
        x: float,
        y: float,
        pressure: float,
        buttons: int,
        tilt_x: float = 0.0,
        tilt_y: float = 0.0,
    ) -> bool:
        """Adds a sample; one not later than the last, or not finite, is dropped (returns
        False). Values are kept within what the show format stores. Raises JournalError when
        the journal cannot be written (the recording must stop)."""
        if not all(math.isfinite(v) for v in (t, x, y, pressure, buttons, tilt_x, tilt_y)):
            return False
        if t < 0 or (self._rows and t <= self._rows[-1][0]):
            return False
        row = (
            t,
            min(max(x, -MAX_VALUE), MAX_VALUE),
            min(max(y, -MAX_VALUE), MAX_VALUE),
            min(max(pressure, 0.0), 1.0),
            float(min(max(int(buttons), 0), 255)),
            min(max(tilt_x, -90.0), 90.0),
            min(max(tilt_y, -90.0), 90.0),
        )
        self._journal.add(*row)
        self._rows.append(row)
        return True

    def add_values(self, t: float, values: list[float]) -> bool:
        """Adds a sample of a channel take: one value per channel, in pose units."""
        if not (math.isfinite(t) and all(math.isfinite(v) for v in values)):
            return False
        if t < 0 or (self._rows and t <= self._rows[-1][0]):
            return False
        row = (t, *(min(max(v, -MAX_VALUE), MAX_VALUE) for v in values))
        self._journal.add(*row)
        self._rows.append(row)
        return True

    def __len__(self) -> int:
        return len(self._rows)

    def finish(self) -> Show:
        """The show with the take added, saved; an empty take leaves the show as it was.
        Raises NotSaved (the journal kept, whole) when the show cannot be saved."""
        if self.finished:
            return self.show
        self._journal.seal()  # synced: from here the journal is the take's safe copy
        show = self.show
        if self._rows and self.channels is not None:
            rows = np.array(self._rows)
            take: Take = ChannelTake(
                self.channels, self.start, ChannelSamples.of(rows[:, 0], rows[:, 1:])
            )
            show = show.with_take(self.layer_name, take)
        elif self._rows:
            samples = Samples.from_rows(self._rows)
            take = (
                PenTake(self.key_set, self.start, samples)
                if self.key_set is not None
                else DirectTake(self.joint or "", self.start, samples)
            )
            show = show.with_take(self.layer_name, take)
        if self._rows:
            try:
                save_show(show, self.path)
            except FileProblem as e:
                self._journal.close()
                raise NotSaved(
                    self.path,
                    None,
                    f"the take ({len(self._rows)} samples) could not be saved: {e.message}; it "
                    f"is kept in {self._journal.path.name}: `penpuppet recover {self.path}` adds "
                    "it once the show can be written",
                ) from None
        self.show = show
        self.finished = True
        if self._journal.error is not None:
            self.warning = (
                f"the journal could not be kept on disk ({self._journal.error.strerror}); the "
                "take is saved all the same"
            )
        try:
            self._journal.discard()
        except JournalError as e:
            self.warning = f"the take is saved; its journal {e.message}"
        return show


def append_time(show: Show) -> float:
    """Where a new take goes by default: at the show's end, if a take may start there."""
    if show.duration > MAX_START:
        raise ValueError(
            f"show {show.name!r} ends at {show.duration:.0f} s, past the latest a take may "
            f"start ({MAX_START:.0f} s)"
        )
    return show.duration


class TargetRefused(FileProblem):
    """A file a take may not be recorded into: its takes, or a journal's, would be lost."""


def claim_target(out: str, show_spec: str, say: Callable[[str], None]) -> Lock:
    """Makes recording into ``out`` safe before anything is loaded, and returns the journal's
    lock. The lock is taken first, so that no other recorder can save OUT between this
    command reading the show and saving it; then an existing OUT that is not the show
    performed (``show_spec``) is refused (it would be replaced, and its takes lost), and a
    take cut off in OUT's journal is recovered into it (``say`` tells what was done)."""
    check_writable(out)
    jpath = journal_path(out)
    if os.path.lexists(jpath) and not os.path.exists(out):
        pending = inspect(out)
        if pending is not None and (pending.samples or pending.problem or pending.holder):
            raise TargetRefused(
                out, None, f"a journal is there without its show ({pending.describe()})"
            )
    lock = Lock(jpath, out)  # refuses, naming the recorder, while another records into OUT
    try:
        exists = os.path.exists(out)
        if exists and os.stat(out).st_nlink > 1:  # another name would get another journal
            raise TargetRefused(
                out,
                None,
                f"the file has {os.stat(out).st_nlink} names (hard links): "
                "record into a copy of its own, or one name only",
            )
        same = exists and os.path.exists(show_spec) and os.path.samefile(out, show_spec)
        if exists and not same:
            raise TargetRefused(
                out,
                None,
                f"the file exists and is not the show performed ({show_spec}): "
                f"its takes would be lost. Perform it with --show {out} to add a take to it, or "
                "record into a new file",
            )
        if not lock.empty() and exists:
            done = recover(out, lock=lock)
            if done is not None:
                say(done.describe(out))
        elif not lock.empty():  # a journal without its show: only one holding nothing goes
            if read_journal(jpath, lock.fd).samples is not None:
                raise TargetRefused(out, None, "a journal is there without its show")
            os.ftruncate(lock.fd, 0)
            say(f"{out}: its journal held no sample and is removed")
        elif not lock.created and os.fstat(lock.fd).st_size:
            os.ftruncate(lock.fd, 0)  # a header cut off: nothing in it
    except BaseException:
        lock.drop()
        raise
    return lock
