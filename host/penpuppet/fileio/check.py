"""What is wrong with a file, found in full: the problems of every file format, each with its
place (a JSON path such as ``$.links[3]``), gathered by one checker into one error; and the
canonical JSON every format is written in."""

from __future__ import annotations

import json
import math
import os
from collections.abc import Callable, Iterable, Mapping
from dataclasses import dataclass
from typing import Any, TypeGuard, TypeVar

T = TypeVar("T")


class FileProblem(ValueError):
    """A file that cannot be read: which file, where in it (or ``None``), and what is wrong."""

    def __init__(self, path: str | os.PathLike[str], where: str | None, message: str) -> None:
        self.path, self.where, self.message = os.fspath(path), where, message
        super().__init__(f"{self.path}: {where}: {message}" if where else f"{self.path}: {message}")


@dataclass(frozen=True)
class Problem:
    """One thing wrong with a rig or a file, and where: a JSON path such as ``$.links[3]``, a
    line (``line 4``), or ``""`` for the file as a whole (a missing one, say)."""

    where: str
    message: str

    def __str__(self) -> str:
        return f"{self.where}: {self.message}" if self.where else self.message


class FormatError(ValueError):
    """A file (a rig, a pose, a show, a puppet...), or a thing built from one, that is not
    valid; ``problems`` lists every reason found, each with its place."""

    def __init__(self, problems: Iterable[Problem], source: str | None = None) -> None:
        self.problems = tuple(problems)
        self.source = source
        prefix = f"{source}: " if source else ""
        super().__init__("\n".join(prefix + str(p) for p in self.problems))

    @classmethod
    def from_file_problem(cls, e: FileProblem) -> FormatError:
        """A file that could not be read (missing, not JSON...), as a format's error."""
        return cls([Problem(e.where or "", e.message)], e.path)


# -- bounds and values ---------------------------------------------------------------------------

# Bounds on what a file may hold, so that whatever loads also plays, exports and draws.
LIMIT = 1e6  # coordinates and offsets (rig units) and angles (degrees): no drawing needs more
BIG = 1e15  # any other number a file holds, unless its own range is narrower
NAME_LENGTH = 200  # characters in a name (a joint, a layer, a key set...)


def is_number(v: Any, limit: float = BIG) -> TypeGuard[float]:
    """A finite JSON number of at most ``limit`` in size. Integers of any length are compared
    exactly (``float()`` of one with hundreds of digits would raise)."""
    if isinstance(v, bool) or not isinstance(v, int | float):
        return False
    if isinstance(v, float) and not math.isfinite(v):
        return False
    return -limit <= v <= limit


def type_name(v: Any) -> str:
    return {dict: "an object", list: "a list", str: "a string", bool: "true/false"}.get(
        type(v), "null" if v is None else "a number"
    )


def shown_value(v: Any) -> str:
    """A value as a message shows it: short, whatever it is."""
    if isinstance(v, bool) or v is None:
        return repr(v)
    if isinstance(v, int):
        return str(v) if abs(v) < 10**15 else f"a number of {len(str(abs(v)))} digits"
    if isinstance(v, float):
        return f"{v:g}"
    if isinstance(v, str):
        return repr(v) if len(v) <= 60 else repr(v[:40]) + f"... ({len(v)} characters)"
    return type_name(v)


def number_problem(v: Any, lo: float = -BIG, hi: float = BIG) -> str | None:
    if is_number(v, max(abs(lo), abs(hi))) and lo <= v <= hi:
        return None
    got = shown_value(v) if is_number(v, math.inf) else type_name(v)
    return f"expected a number from {lo:g} to {hi:g}, got {got}"


def name_problem(v: Any, empty: bool = False) -> str | None:
    """Why ``v`` cannot be a name (of a joint, a layer...), or None."""
    if not isinstance(v, str):
        return f"expected a name, got {type_name(v)}"
    if not v and not empty:
        return "expected a name, got an empty string"
    if len(v) > NAME_LENGTH:
        return f"a name of {len(v)} characters: at most {NAME_LENGTH}"
    if any(c < " " or "\x7f" <= c <= "\x9f" or c in "\u2028\u2029" for c in v):
        return f"a name cannot hold control characters, got {shown_value(v)}"
    return None


def within(values: Any) -> str:
    """ ", each within LIMIT" when the values are numbers, only too large."""
    if (
        isinstance(values, list)
        and len(values) == 2
        and all(is_number(v, math.inf) for v in values)
        and not all(is_number(v, LIMIT) for v in values)
    ):
        return f", each within {LIMIT:g}"
    return ""


def short_key(key: str) -> str:
    """A JSON key as a path shows it."""
    return key if len(key) <= 60 and key.isprintable() else repr(key[:40]) + "..."


