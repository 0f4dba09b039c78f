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
    p = Path(show_path)
    return p.with_name(p.name + ".journal")


def _holder(path: Path) -> str:
    """Who records into a locked journal, from its header (the lock itself does not say)."""
    try:
        with open(path, "rb") as f:
            first = f.readline(4096)
        head = json.loads(first)
        pid, host = head.get("pid"), head.get("host")
        if isinstance(pid, int):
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
    ) -> None:
        self.path = Path(path)
        self._clock = clock
        self._sync_seconds = sync_seconds
        self._lock = threading.Lock()
        self._fd = lock_journal(self.path, show)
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
            if os.fstat(self._fd).st_size:
                raise JournalError(
                    self.path,
                    None,
                    "holds a take that was not recovered: run `penpuppet recover "
                    f"{show or self.path.name.removesuffix('.journal')}` first",
                )
            self._write((json.dumps(head) + "\n").encode())
            os.fsync(self._fd)
        except BaseException:
            os.close(self._fd)  # releases the lock; a journal found full is left as it was
            raise
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._syncer, name="journal-sync", daemon=True)
        self._thread.start()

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
            os.close(self._fd)
            self._fd = -1

    def discard(self) -> None:
        """Removes the journal (its take is safe elsewhere), then closes it."""
        if self._fd >= 0:
            with contextlib.suppress(FileNotFoundError):
                self.path.unlink()
        self.close()


def lock_journal(path: Path, show: str | os.PathLike[str] | None = None) -> int:
    """Opens (creating, never truncating) and exclusively locks a journal; returns its file
    descriptor. A journal that another process holds raises JournalBusy naming that process;
    a journal path that is a link, a folder or a device raises JournalError."""
    flags = os.O_RDWR | os.O_CREAT | os.O_CLOEXEC | os.O_NOFOLLOW
    try:
        fd = os.open(path, flags, 0o666)
    except OSError as e:
        why = "is a symbolic link: not followed" if e.errno == 40 else (e.strerror or str(e))
        raise JournalError(path, None, f"cannot open the journal: {why}") from None
    try:
        if not stat.S_ISREG(os.fstat(fd).st_mode):
            raise JournalError(path, None, "is not a regular file: not used as a journal")
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            what = f"show {os.fspath(show)}" if show is not None else "this show"
            raise JournalBusy(
                path, None, f"{what} is being recorded by {_holder(path)}: not touched"
            ) from None
    except BaseException:
        os.close(fd)
        raise
    return fd


# -- reading ----------------------------------------------------------------------------------


@dataclass(frozen=True)
class Contents:
    """A journal as read: its header, the whole sample lines (None when there are none), how
    many lines were kept, and what was dropped and why (None: nothing)."""

    header: dict[str, Any]
    samples: Samples | ChannelSamples | None
    kept: int
    dropped: str | None


def _reject_constant(name: str) -> float:
    raise ValueError(f"{name} is not a number")


