"""The journal of a recording (``SHOW.json.journal``, documented in ``host/docs/formats.md``):
where it is, its lock, and reading it back. The recorder writes it (``recording.Journal``);
recovery folds its take into the show (``recovery``).

It is JSON lines: a header naming the layer and the take (and the recording process), then one
``[t, x, y, pressure, buttons, tilt_x, tilt_y]`` line a sample (``[t, v1, ..., vk]`` for a
channel take).

- A recording holds an exclusive lock on its journal, taken before the file is touched: a second
  recorder is refused with a message naming the process that holds it, and never truncates it.
- Reading never writes: :func:`read_journal` keeps every whole, valid sample line and says what
  it left out.
"""

from __future__ import annotations

import bisect
import contextlib
import fcntl
import json
import math
import os
import stat
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from penpuppet.fileio import (
    JOURNAL_SUFFIX,
    MAX_FILE_BYTES,
    Checker,
    FileProblem,
    name_problem,
    read_bytes,
)
from penpuppet.perform.layers import HOLDS, MODES, WEIGHT_SOURCES, Layer
from penpuppet.perform.takes import ChannelSamples, ChannelTake, DirectTake, PenTake, Samples, Take

JOURNAL_FORMAT = "penpuppet-journal"
JOURNAL_VERSION = 1
MAX_START = 1e7  # seconds: the latest a take may start (what the show format accepts)
MAX_VALUE = 1e6  # the largest magnitude a recorded value may have (the format stores float32)


class JournalBusy(FileProblem):
    """A journal that another recording holds."""


class JournalError(FileProblem):
    """A journal that cannot be written, or whose take cannot be recovered."""


def journal_path(show_path: str | os.PathLike[str]) -> Path:
    """Where a recording into ``show_path`` keeps its journal: beside the file the path names,
    symbolic links followed, so that every spelling of one show has one journal (and one
    lock)."""
    real = Path(os.path.realpath(os.fspath(show_path) or "."))
    return real.with_name(real.name + JOURNAL_SUFFIX)


def holder(path: Path) -> str:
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
                    f"{what} is being recorded by {holder(self.path)}: not touched",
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


HEADER_START = b'{"format": "penpuppet-journal"'


def _header_start(data: bytes) -> bool:
    """Whether ``data`` is how our recorder's header line begins, or a piece of that (a
    recorder cut off while writing it): anything else is not ours to clear."""
    return data.startswith(HEADER_START) or HEADER_START.startswith(data)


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


def _reject_constant(name: str) -> float:
    raise ValueError(f"{name} is not a number")


def _check_header(check: Checker, header: Any) -> None:
    """Everything wrong with a journal header, each with its place, into ``check``."""
    if not isinstance(header, dict):
        check.add("", "the first line is not a journal header")
        return
    if header.get("format") != JOURNAL_FORMAT:
        check.add("$.format", f"expected {JOURNAL_FORMAT!r}, got {header.get('format')!r:.60}")
        return
    for k in header:
        if k not in HEADER_KEYS:
            check.add(f"$.{k!s:.40}", "unknown key")
    version = header.get("version")
    if not (isinstance(version, int) and not isinstance(version, bool) and version >= 1):
        check.add("$.version", f"expected a whole number, got {version!r:.40}")
    elif version > JOURNAL_VERSION:
        check.add("$.version", f"version {version} is newer than this penpuppet reads (1)")

    def number(value: Any, where: str, lo: float, hi: float) -> None:
        ok = isinstance(value, int | float) and not isinstance(value, bool)
        if not (ok and lo <= value <= hi and math.isfinite(value)):
            check.add(where, f"expected a number from {lo:g} to {hi:g}")

    layer = header.get("layer")
    if not isinstance(layer, dict):
        check.add("$.layer", "expected an object")
    else:
        for k in layer:
            if k not in LAYER_KEYS:
                check.add(f"$.layer.{k!s:.40}", "unknown key")
        check.name(layer.get("name"), "$.layer.name")
        mask = layer.get("mask")
        if mask is not None and not (
            isinstance(mask, list)
            and len(mask) <= 4096
            and all(name_problem(m) is None for m in mask)
        ):
            check.add("$.layer.mask", "expected null or a list of channel names")
        if layer.get("mode", "override") not in MODES:
            check.add("$.layer.mode", f"expected one of {', '.join(MODES)}")
        number(layer.get("weight", 1.0), "$.layer.weight", 0.0, 1.0)
        wf = layer.get("weight_from")
        if not (wf is None or (isinstance(wf, str) and wf in WEIGHT_SOURCES)):
            check.add("$.layer.weight_from", "expected null, 'pressure' or 'tilt'")
        if layer.get("hold", "none") not in HOLDS:
            check.add("$.layer.hold", f"expected one of {', '.join(HOLDS)}")
    if (pid := header.get("pid")) is not None and not (
        isinstance(pid, int) and not isinstance(pid, bool) and 0 < pid < 1 << 31
    ):
        check.add("$.pid", "expected a process number")
    if (host := header.get("host")) is not None and not (
        isinstance(host, str) and len(host) <= 255
    ):
        check.add("$.host", "expected a host name")
    if (started := header.get("started")) is not None:
        number(started, "$.started", 0.0, 1e11)
    take = header.get("take")
    if not isinstance(take, dict):
        check.add("$.take", "expected an object")
        return
    for k in take:
        if k not in TAKE_KEYS:
            check.add(f"$.take.{k!s:.40}", "unknown key")
    number(take.get("start"), "$.take.start", 0.0, MAX_START)
    kind = take.get("kind")
    needs = {"pen": "key_set", "direct": "joint", "channels": "channels"}
    if kind not in needs:
        check.add("$.take.kind", f"expected 'pen', 'direct' or 'channels', got {kind!r:.40}")
        return
    for other in set(needs.values()) - {needs[kind]}:
        if other in take:
            check.add(f"$.take.{other}", f"not part of a {kind} take")
    if kind == "pen":
        check.name(take.get("key_set"), "$.take.key_set")
    elif kind == "direct":
        check.name(take.get("joint"), "$.take.joint")
    else:
        ch = take.get("channels")
        if not (
            isinstance(ch, list)
            and 0 < len(ch) <= 4096
            and all(name_problem(c) is None for c in ch)
            and len(set(ch)) == len(ch)
        ):
            check.add("$.take.channels", "expected a list of distinct channel names")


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
    raw = read_fd(fd, path) if fd is not None else read_bytes(path)
    first, newline, rest = raw.partition(b"\n")
    if not newline and _header_start(raw):  # cut off before (or while) writing its header
        return Contents(None, None, 0, "cut off before its header" if raw else None)
    if not newline:
        raise JournalError(path, "line 1", "not a penpuppet journal header")
    try:
        header = json.loads(first, parse_constant=_reject_constant)
    except (ValueError, RecursionError):
        raise JournalError(path, "line 1", "not a penpuppet journal header") from None
    check = Checker()
    _check_header(check, header)
    if check.problems:
        raise JournalError(path, "header", "; ".join(str(p) for p in check.problems))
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


def read_fd(fd: int, path: Path) -> bytes:
    """A journal's bytes, read through a held descriptor."""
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
