"""Recording that survives a crash: samples go to a journal beside the show as they arrive.

The journal (``SHOW.json.journal``, documented in ``host/docs/formats.md``) is JSON lines: a
header naming the layer and the take (and the recording process), then one
``[t, x, y, pressure, buttons, tilt_x, tilt_y]`` line a sample (``[t, v1, ..., vk]`` for a
channel take).

- Every sample is handed to the operating system as it is added, so killing the process
  (``kill -9``) loses nothing that was added; a background thread syncs the file to the disk
  every ``SYNC_SECONDS``, so a power cut loses at most ``SYNC_PROMISE`` of the take.
- A recording holds an exclusive lock on its journal, taken before the file is touched: a second
  recorder is refused with a message naming the process that holds it, and never truncates it.
- Reading never writes. :func:`inspect` says what a journal holds and what recovery would do;
  :func:`recover` does it, explicitly: it validates the recovered show with the loader, saves it,
  reads it back, and only then removes the journal. What cannot be recovered stays on disk.
"""

from __future__ import annotations

import contextlib
import fcntl
import json
import math
import os
import socket
import stat
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass
from glob import escape as glob_escape
from pathlib import Path
from typing import Any

import numpy as np

from penpuppet.fileio import FileProblem, read_bytes
from penpuppet.perform.layers import HOLDS, MODES, WEIGHT_SOURCES, Layer, channel_index
from penpuppet.perform.takes import ChannelSamples, ChannelTake, DirectTake, PenTake, Samples, Take
from penpuppet.show.model import Show

JOURNAL_FORMAT = "penpuppet-journal"
JOURNAL_VERSION = 1
SYNC_PROMISE = 0.25  # the longest a sample may wait in the page cache before it is on the disk
SYNC_SECONDS = 0.2  # how often the thread syncs: room under the promise for a slow fsync
MAX_START = 1e7  # seconds: the latest a take may start (what the show format accepts)
MAX_VALUE = 1e6  # the largest magnitude a recorded value may have (the format stores float32)
MAX_NAME = 200  # characters in a layer, key set, joint or channel name


class JournalBusy(FileProblem):
    """A journal that another recording holds."""


class JournalError(FileProblem):
    """A journal that cannot be written, or whose take cannot be recovered."""


def journal_path(show_path: str | os.PathLike[str]) -> Path:
    """Where a recording into ``show_path`` keeps its journal (symbolic links followed)."""
    from penpuppet.show.files import journal_path as beside

    return beside(show_path)


def _holder(path: Path) -> str:
    """Who holds a locked journal: the recorder its header names while that process lives,
    else another process (a recovery, say: the lock itself does not say)."""
    try:
        fd = os.open(path, os.O_RDONLY | os.O_CLOEXEC | os.O_NOFOLLOW | os.O_NONBLOCK)
        try:
            first = os.read(fd, 4096).split(b"\n", 1)[0]
        finally:
            os.close(fd)
        head = json.loads(first)
        pid, host = head.get("pid"), head.get("host")
        if isinstance(pid, int) and 0 < pid < 1 << 31:
            os.kill(pid, 0)  # raises when no such process lives
            return f"process {pid}" + (f" on {host}" if isinstance(host, str) else "")
    except (OSError, ValueError, AttributeError, RecursionError):
        pass
    return "another process"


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


