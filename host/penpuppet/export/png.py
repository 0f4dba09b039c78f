"""Numbered PNG frames into a folder, the set whole or not at all."""

from __future__ import annotations

import contextlib
import fcntl
import os
import re
import shutil
import stat
import tempfile
from pathlib import Path

from PIL import Image, PngImagePlugin

from penpuppet.export.framing import (
    Frames,
    Progress,
    check_frames,
    frame_count,
    frames,
)
from penpuppet.fileio import (
    LOCK_NAME,
    TEMP_TAIL,
    FileProblem,
    locked_folder,
    sweep_stale_temps,
    sync_folder,
)
from penpuppet.show.model import Show

FRAME_MARK = "penpuppet-frame"  # a PNG text chunk: the frames an export wrote (and may remove)


def _our_frame(path: Path) -> bool:
    """Whether ``path`` is a frame a PNG export wrote (its name and its text chunk say so)."""

    try:
        with Image.open(path) as img:
            return img.format == "PNG" and FRAME_MARK in getattr(img, "text", {})
    except (OSError, ValueError, Image.DecompressionBombError):
        return False


FRAMES_TEMP = ".penpuppet-frames."  # a PNG export's temporary folder, inside the target one


def export_png(
    show: Show,
    folder: str | os.PathLike[str],
    fps: float = 25.0,
    size: tuple[int, int] = (640, 360),
    progress: Progress | None = None,
    skeleton: bool = True,
) -> int:
    """Frames ``frame_NNNNN.png`` into ``folder`` (made if missing), the set whole or not at
    all: every frame is rendered and synced into a fresh temporary folder inside ``folder``
    first, and only then moved into place, under an exclusive flock on ``folder`` (two exports
    at once: the last one's set wins, whole). Frames that an earlier export wrote there beyond
    this one's count are then removed, so the folder holds a fresh set; any other file is left
    alone. On any failure (a full disk, an I/O error, a kill while rendering) the old frames
    stay as they were; the temporary folder of a killed export is removed by the next."""
    out = Path(folder)
    if out.exists() and not out.is_dir():
        raise FileProblem(out, None, "PNG frames go into a folder, and this is not one")
    check_frames(show, fps, frame_count(show, fps))
    made = not out.exists()
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as e:
        raise FileProblem(out, None, f"cannot make the folder: {e.strerror or e}") from None
    info = PngImagePlugin.PngInfo()
    info.add_text(FRAME_MARK, show.name)
    sweep_stale_temps(out, re.compile(re.escape(FRAMES_TEMP) + TEMP_TAIL))
    return _write_pngs(frames(show, fps, size, progress, skeleton=skeleton), out, made, info)


def _write_pngs(rendered: Frames, out: Path, made: bool, info: PngImagePlugin.PngInfo) -> int:
    done = False
    try:
        temp = Path(tempfile.mkdtemp(prefix=FRAMES_TEMP, dir=out))
    except OSError as e:
        _remove_if_made(out, made)
        raise FileProblem(out, None, f"cannot write: {e.strerror or e}") from None
    try:
        lock = os.open(temp / LOCK_NAME, os.O_RDWR | os.O_CREAT | os.O_EXCL | os.O_CLOEXEC, 0o600)
        try:
            fcntl.flock(lock, fcntl.LOCK_EX)  # held until the end: this export is alive
            names = []
            for k, img in enumerate(rendered):
                name = f"frame_{k:05d}.png"
                img.save(temp / name, format="PNG", optimize=True, pnginfo=info)
                _sync_file(temp / name)
                names.append(name)
            with locked_folder(out, os.fspath(out)):
                _swap_in(out, temp, names)
                _remove_stale_frames(out, len(names))
                sync_folder(out, os.fspath(out))
            done = True
            return len(names)
        finally:
            os.close(lock)
    except OSError as e:
        raise FileProblem(out, None, f"cannot write: {e.strerror or e}") from None
    finally:
        shutil.rmtree(temp, ignore_errors=True)
        if not done:
            _remove_if_made(out, made)


def _sync_file(path: Path) -> None:
    fd = os.open(path, os.O_RDONLY | os.O_CLOEXEC)
    try:
        os.fsync(fd)
    finally:
        os.close(fd)


def _remove_if_made(out: Path, made: bool) -> None:
    if made:
        with contextlib.suppress(OSError):
            out.rmdir()  # only while it is empty


def _swap_in(out: Path, temp: Path, names: list[str]) -> None:
    """Moves the frames ``names`` from ``temp`` into ``out``; on an error, puts back what was
    there (the frames replaced wait in ``temp`` until every new one is in place)."""
    for name in names:
        try:
            st = os.lstat(out / name)
        except FileNotFoundError:
            continue
        if not stat.S_ISREG(st.st_mode):
            raise FileProblem(out / name, None, "is not a regular file: not replaced")
    moved: list[tuple[Path, Path | None]] = []
    try:
        for name in names:
            dest = out / name
            backup = None
            if os.path.lexists(dest):
                backup = temp / f"was-{name}"
                os.replace(dest, backup)
            moved.append((dest, backup))
            os.replace(temp / name, dest)
    except OSError:
        for dest, backup in reversed(moved):
            with contextlib.suppress(OSError):
                if backup is not None:
                    os.replace(backup, dest)
                else:
                    os.unlink(dest)
        raise


def _remove_stale_frames(out: Path, count: int) -> None:
    for stale in sorted(out.glob("frame_*.png")):
        tail = stale.stem.removeprefix("frame_")
        if tail.isdigit() and int(tail) >= count and stale.is_file() and _our_frame(stale):
            try:
                stale.unlink()
            except OSError as e:
                raise FileProblem(
                    stale, None, f"cannot remove an old frame: {e.strerror}"
                ) from None
