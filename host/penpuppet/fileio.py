"""Reading and writing the project's JSON files safely."""

from __future__ import annotations

import contextlib
import json
import os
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


@contextlib.contextmanager
def atomic_output(path: str | os.PathLike[str], suffix: str = ".tmp") -> Iterator[Path]:
    """A temporary file (from ``mkstemp``, beside the target) to write in full; when the block
    ends without an error it is synced and replaces the target, else it is removed and the
    target is left as it was. OS errors become one FileProblem naming the target."""
    shown = os.fspath(path)
    target = output_target(path)
    try:
        prefix = f".{target.name[:100]}."
        fd, tmp = tempfile.mkstemp(prefix=prefix, suffix=suffix, dir=target.parent)
    except OSError as e:
        raise FileProblem(shown, None, f"cannot write: {e.strerror or e}") from None
    try:
        os.fchmod(fd, _mode_for(target))
        os.close(fd)
        yield Path(tmp)
        fd = os.open(tmp, os.O_RDONLY | os.O_CLOEXEC)
        try:
            os.fsync(fd)
        finally:
            os.close(fd)
        os.replace(tmp, target)
        _sync_folder(target.parent)
    except OSError as e:
        with contextlib.suppress(OSError):
            os.unlink(tmp)
        raise FileProblem(shown, None, f"cannot write: {e.strerror or e}") from None
    except BaseException:
        with contextlib.suppress(OSError):
            os.unlink(tmp)
        raise


def write_atomic(
    path: str | os.PathLike[str],
    text: str | bytes,
    validate: Callable[[bytes], None] | None = None,
) -> None:
    """Write a file (text as UTF-8, or bytes as they are) so that a crash, a full disk or an
    I/O error leaves either the old file or the new one, whole. ``validate`` (the reader of
    that kind of file) is given the bytes first: what it refuses is never written."""
    data = text.encode("utf-8") if isinstance(text, str) else text
    if validate is not None:
        validate(data)
    with atomic_output(path) as tmp, open(tmp, "wb") as f:
        f.write(data)


def _sync_folder(folder: Path) -> None:
    """Makes a rename in ``folder`` durable (best effort: some file systems cannot)."""
    try:
        fd = os.open(folder, os.O_RDONLY | os.O_DIRECTORY | os.O_CLOEXEC)
    except OSError:
        return
    try:
        os.fsync(fd)
    except OSError:
        pass
    finally:
        os.close(fd)


def _mode_for(target: Path) -> int:
    """The replaced file's permissions, or those a new file gets under the umask."""
    try:
        return target.stat().st_mode & 0o777
    except FileNotFoundError:
        umask = os.umask(0)
        os.umask(umask)
        return 0o666 & ~umask


def read_bytes(path: str | os.PathLike[str]) -> bytes:
    """A file's bytes, or a FileProblem that says why not."""
    try:
        return Path(path).read_bytes()
    except FileNotFoundError:
        raise FileProblem(path, None, "no such file") from None
    except IsADirectoryError:
        raise FileProblem(path, None, "is a folder, not a file") from None
    except OSError as e:
        raise FileProblem(path, None, f"cannot read: {e.strerror}") from None


def read_json(path: str | os.PathLike[str]) -> Any:
    """Parse a JSON file, turning every way of failing into one FileProblem that says where."""
    raw = read_bytes(path)
    try:
        text = raw.decode("utf-8")
    except UnicodeDecodeError as e:
        raise FileProblem(path, f"byte {e.start}", "not UTF-8 text") from None
    try:
        return json.loads(text)
    except json.JSONDecodeError as e:
        where = f"line {e.lineno} column {e.colno}"
        raise FileProblem(path, where, f"invalid JSON: {e.msg}") from None
    except RecursionError:
        raise FileProblem(path, None, "JSON nested too deeply") from None
