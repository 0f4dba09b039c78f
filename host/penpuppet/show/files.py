"""Show files (``penpuppet-show``): loading one (from a path, or a bundled show by name) and
saving one, atomically and only as the loader reads it back; where the files it names are
(saved into another folder, they go with it: ``attached``). The document itself: ``codec``.
Its journal, while a take is recorded: ``journal``."""

from __future__ import annotations

import json
import os
from importlib import resources
from pathlib import Path

from penpuppet.fileio import (
    FileProblem,
    FormatError,
    Library,
    Problem,
    penpuppet_kind,
    read_document,
    write_atomic,
)
from penpuppet.show.codec import SHOW_FORMAT
from penpuppet.show.ensemble import dumps_ensemble, ensemble_from_dict
from penpuppet.show.model import Ensemble, Show

# each bundled character's show: `penpuppet play dog` plays the dog's
CHARACTER_SHOWS = {
    "child": "walk",
    "dog": "trot",
    "snake": "slither",
    "shadow": "shadow-play",
    "skull": "hello",
}
# the commands that read a show of several characters
SEVERAL = "play, live, serve and check"
SHOWS = Library("penpuppet.show", "show", CHARACTER_SHOWS, "or a character")


def library_names(one_character: bool = False) -> list[str]:
    """Names of the bundled shows (``one_character``: only the shows of one, the app's)."""
    names = SHOWS.names()
    if not one_character:
        return names
    folder = resources.files("penpuppet.show") / "library"
    return [n for n in names if b'"characters"' not in (folder / f"{n}.json").read_bytes()]


def load_show(spec: str | os.PathLike[str]) -> Show:
    """A one-character show from a path, or a bundled show by its name or its character's,
    as it is on disk: a journal beside it is not looked at (``recovery.open_show`` says what
    it holds). A show of several characters is refused, naming them (``load_ensemble``
    reads it)."""
    return solo_of(load_ensemble(spec), _shown(spec))


def load_show_file(path: str | os.PathLike[str]) -> Show:
    """A one-character show file as it is on disk (no journal recovery)."""
    return solo_of(load_ensemble_file(path), str(path))


def load_ensemble(spec: str | os.PathLike[str]) -> Ensemble:
    """A show of any number of characters, as ``load_show`` finds it."""
    if not os.fspath(spec):
        raise FormatError([Problem("", "an empty name names no show")], "''")
    path = SHOWS.path(spec)
    if path is not None:
        return load_ensemble_file(path)
    return ensemble_from_dict(*SHOWS.bundled(str(spec)), SHOWS.folder())  # (hello's voice is there)


def load_ensemble_file(path: str | os.PathLike[str]) -> Ensemble:
    folder = str(Path(path).resolve().parent)
    return ensemble_from_dict(read_document(path), str(path), folder)


def solo_of(ensemble: Ensemble, source: str) -> Show:
    """The one character's show, or FormatError saying why this show is not one: the
    commands that take one character refuse it, so that none of them loses the others."""
    solo = ensemble.solo()
    if solo is not None:
        return solo
    if len(ensemble.characters) > 1:
        why = f"{len(ensemble.characters)} characters ({', '.join(ensemble.names)})"
    else:
        why = f"its one character {ensemble.characters[0].name!r} stands on a stage"
    message = f"{why}: this takes a show of one character (only {SEVERAL} read more)"
    raise FormatError([Problem("$.characters", message)], source)


def _shown(spec: str | os.PathLike[str]) -> str:
    path = SHOWS.path(spec)
    return str(path) if path is not None else str(spec)


def save_show(show: Show, path: str | os.PathLike[str]) -> None:
    """Saves atomically; the bytes are read back by the loader first, so a saved show always
    loads (what it refuses raises FormatError and nothing is written). A file that holds a
    show of several characters is not replaced by one character (``refuse_several``)."""
    refuse_several(path)
    save_ensemble(Ensemble.of(show), path)


def refuse_several(path: str | os.PathLike[str]) -> None:
    """FileProblem if ``path`` holds a show of several characters (or one placed on a
    stage), which a show of one saved there would lose: the app, a recording and every
    other writer of one character refuse it rather than lose the others."""
    try:
        data = Path(path).read_bytes() if penpuppet_kind(path) == SHOW_FORMAT else b""
    except OSError:
        return  # not there, or not readable: the writer says what it meets
    if b'"characters"' not in data:
        return  # (a show of one has no such key; a name that says it is read on)
    try:
        there = ensemble_from_dict(json.loads(data))
    except (ValueError, FormatError):
        return  # not a show this reads: replacing it is the writer's own rule
    if there.solo() is None:
        names = ", ".join(there.names)
        raise FileProblem(
            path,
            None,
            f"holds a show of {len(there.characters)} characters ({names}): one character saved "
            "over it would lose the others (save it under another name)",
        )


def save_ensemble(ensemble: Ensemble, path: str | os.PathLike[str]) -> None:
    """Saves a show of any number of characters, as ``save_show`` does (one character is
    saved as a one-character show)."""
    folder = str(Path(os.path.realpath(path)).parent) if os.fspath(path) else None

    def loads_again(data: bytes) -> None:
        shown = f"{os.fspath(path)} (as it would be saved)"
        ensemble_from_dict(json.loads(data), shown, folder)

    write_atomic(path, dumps_ensemble(ensemble), loads_again, kind=SHOW_FORMAT)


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
