"""Writing the project's files safely: whole or not at all, never over a file of another kind."""

from __future__ import annotations

import contextlib
import errno
import fcntl
import os
import re
import shutil
import stat
import tempfile
from collections.abc import Callable, Iterator
from pathlib import Path

from penpuppet.fileio.check import FileProblem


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


def check_writable(path: str | os.PathLike[str], probe: bool = False) -> None:
    """Refuses, before any work, an output that could not be written: an empty name, a
    missing folder, a folder, a FIFO or a device; with ``probe``, a folder that takes no new
    file (read-only, no permission, full), tried with a file made and removed (before a long
    session whose result would otherwise be lost at its end)."""
    target = output_target(path)
    if probe:
        try:
            fd, tmp = tempfile.mkstemp(prefix=".penpuppet-probe.", dir=target.parent)
            try:
                os.write(fd, b"\0" * 4096)
            finally:
                os.close(fd)
                os.unlink(tmp)
        except OSError as e:
            raise FileProblem(path, None, f"cannot be written there: {e.strerror or e}") from None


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


def copy_new(source: Path, folder: Path, name: str) -> tuple[Path, bool]:
    """Copies ``source`` into ``folder`` as ``name``, or ``STEM-1.EXT``, ``STEM-2.EXT``...: the
    first of those names that is free, or that already holds the same bytes (then nothing is
    copied). The copy is written whole into a ``mkstemp`` file beside, synced, and linked in
    under its name, so it never replaces a file and a failure (a full disk, an I/O error)
    leaves nothing behind: one FileProblem naming the source or the copy. Returns where the
    bytes are and whether this call made that file."""
    stem, suffix = Path(name).stem, Path(name).suffix
    candidates = (name if n == 0 else f"{stem}-{n}{suffix}" for n in range(10_000))
    prefix = f".{name[:100]}."
    sweep_stale_temps(folder, re.compile(re.escape(prefix) + TEMP_RANDOM + r"\.tmp"))
    dest = _free_or_same(source, folder, candidates)
    if dest.exists():
        return dest, False
    shown = os.fspath(dest)
    try:
        src = open(source, "rb")  # noqa: SIM115 (the block below closes it)
    except OSError as e:
        raise FileProblem(source, None, f"cannot be read: {e.strerror or e}") from None
    with src:
        fd, tmp = _locked_temp(shown, prefix, ".tmp", folder)
        try:
            with open(tmp, "wb") as out:
                shutil.copyfileobj(src, out, 1 << 20)
                out.flush()
                os.fsync(out.fileno())
            while True:
                try:
                    _link_new(tmp, dest)
                    break
                except FileExistsError:  # another writer took the name meanwhile: the next
                    dest = _free_or_same(source, folder, candidates)
                    if dest.exists():
                        return dest, False
                    shown = os.fspath(dest)
        except OSError as e:
            raise FileProblem(shown, None, f"cannot write: {e.strerror or e}") from None
        finally:
            with contextlib.suppress(OSError):
                os.unlink(tmp)
            os.close(fd)
    sync_folder(folder, shown)
    return dest, True


def _link_new(tmp: str, dest: Path) -> None:
    """Gives ``tmp`` the name ``dest``, which must be free (FileExistsError if not): a hard
    link, or on a file system without them (FAT, some network ones) a rename checked first."""
    try:
        os.link(tmp, dest)
    except FileExistsError:
        raise
    except OSError as e:
        if e.errno not in _NO_LINKS:
            raise
        if os.path.lexists(dest):
            raise FileExistsError(errno.EEXIST, "exists", os.fspath(dest)) from None
        os.rename(tmp, dest)


_NO_LINKS = frozenset({errno.EPERM, errno.ENOTSUP, errno.EOPNOTSUPP, errno.ENOSYS, errno.EMLINK})


def _free_or_same(source: Path, folder: Path, names: Iterator[str]) -> Path:
    """The first of ``names`` in ``folder`` that is free or holds the bytes of ``source``."""
    for candidate in names:
        dest = folder / candidate
        if not os.path.lexists(dest) or _same_bytes(dest, source):
            return dest
    raise FileProblem(folder / source.name, None, "cannot write: no free name for the copy")


def _same_bytes(a: Path, b: Path) -> bool:
    """Whether regular file ``a`` holds what ``b`` holds (read a megabyte at a time)."""
    try:
        if not a.is_file() or a.is_symlink() or a.stat().st_size != b.stat().st_size:
            return False
        with open(a, "rb") as fa, open(b, "rb") as fb:
            while True:
                x, y = fa.read(1 << 20), fb.read(1 << 20)
                if x != y:
                    return False
                if not x:
                    return True
    except OSError:
        return False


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
