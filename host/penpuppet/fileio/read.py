"""Reading the project's files safely: bounded, regular files only, JSON with no key twice."""

from __future__ import annotations

import json
import os
import re
import stat
from collections.abc import Callable
from typing import Any

from penpuppet.fileio.check import FileProblem, FormatError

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


def read_document(path: str | os.PathLike[str]) -> Any:
    """A file's JSON (``read_json``), what makes it unreadable raised as a FormatError: the one
    error a format's reader raises."""
    try:
        return read_json(path)
    except FileProblem as e:
        raise FormatError.from_file_problem(e) from None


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
        deepest = _place(text, _too_deep(text), where)
        raise FileProblem(shown, deepest, "JSON nested too deeply") from None
    except ValueError:  # Python refuses integers of more than sys.get_int_max_str_digits()
        digits = re.search(r"[0-9]{1000,}", text)
        longest = _place(text, digits.start() if digits else None, where)
        raise FileProblem(shown, longest, "a number with thousands of digits") from None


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
    # json.decoder has it; typeshed's stub leaves it out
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
