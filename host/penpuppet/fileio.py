"""Reading and writing the project's JSON files safely."""

from __future__ import annotations

import contextlib
import errno
import fcntl
import json
import os
import re
import shutil
import stat
import tempfile
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any


class FileProblem(ValueError):
    """A file that cannot be read: which file, where in it (or ``None``), and what is wrong."""

    def __init__(self, path: str | os.PathLike[str], where: str | None, message: str) -> None:
        self.path, self.where, self.message = os.fspath(path), where, message
        super().__init__(f"{self.path}: {where}: {message}" if where else f"{self.path}: {message}")


def output_target(path: str | os.PathLike[str]) -> Path:
    """Where writing ``path`` puts the file: a symbolic link is followed to the file it names
    (which is replaced, never the link), and only a regular file, or a new name in an existing
    folder, may be replaced. Raises FileProblem saying why not."""
    text = os.fspath(path)
    if not text:
        raise FileProblem("''", None, "an empty path names no file")
    if "\0" in text:
        raise FileProblem(repr(text), None, "a path cannot hold a NUL byte")
    target = Path(os.path.realpath(text))
    if text.endswith(JOURNAL_SUFFIX) or target.name.endswith(JOURNAL_SUFFIX):
        raise FileProblem(
            text, None, "is a recording's journal: only its recorder writes it, not replaced"
        )
    try:
        st = target.stat()
    except FileNotFoundError:
        if not target.parent.is_dir():
            raise FileProblem(text, None, f"the folder {target.parent} does not exist") from None
        return target
    except OSError as e:
        raise FileProblem(text, None, f"cannot write: {e.strerror or e}") from None
    if stat.S_ISDIR(st.st_mode):
        raise FileProblem(text, None, "is a folder, not a file: not replaced")
    if not stat.S_ISREG(st.st_mode):
        kind = "a FIFO" if stat.S_ISFIFO(st.st_mode) else "a device or socket"
        raise FileProblem(text, None, f"is {kind}, not a file: not replaced")
    return target


JOURNAL_SUFFIX = ".journal"  # a recording's journal: only show/journal.py writes those

_PENPUPPET_FILE = re.compile(  # an object whose own "format" (not a nested one's) comes early
    rb'\A(?:\xef\xbb\xbf)?\s*\{[^{}]{0,200}?"format"\s*:\s*"(penpuppet-[a-z0-9-]{1,40})"'
)


def penpuppet_kind(path: str | os.PathLike[str]) -> str | None:
    """The format a file names (``penpuppet-show``...) when its first bytes show it is one of
    penpuppet's JSON files (a JSON object whose ``format`` comes near the start), else None."""
    try:
        with open(path, "rb") as f:
            head = f.read(4096)
    except OSError:
        return None
    found = _PENPUPPET_FILE.match(head)
    return found.group(1).decode("ascii") if found else None


def check_replaceable(
    shown: str, target: Path, kind: str | None = None, writer: str | None = None
) -> None:
    """Refuses to replace a penpuppet file (a show, a rig, a puppet, a journal...) by a writer
    of anything else: ``kind`` is the format the writer writes (``penpuppet-show``), ``writer``
    what it is called in the message (by default "a penpuppet show" or "a file of another
    kind")."""
    found = penpuppet_kind(target)
    if found is None or found == kind:
        return
    if writer is None:
        writer = f"a {_kind_name(kind)}" if kind else "a file of another kind"
    raise FileProblem(shown, None, f"is a {_kind_name(found)}: not replaced by {writer}")


def _kind_name(kind: str) -> str:
    return "penpuppet " + kind.removeprefix("penpuppet-")