class Lock:
    """The exclusive lock on a journal, taken before anything touches the journal or its show
    and held through recovery, loading and recording. The journal file is opened (made if
    missing, never truncated here). Raises JournalBusy naming the holder, or JournalError for
    a journal path that is a link, a folder, a device, or cannot be locked."""

    def __init__(
        self, path: Path, show: str | os.PathLike[str] | None = None, *, write: bool = True
    ) -> None:
        self.path = Path(path)
        self.created = False
        flags = os.O_CLOEXEC | os.O_NOFOLLOW | os.O_NONBLOCK
        try:
            if write:
                try:
                    self.fd = os.open(self.path, flags | os.O_RDWR | os.O_CREAT | os.O_EXCL, 0o666)
                    self.created = True
                except FileExistsError:
                    self.fd = os.open(self.path, flags | os.O_RDWR)
            else:
                self.fd = os.open(self.path, flags | os.O_RDONLY)
        except OSError as e:
            why = "is a symbolic link: not followed" if e.errno == 40 else (e.strerror or str(e))
            raise JournalError(self.path, None, f"cannot open the journal: {why}") from None
        try:
            self._stat = os.fstat(self.fd)
            if not stat.S_ISREG(self._stat.st_mode):
                raise JournalError(self.path, None, "is not a regular file: not used as a journal")
            try:
                fcntl.flock(self.fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
            except BlockingIOError:
                what = f"show {os.fspath(show)}" if show is not None else "this show"
                raise JournalBusy(
                    self.path,
                    None,
                    f"{what} is being recorded by {_holder(self.path)}: not touched",
                ) from None
            except OSError as e:
                raise JournalError(
                    self.path, None, f"cannot lock the journal: {e.strerror or e}"
                ) from None
        except BaseException:
            os.close(self.fd)
            if self.created:
                with contextlib.suppress(OSError):
                    os.unlink(self.path)
            raise

    def empty(self) -> bool:
        """Whether the journal holds nothing to lose: no byte, or a first line cut off before
        its end (a recorder killed while writing its header: no sample can follow)."""
        size = os.fstat(self.fd).st_size
        if size == 0:
            return True
        head = os.pread(self.fd, min(size, 1 << 16), 0)
        return b"\n" not in head and size < 1 << 16 and _header_start(head)

    def ours(self) -> bool:
        """Whether the journal path still names the file this lock holds (not one put there
        since)."""
        try:
            here = os.lstat(self.path)
        except OSError:
            return False
        return (here.st_dev, here.st_ino) == (self._stat.st_dev, self._stat.st_ino)

    def drop(self) -> None:
        """Lets the journal go if it is still held, removing it if it holds nothing (a
        recording refused, or never started)."""
        if self.fd >= 0:
            self.release(remove=self.empty())

    def release(self, remove: bool = False) -> str | None:
        """Lets the journal go, removing it first if ``remove`` (only the file this lock
        holds). Returns what went wrong removing it, or None."""
        if self.fd < 0:
            return None
        problem = None
        if remove and self.ours():
            try:
                os.unlink(self.path)
            except FileNotFoundError:
                pass
            except OSError as e:
                problem = f"could not be removed ({e.strerror or e}): remove it by hand"
        os.close(self.fd)
        self.fd = -1
        return problem


# -- reading ----------------------------------------------------------------------------------


@dataclass(frozen=True)
class Contents:
    """A journal as read: its header (None: cut off before its header ended), its whole, valid
    sample lines (None when there are none), how many were kept, what was dropped and why
    (None: nothing), and whether only a torn last line was dropped (``clean``)."""

    header: dict[str, Any] | None
    samples: Samples | ChannelSamples | None
    kept: int
    dropped: str | None
    clean: bool = True


HEADER_KEYS = {"format", "version", "layer", "take", "pid", "host", "started"}
LAYER_KEYS = {"name", "mask", "mode", "weight", "weight_from", "hold"}
TAKE_KEYS = {"kind", "start", "key_set", "joint", "channels"}


HEADER_START = b'{"format": "penpuppet-journal"'


def _header_start(data: bytes) -> bool:
    """Whether ``data`` is how our recorder's header line begins, or a piece of that (a
    recorder cut off while writing it): anything else is not ours to clear."""
    return data.startswith(HEADER_START) or HEADER_START.startswith(data)


def _reject_constant(name: str) -> float:
    raise ValueError(f"{name} is not a number")


def _header_problems(header: Any) -> list[str]:
    """Everything wrong with a journal header, each with its place."""
    from penpuppet.rig.files import _name_problem

    if not isinstance(header, dict):
        return ["the first line is not a journal header"]
    if header.get("format") != JOURNAL_FORMAT:
        return [f"$.format: expected {JOURNAL_FORMAT!r}, got {header.get('format')!r:.60}"]
    out: list[str] = [f"$.{k!s:.40}: unknown key" for k in header if k not in HEADER_KEYS]
    version = header.get("version")
    if not (isinstance(version, int) and not isinstance(version, bool) and version >= 1):
        out.append(f"$.version: expected a whole number, got {version!r:.40}")
    elif version > JOURNAL_VERSION:
        out.append(f"$.version: version {version} is newer than this penpuppet reads (1)")

    def name(value: Any, where: str) -> None:
        if (why := _name_problem(value)) is not None:
            out.append(f"{where}: {why}")

    def number(value: Any, where: str, lo: float, hi: float) -> None:
        ok = isinstance(value, int | float) and not isinstance(value, bool)
        if not (ok and lo <= value <= hi and math.isfinite(value)):
            out.append(f"{where}: expected a number from {lo:g} to {hi:g}")

    layer = header.get("layer")
    if not isinstance(layer, dict):
        out.append("$.layer: expected an object")
    else:
        out += [f"$.layer.{k!s:.40}: unknown key" for k in layer if k not in LAYER_KEYS]
        name(layer.get("name"), "$.layer.name")
        mask = layer.get("mask")
        if mask is not None and not (
            isinstance(mask, list)
            and len(mask) <= 4096
            and all(_name_problem(m) is None for m in mask)
        ):
            out.append("$.layer.mask: expected null or a list of channel names")
        if layer.get("mode", "override") not in MODES:
            out.append(f"$.layer.mode: expected one of {', '.join(MODES)}")
        number(layer.get("weight", 1.0), "$.layer.weight", 0.0, 1.0)
        wf = layer.get("weight_from")
        if not (wf is None or (isinstance(wf, str) and wf in WEIGHT_SOURCES)):
            out.append("$.layer.weight_from: expected null, 'pressure' or 'tilt'")
        if layer.get("hold", "none") not in HOLDS:
            out.append(f"$.layer.hold: expected one of {', '.join(HOLDS)}")
    if (pid := header.get("pid")) is not None and not (
        isinstance(pid, int) and not isinstance(pid, bool) and 0 < pid < 1 << 31
    ):
        out.append("$.pid: expected a process number")
    if (host := header.get("host")) is not None and not (
        isinstance(host, str) and len(host) <= 255
    ):
        out.append("$.host: expected a host name")
    if (started := header.get("started")) is not None:
        number(started, "$.started", 0.0, 1e11)
    take = header.get("take")
    if not isinstance(take, dict):
        out.append("$.take: expected an object")
        return out
    out += [f"$.take.{k!s:.40}: unknown key" for k in take if k not in TAKE_KEYS]
    number(take.get("start"), "$.take.start", 0.0, MAX_START)
    kind = take.get("kind")
    needs = {"pen": "key_set", "direct": "joint", "channels": "channels"}
    if kind not in needs:
        out.append(f"$.take.kind: expected 'pen', 'direct' or 'channels', got {kind!r:.40}")
        return out
    for other in set(needs.values()) - {needs[kind]}:
        if other in take:
            out.append(f"$.take.{other}: not part of a {kind} take")
    if kind == "pen":
        name(take.get("key_set"), "$.take.key_set")
    elif kind == "direct":
        name(take.get("joint"), "$.take.joint")
    else:
        ch = take.get("channels")
        if not (
            isinstance(ch, list)
            and 0 < len(ch) <= 4096
            and all(_name_problem(c) is None for c in ch)
            and len(set(ch)) == len(ch)
        ):
            out.append("$.take.channels: expected a list of distinct channel names")
    return out


def _sample_problem(row: Any, width: int, channels: bool) -> str | None:
    """Why a parsed line is not a sample of a journal's take (None: it is one)."""
    if not isinstance(row, list) or len(row) != width:
        return f"not a sample of {width} numbers"
    if not all(isinstance(v, int | float) and not isinstance(v, bool) for v in row):
        return "holds something that is not a number"
    if not all(abs(v) <= MAX_VALUE for v in row) or not all(map(math.isfinite, row)):
        return f"a value beyond {MAX_VALUE:g} in size"
    if row[0] < 0:
        return "a negative time"
    if channels:
        return None
    _, _, _, pressure, buttons, tx, ty = row
    if not 0 <= pressure <= 1:
        return "a pressure outside 0..1"
    if buttons != int(buttons) or not 0 <= buttons <= 255:
        return "buttons that are not a whole number from 0 to 255"
    if not (-90 <= tx <= 90 and -90 <= ty <= 90):
        return "a tilt outside -90..90 degrees"
    return None


def read_journal(path: str | os.PathLike[str], fd: int | None = None) -> Contents:
    """A journal's header and every whole, valid sample line, in order of time. A line that
    is torn, malformed or out of order is left out and said (the ones after it are kept). A
    header that is not a valid journal header raises JournalError saying where; a journal cut
    off inside its header reads as holding nothing. ``fd``: read through a held lock."""
    path = Path(path)
    raw = _read_fd(fd, path) if fd is not None else read_bytes(path)
    first, newline, rest = raw.partition(b"\n")
    if not newline and _header_start(raw):  # cut off before (or while) writing its header
        return Contents(None, None, 0, "cut off before its header" if raw else None)
    if not newline:
        raise JournalError(path, "line 1", "not a penpuppet journal header")
    try:
        header = json.loads(first, parse_constant=_reject_constant)
    except (ValueError, RecursionError):
        raise JournalError(path, "line 1", "not a penpuppet journal header") from None
    problems = _header_problems(header)
    if problems:
        raise JournalError(path, "header", "; ".join(problems))
    take = header["take"]
    channels = take["kind"] == "channels"
    width = 1 + len(take["channels"]) if channels else 7
    rows: list[list[float]] = []
    linenos: list[int] = []
    drops: list[tuple[int, str]] = []
    body = rest.split(b"\n")
    for n, line in enumerate(body):
        lineno = n + 2
        last = n == len(body) - 1
        if last and line == b"":
            break  # the empty string after the final newline
        try:
            row = json.loads(line, parse_constant=_reject_constant)
        except (ValueError, RecursionError):
            drops.append((lineno, "torn" if last else "not a JSON line"))
            continue
        why = _sample_problem(row, width, channels)
        if why is not None:
            drops.append((lineno, why))
            continue
        rows.append([float(v) for v in row])
        linenos.append(lineno)
    keep = _in_time_order([r[0] for r in rows])
    if len(keep) < len(rows):  # a time out of line: keep the most samples in order of time
        kept = set(keep)
        drops += [
            (linenos[i], "its time is out of order") for i in range(len(rows)) if i not in kept
        ]
        drops.sort()
        rows = [rows[i] for i in keep]
    dropped = None
    clean = all(why == "torn" for _, why in drops)
    if drops:
        shown = "; ".join(f"line {n}: {why}" for n, why in drops[:3])
        more = f"; {len(drops) - 3} more" if len(drops) > 3 else ""
        dropped = f"{len(drops)} line{'s' if len(drops) > 1 else ''} dropped ({shown}{more})"
    if not rows:
        return Contents(header, None, 0, dropped, clean)
    a = np.array(rows)
    if channels:
        return Contents(header, ChannelSamples.of(a[:, 0], a[:, 1:]), len(rows), dropped, clean)
    samples = Samples.of(a[:, 0], a[:, 1], a[:, 2], a[:, 3], a[:, 4], a[:, 5], a[:, 6])
    return Contents(header, samples, len(rows), dropped, clean)


def _in_time_order(times: list[float]) -> list[int]:
    """The indices of the longest run of strictly increasing times (in order): one sample
    with a wild time costs that sample, not every sample after it."""
    import bisect

    tails: list[float] = []  # the smallest last time of an increasing run of each length
    tail_at: list[int] = []
    before = [-1] * len(times)
    for i, t in enumerate(times):
        k = bisect.bisect_left(tails, t)
        if k == len(tails):
            tails.append(t)
            tail_at.append(i)
        else:
            tails[k], tail_at[k] = t, i
        before[i] = tail_at[k - 1] if k else -1
    out, i = [], tail_at[-1] if tail_at else -1
    while i >= 0:
        out.append(i)
        i = before[i]
    return out[::-1]


def _read_fd(fd: int, path: Path) -> bytes:
    from penpuppet.fileio import MAX_FILE_BYTES

    size = os.fstat(fd).st_size
    if size > MAX_FILE_BYTES:
        raise JournalError(path, None, f"is {size} bytes: more than a journal can be")
    chunks, offset = [], 0
    while offset < size:
        chunk = os.pread(fd, min(1 << 24, size - offset), offset)
        if not chunk:
            break
        chunks.append(chunk)
        offset += len(chunk)
    return b"".join(chunks)


def take_from_header(header: dict[str, Any], samples: Samples | ChannelSamples) -> Take:
    take = header["take"]
    if take["kind"] == "channels":
        assert isinstance(samples, ChannelSamples)
        return ChannelTake(tuple(take["channels"]), float(take["start"]), samples)
    assert isinstance(samples, Samples)
    if take["kind"] == "pen":
        return PenTake(take["key_set"], float(take["start"]), samples)
    return DirectTake(take["joint"], float(take["start"]), samples)


def layer_from_header(header: dict[str, Any]) -> Layer:
    spec = header["layer"]
    mask = spec.get("mask")
    return Layer(
        spec["name"],
        (),
        None if mask is None else frozenset(mask),
        spec.get("mode", "override"),
        float(spec.get("weight", 1.0)),
        spec.get("weight_from"),
        hold=spec.get("hold", "none"),
    )


def layer_header(layer: Layer) -> dict[str, Any]:
    return {
        "name": layer.name,
        "mask": None if layer.mask is None else sorted(layer.mask),
        "mode": layer.mode,
        "weight": layer.weight,
        "weight_from": layer.weight_from,
        "hold": layer.hold,
    }


def placement_problem(show: Show, header: dict[str, Any]) -> str | None:
    """Why a journal's take cannot go into ``show`` (None: it can)."""
    take = header["take"]
    rig = show.rig
    if take["kind"] == "pen" and take["key_set"] not in {k.name for k in show.key_sets}:
        return f"its take drives key set {take['key_set']!r}, which show {show.name!r} has not"
    if take["kind"] == "direct" and take["joint"] not in rig.index:
        return f"its take drags {take['joint']!r}, not a joint of rig {rig.name!r}"
    names = list(take.get("channels", ())) + list(header["layer"].get("mask") or ())
    for ch in names:
        try:
            channel_index(rig, ch)
        except KeyError:
            return f"it names channel {ch!r}, not a channel of rig {rig.name!r}"
    return None


def already_in(show: Show, header: dict[str, Any], samples: Samples | ChannelSamples) -> bool:
    """Whether ``show`` holds this journal's take already (a recovery, or the recorder's own
    save, that was cut off between saving the show and removing the journal)."""
    take = take_from_header(header, samples)
    try:
        layer = show.layer(header["layer"]["name"])
    except KeyError:
        return False
    for other in layer.takes:
        if type(other) is not type(take) or other.start != take.start:
            continue
        if len(other.samples) != len(take.samples):
            continue
        if isinstance(take, ChannelTake):
            assert isinstance(other, ChannelTake)
            same = other.channels == take.channels and np.array_equal(
                other.samples.values, take.samples.values
            )
        else:
            fields = ("x", "y", "pressure", "buttons")
            same = all(
                np.array_equal(getattr(other.samples, f), getattr(take.samples, f)) for f in fields
            )
        if same and np.array_equal(other.samples.t, take.samples.t):
            return True
    return False


def add_recorded(show: Show, header: dict[str, Any], samples: Samples | ChannelSamples) -> Show:
    name = header["layer"]["name"]
    try:
        layer = show.layer(name)
    except KeyError:
        layer = layer_from_header(header)
    return show.with_layer(layer.with_take(take_from_header(header, samples)))


# -- what recovery would do, and doing it -------------------------------------------------------


@dataclass(frozen=True)
class Pending:
    """A journal found beside a show, and what recovering it would do."""

    journal: Path
    samples: int  # whole samples it holds
    seconds: float  # how long they last
    layer: str | None
    dropped: str | None  # what recovery would leave out, and why
    problem: str | None  # why it cannot be recovered (None: it can)
    holder: str | None  # who records into it now (None: nobody)
    already: bool = False  # the show holds its take already

    def describe(self) -> str:
        """One line: what the journal holds and what recovery would do."""
        if self.holder is not None:
            return f"{self.journal}: being recorded by {self.holder} (left alone)"
        if self.problem is not None:
            return f"{self.journal}: cannot be recovered: {self.problem} (the journal is kept)"
        if self.already:
            what = "holds a take the show has already: `penpuppet recover` removes it"
        elif not self.samples:
            what = "holds no sample: `penpuppet recover` removes it"
        else:
            what = (
                f"holds a take cut off: {self.samples} samples ({self.seconds:.2f} s) for "
                f"layer {self.layer!r}; `penpuppet recover` adds it"
            )
        return f"{self.journal}: {what}" + (f"; {self.dropped}" if self.dropped else "")


def inspect(show_path: str | os.PathLike[str], show: Show | None = None) -> Pending | None:
    """The journal beside ``show_path``, if there is one, and what recovering it would do
    (the same checks as :func:`recover`). Only reads. ``show``: the show as loaded."""
    jpath = journal_path(show_path)
    try:
        st = os.lstat(jpath)
    except FileNotFoundError:
        return None
    except OSError as e:
        return Pending(jpath, 0, 0.0, None, None, f"cannot be read: {e.strerror}", None)
    if stat.S_ISLNK(st.st_mode):
        return Pending(jpath, 0, 0.0, None, None, "is a symbolic link: not followed", None)
    if not stat.S_ISREG(st.st_mode):
        return Pending(jpath, 0, 0.0, None, None, "is not a regular file", None)
    try:
        fd = os.open(jpath, os.O_RDONLY | os.O_CLOEXEC | os.O_NOFOLLOW | os.O_NONBLOCK)
    except OSError as e:
        return Pending(jpath, 0, 0.0, None, None, f"cannot be read: {e.strerror}", None)
    try:
        try:
            fcntl.flock(fd, fcntl.LOCK_SH | fcntl.LOCK_NB)
        except BlockingIOError:
            return Pending(jpath, 0, 0.0, None, None, None, _holder(jpath))
        except OSError:
            pass  # no locks here (NFS): read it anyway; recover will say
        try:
            contents = read_journal(jpath, fd)
        except FileProblem as e:
            why = f"{e.where}: {e.message}" if e.where else e.message
            return Pending(jpath, 0, 0.0, None, None, why, None)
    finally:
        os.close(fd)
    header = contents.header
    n = contents.kept
    seconds = contents.samples.duration if contents.samples is not None else 0.0
    layer = header["layer"]["name"] if header is not None else None
    problem, already = None, False
    if show is not None and header is not None and contents.samples is not None:
        problem = placement_problem(show, header)
        already = problem is None and already_in(show, header, contents.samples)
    return Pending(jpath, n, seconds, layer, contents.dropped, problem, None, already)


@dataclass(frozen=True)
class Recovered:
    """What :func:`recover` did."""

    show: Show | None  # the show with the take, as saved and read back (None: nothing to add)
    path: Path  # where it was saved
    samples: int
    dropped: str | None
    journal_kept: bool
    already: bool = False  # the show held the take already: nothing was added
    kept_as: Path | None = None  # where the journal was kept, lines having been dropped
    warning: str | None = None  # the take is safe, but something else went wrong

    def describe(self, show_path: str | os.PathLike[str]) -> str:
        if self.already:
            kept = "; the journal is kept" if self.journal_kept else ": its journal is removed"
            text = f"{show_path}: already holds the journal's take{kept}"
            if self.kept_as is not None:
                text += f" (a copy kept as {self.kept_as.name}: it had lost lines)"
        elif not self.samples:
            text = f"{show_path}: its journal held no sample and is removed"
            if self.journal_kept:
                text = f"{show_path}: its journal holds no sample (kept: --to leaves it)"
        else:
            where = "" if self.path == Path(show_path) else f" into {self.path}"
            text = (
                f"{show_path}: recovered {self.samples} samples of a take that was cut off{where}"
            )
            if self.dropped:
                text += f"; {self.dropped}"
            if self.kept_as is not None:
                text += f"; the journal is kept as {self.kept_as.name}, as it was"
            elif self.journal_kept:
                text += f"; the journal is kept ({journal_path(show_path).name})"
        if self.warning:
            text += f"; {self.warning}"
        return text


def _keep_aside(jpath: Path, fd: int) -> Path:
    """A copy of a journal (lines of its take were dropped) under a name of its own beside it,
    written whole and synced: a file of its own, so that nothing done to the journal after
    (emptied to record again, removed) touches it. Raises OSError when it cannot be made."""
    data = _read_fd(fd, jpath)
    base = jpath.name if len(jpath.name) <= 180 else jpath.name[:180]
    for earlier in sorted(jpath.parent.glob(f"{glob_escape(base)}.kept-*")):
        with contextlib.suppress(OSError):  # kept already (a removal that failed before)
            if earlier.stat().st_size == len(data) and earlier.read_bytes() == data:
                return earlier
    stamp = time.strftime("%Y%m%d-%H%M%S")
    n = 1
    while True:
        kept = jpath.with_name(f"{base}.kept-{stamp}-{n}")
        try:
            out = os.open(kept, os.O_WRONLY | os.O_CREAT | os.O_EXCL | os.O_CLOEXEC, 0o666)
        except FileExistsError:
            n += 1
            continue
        try:
            view = memoryview(data)
            while view:
                view = view[os.write(out, view) :]
            os.fsync(out)
        except BaseException:
            os.close(out)
            with contextlib.suppress(OSError):
                os.unlink(kept)
            raise
        os.close(out)
        return kept


def recover(
    show_path: str | os.PathLike[str],
    to: str | os.PathLike[str] | None = None,
    lock: Lock | None = None,
) -> Recovered | None:
    """Folds the journal beside ``show_path`` into the show, saved at ``to`` (default: the show
    itself). None when there is no journal. The result is validated by the loader and read back
    before the journal goes; with ``to`` elsewhere, the show and its journal stay as they were.
    A journal whose lines had to be dropped is kept, renamed, after its take is saved. Raises
    JournalBusy while a recording holds the journal, JournalError (the journal kept) when its
    take cannot be recovered. ``lock``: the journal's lock, already held by the caller."""
    from penpuppet.show.files import load_show_file, save_show

    show_path = Path(show_path)
    jpath = journal_path(show_path)
    if lock is None and not os.path.lexists(jpath):
        return None
    held = lock if lock is not None else Lock(jpath, show_path, write=False)
    try:
        contents = read_journal(jpath, held.fd)
        target = Path(to) if to is not None else show_path
        in_place = to is None or (target.exists() and target.samefile(show_path))
        if contents.samples is None:  # nothing to recover (a recording cut off at its start)
            warning, kept_as = None, None
            if in_place:
                kept_as, warning = _let_go(jpath, held, lock is not None, contents.clean)
            return Recovered(
                None, target, 0, contents.dropped, not in_place, kept_as=kept_as, warning=warning
            )
        assert contents.header is not None
        show = load_show_file(show_path)
        problem = placement_problem(show, contents.header)
        if problem is not None:
            raise JournalError(jpath, None, f"cannot be recovered: {problem} (the journal is kept)")
        if already_in(show, contents.header, contents.samples):  # cut off after its save
            warning, kept_as = None, None
            if in_place:
                kept_as, warning = _let_go(jpath, held, lock is not None, contents.clean)
            return Recovered(show, show_path, 0, None, not in_place, True, kept_as, warning)
        result = add_recorded(show, contents.header, contents.samples)
        if in_place:
            save_show(result, target)  # validated by the loader before it replaces anything
        else:
            _save_new(result, target)  # --to: a new file, never over one that appeared since
        back = load_show_file(target)
        if sum(len(x.takes) for x in back.layers) != sum(len(x.takes) for x in result.layers):
            raise JournalError(jpath, None, f"{target} did not read back whole: journal kept")
        kept_as, warning = None, None
        if in_place:
            kept_as, warning = _let_go(jpath, held, lock is not None, contents.clean)
        return Recovered(
            back, target, contents.kept, contents.dropped, not in_place, False, kept_as, warning
        )
    finally:
        if lock is None:
            held.release()


def _save_new(show: Show, target: Path) -> None:
    """Saves ``show`` as a new file at ``target``: written whole beside it, then linked in,
    which fails (JournalError) if a file is there by then; never replaces one."""
    import tempfile

    from penpuppet.show.files import save_show

    fd, tmp = tempfile.mkstemp(prefix=f".{target.name[:100]}.recover-", dir=target.parent)
    os.close(fd)
    try:
        save_show(show, tmp)
        try:
            os.link(tmp, target)
        except FileExistsError:
            raise JournalError(
                target, None, "appeared while the show was recovered: not replaced"
            ) from None
        except OSError as e:
            raise JournalError(target, None, f"cannot write: {e.strerror or e}") from None
    finally:
        with contextlib.suppress(OSError):
            os.unlink(tmp)


def _let_go(
    jpath: Path, held: Lock, keep_lock: bool, clean: bool
) -> tuple[Path | None, str | None]:
    """The journal, its take safe in the show: removed (emptied, if the caller records into
    it next); one that lost lines is first kept aside as a copy of its own. If that copy cannot
    be made, the journal stays where it is (nothing is lost; recording waits for it). Returns
    where it was kept, and what went wrong, if anything."""
    kept_as = None
    if not clean:
        try:
            kept_as = _keep_aside(jpath, held.fd)
        except OSError as e:
            return None, (
                f"the journal, which lost lines, could not be kept aside ({e.strerror or e}): "
                f"it stays as {jpath.name}"
            )
    if keep_lock:
        return kept_as, _empty_it(held)
    problem = held.release(remove=True)
    return kept_as, (f"its journal {problem}" if problem else None)


def _empty_it(held: Lock) -> str | None:
    """Empties a journal whose lock the caller keeps (to record into it next)."""
    try:
        if held.ours():
            os.ftruncate(held.fd, 0)
    except OSError as e:
        return f"the journal could not be emptied ({e.strerror})"
    return None
