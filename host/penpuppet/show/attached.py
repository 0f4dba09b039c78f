"""The files a show names (its skins' images, its audio tracks' sound) carried with it when it
is saved somewhere else: the app's Save As, a take recorded into a new file, ``recover --to``.
A show names them relative to its own folder, so a show saved into another folder would name
files that are not there; each one that would not be found from the new folder is copied
beside the show (``NAME-images/``, ``NAME-audio/``) and named again there."""

from __future__ import annotations

import contextlib
import os
from collections.abc import Iterator
from dataclasses import dataclass, field, replace
from pathlib import Path

from penpuppet.fileio import FileProblem, copy_new
from penpuppet.show.files import save_show, skin_file
from penpuppet.show.model import Show


def save_show_as(show: Show, path: str | os.PathLike[str]) -> Show:
    """Saves ``show`` at ``path`` with its files carried beside it (see ``carried``); returns
    the show as saved (its files named from its new folder, which it is now in). A failure
    leaves neither the show nor any copy made for it."""
    with carried(show, path) as moved:
        save_show(moved, path)
    return moved


@contextlib.contextmanager
def carried(show: Show, path: str | os.PathLike[str]) -> Iterator[Show]:
    """The show as it will be saved at ``path``: every skin image and audio file it names that
    is not inside that folder is copied into ``<name>-images/`` or ``<name>-audio/`` beside it
    (a file of that name holding other bytes is not replaced: the copy takes ``NAME-1.EXT``),
    and named relative to the folder. Only that folder is written to. A missing file keeps its
    place in the show (named where it would be), so that saving never loses work: the show
    plays without it until it is there. When the block fails, the copies made for it (and the
    folders made for them) are removed."""
    target = Path(os.path.realpath(path)).parent
    stem = Path(path).stem
    made = _Made()
    try:
        skins = tuple(
            replace(s, image=_carry(show, s.image, target, f"{stem}-images", made))
            for s in show.skins
        )
        audio = tuple(
            replace(a, file=_carry(show, a.file, target, f"{stem}-audio", made)) for a in show.audio
        )
        yield replace(show, skins=skins, audio=audio, folder=str(target))
    except BaseException:
        made.undo()
        raise


@dataclass
class _Made:
    """What carrying made so far: files, then the folders they went in."""

    files: list[Path] = field(default_factory=list)
    folders: list[Path] = field(default_factory=list)

    def undo(self) -> None:
        for p in reversed(self.files):
            with contextlib.suppress(OSError):
                p.unlink()
        for d in reversed(self.folders):
            with contextlib.suppress(OSError):  # not empty: someone else's file is there now
                d.rmdir()


def _carry(show: Show, name: str, target: Path, sub: str, made: _Made) -> str:
    """What the show saved in ``target`` calls the file it calls ``name``, copied into
    ``target/sub`` when it is elsewhere."""
    found = skin_file(show.folder, name)  # where the app, play and the exports find it
    keep = Path(name)
    if found is None:  # missing: named where it belongs, to be put there
        moved = keep.is_absolute() or (
            show.folder is not None and Path(show.folder).resolve() != target
        )
        return f"{sub}/{keep.name}" if moved else name
    return bring(found, target, sub, made)


def bring(found: Path, target: Path, sub: str, made: _Made | None = None) -> str:
    """What a show in folder ``target`` calls the file ``found``: its path from there when it
    is inside, else the name of its copy in ``target/sub`` (made if missing; ``made`` keeps
    what was made, to be taken back)."""
    source = found.resolve()
    if source.is_relative_to(target):
        return source.relative_to(target).as_posix()
    folder = target / sub
    if os.path.lexists(folder) and not folder.resolve().is_relative_to(target):
        raise FileProblem(folder, None, "leads outside the show's folder: not written to")
    if not folder.exists():
        try:
            folder.mkdir()
        except OSError as e:
            raise FileProblem(folder, None, f"cannot write: {e.strerror or e}") from None
        if made is not None:
            made.folders.append(folder)
    dest, new = copy_new(source, folder, source.name)
    if new and made is not None:
        made.files.append(dest)
    return f"{sub}/{dest.name}"