@contextlib.contextmanager
def atomic_output(
    path: str | os.PathLike[str],
    suffix: str = ".tmp",
    *,
    kind: str | None = None,
    writer: str | None = None,
) -> Iterator[Path]:
    """A temporary file (from ``mkstemp``, beside the target) to write in full; when the block
    ends without an error it is synced and replaces the target, else it is removed and the
    target is left as it was. OS errors become one FileProblem naming the target.

    The temporary file is held under an exclusive ``flock`` until the rename, so that a
    writer killed before it (``kill -9``) leaves a temporary file anyone can tell from a live
    one: each write first removes the dead writers' temporary files of the same target.

    A penpuppet file of another kind than ``kind`` (see check_replaceable) and a journal are
    never replaced."""
    shown = os.fspath(path)
    target = output_target(path)
    check_replaceable(shown, target, kind, writer)
    prefix = f".{target.name[:100]}."
    # only names this writer makes: the prefix, mkstemp's eight characters, its own suffix
    ours = re.compile(re.escape(prefix) + TEMP_RANDOM + re.escape(suffix))
    sweep_stale_temps(target.parent, ours)
    fd, tmp = _locked_temp(shown, prefix, suffix, target.parent)
    try:
        os.fchmod(fd, _mode_for(target))
        yield Path(tmp)
        os.fsync(fd)
        os.replace(tmp, target)
    except OSError as e:
        with contextlib.suppress(OSError):
            os.unlink(tmp)
        raise FileProblem(shown, None, f"cannot write: {e.strerror or e}") from None
    except BaseException:
        with contextlib.suppress(OSError):
            os.unlink(tmp)
        raise
    finally:
        os.close(fd)  # the lock goes with it: after the rename, or the removal
    sync_folder(target.parent, shown)


TEMP_RANDOM = r"[a-z0-9_]{8}"  # the random part of a name from ``mkstemp``
TEMP_TAIL = TEMP_RANDOM + r"(?:\.[A-Za-z0-9]{1,10})?"
"""What follows the prefix in a temporary file's name from ``mkstemp`` (eight of its random
characters, then the writer's suffix): only names of this shape are ever swept."""

LOCK_NAME = ".lock"  # in a temporary folder (a PNG export's): held by its live writer


def _locked_temp(shown: str, prefix: str, suffix: str, folder: Path) -> tuple[int, str]:
    """A fresh ``mkstemp`` file, under our exclusive flock. A sweeper may take the lock and
    remove the file in the instant between mkstemp and flock: then another is made."""
    for _ in range(100):
        try:
            fd, tmp = tempfile.mkstemp(prefix=prefix, suffix=suffix, dir=folder)
        except OSError as e:
            raise FileProblem(shown, None, f"cannot write: {e.strerror or e}") from None
        if _try_lock(fd) != "busy" and _still_there(fd, tmp):
            return fd, tmp
        os.close(fd)
    raise FileProblem(shown, None, "cannot write: no temporary file could be locked")


def _try_lock(fd: int) -> str:
    """``locked`` (an exclusive flock taken), ``busy`` (another process holds it) or
    ``unsupported`` (this file system has no locks: then nothing is ever swept)."""
    try:
        fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
    except BlockingIOError:
        return "busy"
    except OSError:
        return "unsupported"
    return "locked"


def _still_there(fd: int, path: str) -> bool:
    try:
        a, b = os.fstat(fd), os.lstat(path)
    except OSError:
        return False
    return (a.st_dev, a.st_ino) == (b.st_dev, b.st_ino)