def _header_problems(header: Any) -> list[str]:
    """Everything wrong with a journal header, each with its place."""
    if not isinstance(header, dict):
        return ["the first line is not a journal header"]
    if header.get("format") != JOURNAL_FORMAT:
        return [f"$.format: expected {JOURNAL_FORMAT!r}, got {header.get('format')!r:.60}"]
    out: list[str] = []
    version = header.get("version")
    if not (isinstance(version, int) and not isinstance(version, bool) and version >= 1):
        out.append(f"$.version: expected a whole number, got {version!r:.40}")
    elif version > JOURNAL_VERSION:
        out.append(f"$.version: version {version} is newer than this penpuppet reads (1)")

    def name(value: Any, where: str) -> None:
        if not (isinstance(value, str) and 0 < len(value) <= MAX_NAME):
            out.append(f"{where}: expected a name (1 to {MAX_NAME} characters)")

    def number(value: Any, where: str, lo: float, hi: float) -> None:
        ok = isinstance(value, int | float) and not isinstance(value, bool)
        if not (ok and lo <= value <= hi and math.isfinite(value)):
            out.append(f"{where}: expected a number from {lo:g} to {hi:g}")

    layer = header.get("layer")
    if not isinstance(layer, dict):
        out.append("$.layer: expected an object")
    else:
        name(layer.get("name"), "$.layer.name")
        mask = layer.get("mask")
        if mask is not None and not (
            isinstance(mask, list) and all(isinstance(m, str) and len(m) <= MAX_NAME for m in mask)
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
    take = header.get("take")
    if not isinstance(take, dict):
        out.append("$.take: expected an object")
        return out
    number(take.get("start"), "$.take.start", 0.0, MAX_START)
    kind = take.get("kind")
    if kind == "pen":
        name(take.get("key_set"), "$.take.key_set")
    elif kind == "direct":
        name(take.get("joint"), "$.take.joint")
    elif kind == "channels":
        ch = take.get("channels")
        if not (
            isinstance(ch, list)
            and 0 < len(ch) <= 4096
            and all(isinstance(c, str) and 0 < len(c) <= MAX_NAME for c in ch)
            and len(set(ch)) == len(ch)
        ):
            out.append("$.take.channels: expected a list of distinct channel names")
    else:
        out.append(f"$.take.kind: expected 'pen', 'direct' or 'channels', got {kind!r:.40}")
    return out


def read_journal(path: str | os.PathLike[str]) -> Contents:
    """A journal's header and its samples up to its first torn, malformed or out-of-order line.
    A header that is not a valid journal header raises JournalError saying where."""
    path = Path(path)
    lines = read_bytes(path).split(b"\n")
    try:
        header = json.loads(lines[0], parse_constant=_reject_constant)
    except (ValueError, RecursionError):
        raise JournalError(path, "line 1", "not a penpuppet journal header") from None
    problems = _header_problems(header)
    if problems:
        raise JournalError(path, "header", "; ".join(problems))
    take = header["take"]
    channels = take["kind"] == "channels"
    width = 1 + len(take["channels"]) if channels else 7
    rows: list[list[float]] = []
    dropped: str | None = None
    body = lines[1:]
    torn_end = body[-1] != b"" if body else False  # the file does not end with a newline
    for n, line in enumerate(body):
        lineno = n + 2
        if n == len(body) - 1 and not torn_end:
            break  # the empty string after the final newline
        why = None
        try:
            row = json.loads(line, parse_constant=_reject_constant)
        except (ValueError, RecursionError):
            row, why = None, "torn" if n == len(body) - 1 else "not a JSON line"
        if why is None and not (
            isinstance(row, list)
            and len(row) == width
            and all(
                isinstance(v, int | float) and not isinstance(v, bool) and abs(v) <= MAX_VALUE
                for v in row
            )
        ):
            why = f"not a sample of {width} numbers (each at most {MAX_VALUE:g} in size)"
        if why is None and (row[0] < 0 or (rows and row[0] <= rows[-1][0])):
            why = "its time is not later than the sample before"
        if why is not None:
            last = len(body) + 1 if torn_end else len(body)
            span = f"line {lineno}" if lineno == last else f"lines {lineno}-{last}"
            dropped = f"{span} dropped (line {lineno}: {why})"
            break
        rows.append([float(v) for v in row])
    if not rows:
        return Contents(header, None, 0, dropped)
    a = np.array(rows)
    if channels:
        return Contents(header, ChannelSamples.of(a[:, 0], a[:, 1:]), len(rows), dropped)
    a[:, 3] = np.clip(a[:, 3], 0.0, 1.0)
    a[:, 4] = np.clip(np.round(a[:, 4]), 0, 255)
    a[:, 5:7] = np.clip(a[:, 5:7], -90.0, 90.0)
    samples = Samples.of(a[:, 0], a[:, 1], a[:, 2], a[:, 3], a[:, 4], a[:, 5], a[:, 6])
    return Contents(header, samples, len(rows), dropped)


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

    def describe(self) -> str:
        """One line: what the journal holds and what recovery would do."""
        if self.holder is not None:
            return f"{self.journal}: being recorded by {self.holder} (left alone)"
        if self.problem is not None:
            return f"{self.journal}: cannot be recovered: {self.problem} (the journal is kept)"
        if not self.samples:
            what = "holds no sample: recovery removes it"
        else:
            what = (
                f"holds a take cut off: {self.samples} samples ({self.seconds:.2f} s) for "
                f"layer {self.layer!r}; `penpuppet recover` adds it"
            )
        return f"{self.journal}: {what}" + (f"; {self.dropped}" if self.dropped else "")


def _locked_by_other(path: Path) -> str | None:
    try:
        fd = os.open(path, os.O_RDONLY | os.O_CLOEXEC | os.O_NOFOLLOW)
    except OSError:
        return None
    try:
        fcntl.flock(fd, fcntl.LOCK_SH | fcntl.LOCK_NB)
    except BlockingIOError:
        return _holder(path)
    finally:
        os.close(fd)
    return None


def inspect(show_path: str | os.PathLike[str], show: Show | None = None) -> Pending | None:
    """The journal beside ``show_path``, if there is one, and what recovering it would do.
    Only reads. ``show``: the show as loaded (to check that the take fits it)."""
    jpath = journal_path(show_path)
    if not os.path.lexists(jpath):
        return None
    holder = _locked_by_other(jpath)
    if holder is not None:
        return Pending(jpath, 0, 0.0, None, None, None, holder)
    try:
        contents = read_journal(jpath)
    except FileProblem as e:
        why = f"{e.where}: {e.message}" if e.where else e.message
        return Pending(jpath, 0, 0.0, None, None, why, None)
    header = contents.header
    problem = placement_problem(show, header) if show is not None and contents.samples else None
    n = contents.kept
    seconds = contents.samples.duration if contents.samples is not None else 0.0
    return Pending(jpath, n, seconds, header["layer"]["name"], contents.dropped, problem, None)


@dataclass(frozen=True)
class Recovered:
    """What :func:`recover` did."""

    show: Show | None  # the show with the take, as saved and read back (None: nothing to add)
    path: Path  # where it was saved
    samples: int
    dropped: str | None
    journal_kept: bool
    already: bool = False  # the show held the take already: nothing was added

    def describe(self, show_path: str | os.PathLike[str]) -> str:
        if self.already:
            kept = "; the journal is kept" if self.journal_kept else ": its journal is removed"
            return f"{show_path}: already holds the journal's take{kept}"
        if not self.samples:
            return f"{show_path}: its journal held no sample and is removed"
        where = "" if self.path == Path(show_path) else f" into {self.path}"
        text = f"{show_path}: recovered {self.samples} samples of a take that was cut off{where}"
        if self.dropped:
            text += f"; {self.dropped}"
        if self.journal_kept:
            text += f"; the journal is kept ({journal_path(show_path).name})"
        return text


def recover(
    show_path: str | os.PathLike[str], to: str | os.PathLike[str] | None = None
) -> Recovered | None:
    """Folds the journal beside ``show_path`` into the show, saved at ``to`` (default: the show
    itself). None when there is no journal. The result is validated by the loader and read back
    before anything is removed; with ``to`` elsewhere, the show and its journal stay as they
    were. Raises JournalBusy while a recording holds the journal, JournalError (the journal
    kept) when its take cannot be recovered."""
    from penpuppet.show.files import load_show_file, save_show

    show_path = Path(show_path)
    jpath = journal_path(show_path)
    if not os.path.lexists(jpath):
        return None
    fd = lock_journal(jpath, show_path)  # no recording may start while this runs
    try:
        contents = read_journal(jpath)
        target = Path(to) if to is not None else show_path
        if contents.samples is None:  # nothing to recover (a recording cut off at its start)
            if to is None:
                jpath.unlink()
            return Recovered(None, target, 0, contents.dropped, to is not None)
        show = load_show_file(show_path)
        problem = placement_problem(show, contents.header)
        if problem is not None:
            raise JournalError(jpath, None, f"cannot be recovered: {problem} (the journal is kept)")
        if already_in(show, contents.header, contents.samples):  # cut off after its save
            if to is None:
                jpath.unlink()
            return Recovered(show, show_path, 0, None, to is not None, already=True)
        result = add_recorded(show, contents.header, contents.samples)
        save_show(result, target)  # validated by the loader before it replaces anything
        back = load_show_file(target)
        if len(back.layers) != len(result.layers) or sum(len(x.takes) for x in back.layers) != sum(
            len(x.takes) for x in result.layers
        ):
            raise JournalError(jpath, None, f"{target} did not read back whole: journal kept")
        keep = not (target == show_path or (target.exists() and target.samefile(show_path)))
        if not keep:
            jpath.unlink()
        return Recovered(back, target, contents.kept, contents.dropped, keep)
    finally:
        os.close(fd)