# -- the checker ---------------------------------------------------------------------------------


class Checker:
    """Gathers every problem of one file, each at its JSON path: a check that fails adds its
    problem and returns False (or an empty value), so that reading goes on and every problem
    is reported at once; ``raise_any`` then raises them as one FormatError."""

    def __init__(self) -> None:
        self.problems: list[Problem] = []

    def add(self, where: str, message: str) -> None:
        self.problems.append(Problem(where, message))

    def error(self, source: str | None = None) -> FormatError:
        """The problems found so far, as one error (``source``: the file, as messages name it)."""
        return FormatError(self.problems, source)

    def raise_any(self, source: str | None = None) -> None:
        """Raises the problems found so far, if there are any."""
        if self.problems:
            raise self.error(source)

    def header(self, data: Any, fmt: str, newest: int = 1) -> TypeGuard[dict[str, Any]]:
        """A file's ``format`` and ``version``: False when ``data`` is not a ``fmt`` object at
        all (nothing more can be read); a version this penpuppet cannot read is a problem."""
        if not isinstance(data, dict):
            self.add("$", f"expected a {fmt} object, got {type_name(data)}")
            return False
        if data.get("format") != fmt:
            self.add("$.format", f"expected {fmt!r}, got {data.get('format')!r}")
            return False
        version = data.get("version")
        if not isinstance(version, int) or isinstance(version, bool) or version < 1:
            self.add("$.version", f"expected a whole number, got {shown_value(version)}")
        elif version > newest:
            self.add(
                "$.version",
                f"version {shown_value(version)} is newer than this penpuppet reads ({newest})",
            )
        return True

    def unknown_keys(self, obj: Mapping[str, Any], allowed: set[str], where: str) -> None:
        for k in obj:
            if k not in allowed:
                self.add(f"{where}.{short_key(k)}", "unknown key")

    def obj(self, value: Any, where: str, allowed: set[str]) -> TypeGuard[dict[str, Any]]:
        if not isinstance(value, dict):
            self.add(where, f"expected an object, got {type_name(value)}")
            return False
        self.unknown_keys(value, allowed, where)
        return True

    def name(self, value: Any, where: str) -> TypeGuard[str]:
        why = name_problem(value)
        if why is None:
            return True
        self.add(where, why)
        return False

    def number(self, value: Any, where: str, lo: float, hi: float) -> TypeGuard[float]:
        why = number_problem(value, lo, hi)
        if why is None:
            return True
        self.add(where, why)
        return False

    def boolean(self, value: Any, where: str) -> TypeGuard[bool]:
        if isinstance(value, bool):
            return True
        self.add(where, f"expected true or false, got {type_name(value)}")
        return False

    def list_of(self, value: Any, where: str) -> list[Any]:
        if isinstance(value, list):
            return value
        self.add(where, f"expected a list, got {type_name(value)}")
        return []

    def unique_name(self, item: Any, seen: dict[str, int], where: str, i: int, what: str) -> None:
        """Notes item i's name in ``seen``, or a problem if an earlier item has it."""
        name = item.get("name") if isinstance(item, dict) else None
        if not isinstance(name, str):
            return
        if name in seen:
            self.add(
                f"{where}[{i}].name",
                f"duplicate {what} name {name!r} (first at {where}[{seen[name]}])",
            )
        else:
            seen[name] = i

    def absorb(self, err: FormatError, base: str) -> None:
        """The problems of a part read on its own (a rig inside a show), at their place in
        this file: ``$`` becomes ``base``."""
        for p in err.problems:
            self.problems.append(Problem(base + p.where.removeprefix("$"), p.message))

    def rebased(self, base: str, read: Callable[[], T]) -> T | None:
        """What ``read`` returns, or None with its problems absorbed at ``base``."""
        try:
            return read()
        except FormatError as e:
            self.absorb(e, base)
            return None


# -- writing -------------------------------------------------------------------------------------


def dumps(data: Mapping[str, Any]) -> str:
    """Canonical JSON: two-space indent, list items of objects one per line, a final newline."""
    lines = ["{"]
    items = list(data.items())
    for n, (key, value) in enumerate(items):
        comma = "," if n < len(items) - 1 else ""
        if isinstance(value, list) and value and all(isinstance(v, dict | list) for v in value):
            lines.append(f"  {json.dumps(key)}: [")
            for m, v in enumerate(value):
                lines.append("    " + json.dumps(v) + ("," if m < len(value) - 1 else ""))
            lines.append(f"  ]{comma}")
        else:
            lines.append(f"  {json.dumps(key)}: {json.dumps(value)}{comma}")
    lines.append("}")
    return "\n".join(lines) + "\n"