def sweep_stale_temps(folder: Path, names: re.Pattern[str]) -> None:
    """Removes from ``folder`` the temporary files (and temporary folders, by the LOCK_NAME
    file inside them) whose name ``names`` matches in full, that we own, and whose flock can
    be taken: their writer is dead. One that is locked (a writer at work), a link, or anything
    that cannot be checked is left alone; this never fails."""
    try:
        entries = list(os.scandir(folder))
    except OSError:
        return
    for entry in entries:
        if not names.fullmatch(entry.name):
            continue
        try:
            st = entry.stat(follow_symlinks=False)
        except OSError:
            continue
        is_dir = stat.S_ISDIR(st.st_mode)
        if st.st_uid != os.getuid() or not (is_dir or stat.S_ISREG(st.st_mode)):
            continue
        lock = os.path.join(entry.path, LOCK_NAME) if is_dir else entry.path
        try:
            fd = os.open(lock, os.O_RDONLY | os.O_NOFOLLOW | os.O_NONBLOCK | os.O_CLOEXEC)
        except OSError:
            continue  # a folder without its lock yet, or gone meanwhile
        try:
            if _try_lock(fd) != "locked":
                continue
            now = os.lstat(entry.path)
            if (now.st_dev, now.st_ino) != (st.st_dev, st.st_ino):
                continue
            if is_dir:
                shutil.rmtree(entry.path, ignore_errors=True)
            else:
                os.unlink(entry.path)
        except OSError:
            continue
        finally:
            os.close(fd)


@contextlib.contextmanager
def locked_folder(folder: Path, shown: str) -> Iterator[None]:
    """An exclusive flock on ``folder`` itself for the block (waiting for another holder):
    what replaces several files in it at once does so one writer at a time."""
    try:
        fd = os.open(folder, os.O_RDONLY | os.O_DIRECTORY | os.O_CLOEXEC)
    except OSError as e:
        raise FileProblem(shown, None, f"cannot write: {e.strerror or e}") from None
    try:
        with contextlib.suppress(OSError):  # no locks on this file system: not serialised
            fcntl.flock(fd, fcntl.LOCK_EX)
        yield
    finally:
        os.close(fd)


def write_atomic(
    path: str | os.PathLike[str],
    text: str | bytes,
    validate: Callable[[bytes], None] | None = None,
    *,
    kind: str | None = None,
    writer: str | None = None,
) -> None:
    """Write a file (text as UTF-8, or bytes as they are) so that a crash, a full disk or an
    I/O error leaves either the old file or the new one, whole. ``validate`` (the reader of
    that kind of file) is given the bytes first: what it refuses is never written. ``kind``
    is the penpuppet format written, if any: only a file of that format is replaced (see
    check_replaceable)."""
    data = text.encode("utf-8") if isinstance(text, str) else text
    if validate is not None:
        validate(data)
    with atomic_output(path, kind=kind, writer=writer) as tmp, open(tmp, "wb") as f:
        f.write(data)


def sync_folder(folder: Path, shown: str) -> None:
    """Makes a rename in ``folder`` durable. Best effort, as far as a file system cannot
    do it at all; but a real I/O error (EIO, ENOSPC...) means the rename may not survive a
    crash: a FileProblem naming ``shown``, so that no caller reports a success (``recover``
    then keeps the journal)."""
    try:
        fd = os.open(folder, os.O_RDONLY | os.O_DIRECTORY | os.O_CLOEXEC)
    except OSError:
        return  # a folder we may write but not read (mode -wx): it cannot be synced
    try:
        os.fsync(fd)
    except OSError as e:
        if e.errno not in _SYNC_UNSUPPORTED:
            why = f"{e.strerror or e} (syncing its folder after the rename)"
            raise FileProblem(shown, None, f"cannot write: {why}") from None
    finally:
        os.close(fd)


# What a file system that cannot sync a folder says: EINVAL (many FUSE and network file systems),
# ENOTSUP/EOPNOTSUPP, ENOSYS, EROFS (a read-only mount has no pending rename to make durable),
# EBADF (a few say so of a read-only descriptor). Nothing else (EIO, ENOSPC, EDQUOT...) passes.
_SYNC_UNSUPPORTED = frozenset(
    {errno.EINVAL, errno.ENOTSUP, errno.EOPNOTSUPP, errno.ENOSYS, errno.EROFS, errno.EBADF}
)


def _mode_for(target: Path) -> int:
    """The replaced file's permissions, or those a new file gets under the umask."""
    try:
        return target.stat().st_mode & 0o777
    except FileNotFoundError:
        umask = os.umask(0)
        os.umask(umask)
        return 0o666 & ~umask


