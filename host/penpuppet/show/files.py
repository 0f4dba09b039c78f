"""Show files (``penpuppet-show``): loading one (from a path, or a bundled show by name) and
saving one, atomically and only as the loader reads it back; where the files it names are
(saved into another folder, they go with it: ``attached``). The document itself: ``codec``.
Its journal, while a take is recorded: ``journal``."""

from __future__ import annotations

import json
import os
from pathlib import Path

from penpuppet.fileio import (
    FormatError,
    Library,
    Problem,
    read_document,
    write_atomic,
)
from penpuppet.show.codec import SHOW_FORMAT, dumps_show, show_from_dict
from penpuppet.show.model import Show

# each bundled character's show: `penpuppet play dog` plays the dog's
CHARACTER_SHOWS = {
    "child": "walk",
    "dog": "trot",
    "snake": "slither",
    "shadow": "shadow-play",
    "skull": "hello",
}
SHOWS = Library("penpuppet.show", "show", CHARACTER_SHOWS, "or a character")


def library_names() -> list[str]:
    """Names of the bundled shows."""
    return SHOWS.names()


def load_show(spec: str | os.PathLike[str]) -> Show:
    """A show from a path, or a bundled show by its name or its character's, as it is on
    disk: a journal beside it is not looked at (``recovery.open_show`` says what it holds)."""
    if not os.fspath(spec):
        raise FormatError([Problem("", "an empty name names no show")], "''")
    path = SHOWS.path(spec)
    if path is not None:
        return load_show_file(path)
    return show_from_dict(*SHOWS.bundled(str(spec)), SHOWS.folder())  # (hello's voice is there)


def load_show_file(path: str | os.PathLike[str]) -> Show:
    """A show file as it is on disk (no journal recovery)."""
    folder = str(Path(path).resolve().parent)
    return show_from_dict(read_document(path), str(path), folder)


def save_show(show: Show, path: str | os.PathLike[str]) -> None:
    """Saves atomically; the bytes are read back by the loader first, so a saved show always
    loads (what it refuses raises FormatError and nothing is written)."""
    folder = str(Path(os.path.realpath(path)).parent) if os.fspath(path) else None

    def loads_again(data: bytes) -> None:
        show_from_dict(json.loads(data), f"{os.fspath(path)} (as it would be saved)", folder)

    write_atomic(path, dumps_show(show), loads_again, kind=SHOW_FORMAT)


def skin_file(folder: str | None, image: str) -> Path | None:
    """The file a skin's image names: absolute as attached in the app (not saved yet), else
    in the show's folder, and only if it stays there (a symbolic link out of it is not
    followed). None when it is not there."""
    try:
        p = Path(image)
        if p.is_absolute():
            return p if p.is_file() else None
        base = Path(folder or ".").resolve()
        resolved = (base / p).resolve()
        return resolved if resolved.is_relative_to(base) and resolved.is_file() else None
    except (OSError, ValueError, RuntimeError):  # too long, a NUL, a loop of links
        return None
