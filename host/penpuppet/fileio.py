"""Reading and writing the project's JSON files safely."""

from __future__ import annotations

import contextlib
import json
import os
import tempfile
from pathlib import Path
from typing import Any


class FileProblem(ValueError):
    """A file that cannot be read: which file, where in it (or ``None``), and what is wrong."""

    def __init__(self, path: str | os.PathLike[str], where: str | None, message: str) -> None:
        self.path, self.where, self.message = os.fspath(path), where, message
        super().__init__(f"{self.path}: {where}: {message}" if where else f"{self.path}: {message}")


def write_atomic(path: str | os.PathLike[str], text: str | bytes) -> None:
    """Write a file (text, or bytes as they are) so that a crash leaves either the old file or
    the new one, whole."""
    target = Path(path)
    fd, tmp = tempfile.mkstemp(prefix=f".{target.name}.", suffix=".tmp", dir=target.parent or ".")
    try:
        os.fchmod(fd, _mode_for(target))
        with (
            os.fdopen(fd, "wb")
            if isinstance(text, bytes)
            else os.fdopen(fd, "w", encoding="utf-8", newline="\n")
        ) as f:
            f.write(text)
            f.flush()
            os.fsync(f.fileno())
        os.replace(tmp, target)
    except BaseException:
        with contextlib.suppress(OSError):
            os.unlink(tmp)
        raise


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