MAX_FILE_BYTES = 512 * 1024 * 1024
"""The largest file any reader takes: a show holding a dozen hour-long takes at 200 Hz (about
25 MB each) is far inside it, and no reader needs more memory than a few times this."""


def shown_path(path: str | os.PathLike[str]) -> str:
    """A file name as a message shows it: control characters escaped, an empty one quoted,
    a very long one shortened."""
    text = os.fspath(path)
    if isinstance(text, bytes):  # pragma: no cover - the project passes text paths
        text = text.decode("utf-8", "replace")
    if not text:
        return "''"
    if any(c < " " or c == "\x7f" for c in text):
        text = text.encode("unicode_escape").decode("ascii")
    return text if len(text) <= 300 else f"{text[:140]}...{text[-140:]}"


def read_bytes(path: str | os.PathLike[str], limit: int | None = None) -> bytes:
    """A regular file's bytes (at most ``limit``, by default MAX_FILE_BYTES), or a FileProblem
    that says why not. A device, a FIFO or a socket is refused without waiting on it."""
    limit = MAX_FILE_BYTES if limit is None else limit
    name = os.fspath(path)
    shown = shown_path(path)
    if not name:
        raise FileProblem(shown, None, "an empty file name")
    if "\0" in str(name):
        raise FileProblem(shown, None, "a file name cannot hold a NUL character")
    try:
        before = os.stat(name)
        _check_kind(shown, before.st_mode)
        fd = os.open(name, os.O_RDONLY | os.O_NONBLOCK | os.O_NOCTTY | os.O_CLOEXEC)
    except FileNotFoundError:
        raise FileProblem(shown, None, "no such file") from None
    except OSError as e:
        raise FileProblem(shown, None, f"cannot read: {e.strerror or e}") from None
    try:
        st = os.fstat(fd)
        _check_kind(shown, st.st_mode)  # it might have been swapped since the stat
        if st.st_size > limit:
            raise FileProblem(shown, None, f"{_too_big(st.st_size, limit)}")
        chunks, total = [], 0
        while total <= limit:
            chunk = os.read(fd, min(1 << 22, limit + 1 - total))
            if not chunk:
                break
            chunks.append(chunk)
            total += len(chunk)
        if total > limit:
            raise FileProblem(shown, None, _too_big(total, limit))
        return b"".join(chunks)
    except OSError as e:
        raise FileProblem(shown, None, f"cannot read: {e.strerror or e}") from None
    finally:
        os.close(fd)


def _check_kind(shown: str, mode: int) -> None:
    if stat.S_ISDIR(mode):
        raise FileProblem(shown, None, "is a folder, not a file")
    if not stat.S_ISREG(mode):
        kind = (
            "a FIFO" if stat.S_ISFIFO(mode) else "a socket" if stat.S_ISSOCK(mode) else "a device"
        )
        raise FileProblem(shown, None, f"is {kind}, not a regular file: not read")


def _too_big(size: int, limit: int) -> str:
    return f"is {size} bytes or more: larger than the {limit} bytes penpuppet reads"


def read_json(path: str | os.PathLike[str]) -> Any:
    """Parse a JSON file, turning every way of failing into one FileProblem that says where."""
    raw = read_bytes(path)
    shown = shown_path(path)
    try:
        text = raw.decode("utf-8")
    except UnicodeDecodeError as e:
        raise FileProblem(shown, f"byte {e.start}", "not UTF-8 text") from None
    return parse_json(text, shown)


def parse_json(text: str, shown: str, where: str | None = None) -> Any:
    """JSON text (a file's, or one of its lines: ``where`` names it) or a FileProblem. A key
    twice in one object is refused (json would keep the last silently), with its place."""
    try:
        return json.loads(text, object_pairs_hook=_no_duplicates)
    except _DuplicateKey as e:
        found = _find_duplicate(text)
        if found is None:  # pragma: no cover - the hook and the finder agree
            raise FileProblem(shown, where, f"duplicate key {json.dumps(e.key)}") from None
        offset, key, inside = found
        message = f"duplicate key {json.dumps(key)} in {inside} (a key may appear once)"
        raise FileProblem(shown, _place(text, offset, where), message) from None
    except json.JSONDecodeError as e:
        place = f"line {e.lineno} column {e.colno}" if where is None else f"{where}"
        raise FileProblem(shown, place, f"invalid JSON: {e.msg}") from None
    except RecursionError:
        place = _place(text, _too_deep(text), where)
        raise FileProblem(shown, place, "JSON nested too deeply") from None
    except ValueError:  # Python refuses integers of more than sys.get_int_max_str_digits()
        found = re.search(r"[0-9]{1000,}", text)
        place = _place(text, found.start() if found else None, where)
        raise FileProblem(shown, place, "a number with thousands of digits") from None


class _DuplicateKey(Exception):
    def __init__(self, key: str) -> None:
        self.key = key


def _no_duplicates(pairs: list[tuple[str, Any]]) -> dict[str, Any]:
    data = dict(pairs)
    if len(data) != len(pairs):
        seen: set[str] = set()
        for key, _ in pairs:
            if key in seen:
                raise _DuplicateKey(key)
            seen.add(key)
    return data


_SPACE = re.compile(r"[ \t\n\r]*")


def _skip(text: str, i: int) -> int:
    """Past the white space at ``i``."""
    found = _SPACE.match(text, i)
    return found.end() if found else i


def _find_duplicate(text: str) -> tuple[int, str, str] | None:
    """Where (the offset of its second occurrence) the first key twice in one object is,
    that key, and the JSON path of the object: a walk over text json has already parsed but
    for its duplicates."""
    decoder = json.JSONDecoder()
    scanstring: Callable[[str, int], tuple[str, int]] = json.decoder.scanstring  # type: ignore[attr-defined]

    class Found(Exception):
        pass

    result: list[tuple[int, str, str]] = []

    def value(i: int, path: str) -> int:
        i = _skip(text, i)
        c = text[i]
        if c == "{":
            i = _skip(text, i + 1)
            if text[i] == "}":
                return i + 1
            seen: set[str] = set()
            while True:
                key, j = scanstring(text, i + 1)
                if key in seen:
                    result.append((i, key, path))
                    raise Found
                seen.add(key)
                j = _skip(text, j)  # then ":"
                j = _skip(text, value(j + 1, path + _step(key)))
                if text[j] == "}":
                    return j + 1
                i = _skip(text, j + 1)  # after ","
        if c == "[":
            i = _skip(text, i + 1)
            if text[i] == "]":
                return i + 1
            k = 0
            while True:
                j = _skip(text, value(i, f"{path}[{k}]"))
                if text[j] == "]":
                    return j + 1
                i, k = j + 1, k + 1
        return decoder.raw_decode(text, i)[1]

    try:
        value(0, "$")
    except Found:
        return result[0]
    except (RecursionError, ValueError, IndexError):
        return None
    return None


def _step(key: str) -> str:
    return f".{key}" if re.fullmatch(r"[A-Za-z_][A-Za-z0-9_]*", key) else f"[{json.dumps(key)}]"


def _place(text: str, offset: int | None, where: str | None) -> str | None:
    if where is not None or offset is None:
        return where
    line = text.count("\n", 0, offset) + 1
    return f"line {line} column {offset - (text.rfind(chr(10), 0, offset) + 1) + 1}"


def _too_deep(text: str, depth: int = 500) -> int | None:
    """Where the nesting of brackets first passes ``depth`` (strings are skipped roughly)."""
    level, in_string, escaped = 0, False, False
    for i, c in enumerate(text):
        if in_string:
            if escaped:
                escaped = False
            elif c == "\\":
                escaped = True
            elif c == '"':
                in_string = False
        elif c == '"':
            in_string = True
        elif c in "[{":
            level += 1
            if level > depth:
                return i
        elif c in "]}":
            level -= 1
    return None
