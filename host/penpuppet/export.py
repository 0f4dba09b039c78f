"""Exports of a show: joint angles as CSV, and the rendered character as GIF, MP4 or PNGs.

Frames are sampled at ``k / fps`` for k = 0 .. floor(duration * fps), from the composed show, so
every export of a show is the same: the CSV is identical byte for byte on every run.
"""

from __future__ import annotations

import contextlib
import fcntl
import math
import os
import re
import shutil
import stat
import subprocess
import sys
import tempfile
from collections.abc import Callable, Iterator
from pathlib import Path

import numpy as np
from PIL import Image

from penpuppet.fileio import (
    LOCK_NAME,
    TEMP_TAIL,
    FileProblem,
    atomic_output,
    locked_folder,
    sweep_stale_temps,
    sync_folder,
    write_atomic,
)
from penpuppet.rig.kinematics import forward
from penpuppet.rig.pose import Pose
from penpuppet.show.model import Show

FORMATS = ("csv", "gif", "mp4", "png")
Progress = Callable[[int, int], None]


def frame_times(
    show: Show, fps: float, t_from: float = 0.0, t_to: float | None = None
) -> np.ndarray:
    end = show.duration if t_to is None else t_to
    count = math.floor((end - t_from) * fps + 1e-9) + 1
    return t_from + np.arange(max(count, 1)) / fps


def frame_count(show: Show, fps: float) -> int:
    """How many frames ``frame_times`` gives, without making them."""
    return max(math.floor(show.duration * fps + 1e-9) + 1, 1)


def poses(show: Show, times: np.ndarray) -> Iterator[Pose]:
    composer = show.composer
    for t in times:
        yield composer.pose_at(float(t))


def _fixed(v: float) -> str:
    return f"{round(v, 6) + 0.0:.6f}"  # + 0.0: no "-0.000000"


def _single(v: float) -> str:
    """A value that went through the show format's float32 (a take's samples: the root's
    x and y): the digits float32 holds, not its binary noise (278.6, not 278.600006)."""
    text = np.format_float_positional(np.float32(v), unique=True, trim="-")
    return "0" if text in ("-0", "0") else text


def export_csv(show: Show, path: str | os.PathLike[str], fps: float = 50.0) -> int:
    """``t``, one column per joint angle in degrees (named after the joint; the root's is the
    world orientation) with six decimals, then ``root_x``, ``root_y`` in rig units with the
    digits their float32 samples hold. Returns the number of rows. ``-`` as the path writes to
    standard output."""
    check_frames(show, fps, frame_count(show, fps), MAX_ROWS)
    times = frame_times(show, fps)
    names = show.rig.joint_names
    lines = [",".join(("t", *names, "root_x", "root_y"))]
    for t, pose in zip(times, poses(show, times), strict=True):
        angles = np.degrees(pose.angles)
        cells = [
            _fixed(float(t)),
            *(_fixed(float(a)) for a in angles),
            _single(pose.x),
            _single(pose.y),
        ]
        lines.append(",".join(cells))
    text = "\n".join(lines) + "\n"
    if os.fspath(path) == "-":
        sys.stdout.write(text)
        sys.stdout.flush()
    else:
        write_atomic(path, text, writer="a csv export")
    return len(times)


def view_frame(show: Show, times: np.ndarray) -> tuple[float, float, float, float]:
    """One view for the whole animation: every joint of every frame, with a margin."""
    xs, ys = [], []
    for pose in poses(show, times):
        xy = forward(show.rig, pose)
        xs += [xy[:, 0].min(), xy[:, 0].max()]
        ys += [xy[:, 1].min(), xy[:, 1].max()]
    return (min(xs), min(ys), max(xs), max(ys))


def frames(
    show: Show,
    fps: float,
    size: tuple[int, int],
    progress: Progress | None = None,
    palette: Image.Image | None = None,
    keep: Callable[[int], bool] | None = None,
) -> Frames:
    """The show's frames in order (mapped onto ``palette`` if given; only those ``keep`` takes).

    Long exports render on every core: forked workers draw the frames while this process
    writes them, in order. Not where forking is unsafe (threads running, Qt loaded: the app).
    The workers start here, so an exporter makes this before it opens or locks anything (a
    worker must not hold a copy of a lock), and closes it (``with``) when done."""
    return Frames(show, fps, size, progress, palette, keep)


class Frames:
    def __init__(self, show, fps, size, progress, palette, keep) -> None:
        times = frame_times(show, fps)
        self.progress, self.total = progress, len(times)
        self.wanted = [k for k in range(len(times)) if keep is None or keep(k)]
        self.job = _Job(show, times, view_frame(show, times), size, palette)
        workers = _workers(len(self.wanted))
        self.pool = _start_pool(self.job, workers) if workers > 1 else None
        self._running: Iterator[Image.Image] | None = None

    def __iter__(self) -> Iterator[Image.Image]:
        job = self.job
        if self.pool is None:
            made: Iterator[Image.Image] = map(job.image, self.wanted)
        else:
            made = (job.decode(d) for d in self.pool.imap(_render_in_worker, self.wanted, 4))
        try:
            for k, img in zip(self.wanted, made, strict=True):
                if self.progress:
                    self.progress(k + 1, self.total)
                yield img
            if self.progress and self.wanted and self.wanted[-1] + 1 < self.total:
                self.progress(self.total, self.total)
        finally:
            self.close()

    def __next__(self) -> Image.Image:
        if self._running is None:
            self._running = self.__iter__()
        return next(self._running)

    def close(self) -> None:
        if self.pool is not None:
            self.pool.terminate()
            self.pool.join()
            self.pool = None

    def __enter__(self) -> Frames:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


class _Job:
    """What every frame of an export needs: handed to forked workers by inheritance."""

    def __init__(self, show: Show, times: np.ndarray, view, size, palette) -> None:
        self.show, self.times, self.view, self.size, self.palette = show, times, view, size, palette

    def image(self, k: int) -> Image.Image:
        from penpuppet.render import render_pose  # Pillow's drawing, only for picture exports

        show = self.show
        pose = show.composer.pose_at(float(self.times[k]))
        img = render_pose(
            show.rig, pose, self.size, frame=self.view, skins=show.skins, folder=show.folder
        )
        if self.palette is not None:
            img = img.quantize(palette=self.palette, dither=Image.Dither.NONE)
        return img

    def decode(self, data: bytes) -> Image.Image:
        mode = "RGB" if self.palette is None else "P"
        img = Image.frombytes(mode, self.size, data)
        if self.palette is not None:
            img.putpalette(self.palette.getpalette() or [])
        return img


_job: _Job | None = None  # the export a forked worker renders frames of
MIN_POOLED_FRAMES = 48  # fewer frames than this render faster than workers start


def _workers(frames: int) -> int:
    import threading

    cores = len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else os.cpu_count()
    if (
        frames < MIN_POOLED_FRAMES
        or "fork" not in _mp().get_all_start_methods()
        or threading.active_count() > 1
        or "PySide6" in sys.modules
    ):
        return 1
    return max(1, min(4, cores or 1))


def _mp():
    import multiprocessing  # only long exports use workers

    return multiprocessing


def _start_pool(job: _Job, workers: int):
    global _job
    _job = job
    try:
        return (
            _mp()
            .get_context("fork")
            .Pool(workers, initializer=_quiet_worker, initargs=(os.getpid(),))
        )
    finally:
        _job = None  # the workers have their copy


def _quiet_worker(parent: int) -> None:
    """A worker leaves Ctrl-C and termination to the exporting process, which stops it, and
    dies with it: a worker outliving a killed export would hold the locks it inherited (the
    output's folder) and keep the next export from cleaning up after the dead one."""
    import ctypes  # Linux's prctl, for the few workers a long export starts
    import signal

    signal.signal(signal.SIGINT, signal.SIG_IGN)
    signal.signal(signal.SIGTERM, signal.SIG_DFL)
    with contextlib.suppress(OSError, AttributeError):
        ctypes.CDLL(None, use_errno=True).prctl(PR_SET_PDEATHSIG, signal.SIGKILL)
    if os.getppid() != parent:  # the exporter died before the line above
        os._exit(1)


PR_SET_PDEATHSIG = 1  # prctl(2): the signal a process gets when its parent dies


def _render_in_worker(k: int) -> bytes:
    assert _job is not None
    return _job.image(k).tobytes()


def export_gif(
    show: Show,
    path: str | os.PathLike[str],
    fps: float = 25.0,
    size: tuple[int, int] = (640, 360),
    progress: Progress | None = None,
) -> int:
    count = frame_count(show, fps)
    check_frames(show, fps, count)
    kept, durations = gif_timing(count, fps)
    keep = set(kept)
    palette = gif_palette(show, fps, size)
    with (
        frames(show, fps, size, progress, palette, keep.__contains__) as made,
        atomic_output(path, ".gif", writer="a gif export") as tmp,
    ):
        chosen = iter(made)
        first = next(chosen)
        first.save(  # the frames are made as Pillow writes them, not held all at once
            tmp,
            format="GIF",
            save_all=True,
            append_images=chosen,
            duration=durations,
            loop=0,
            optimize=False,
        )
    return count


def gif_palette(show: Show, fps: float, size: tuple[int, int], samples: int = 9) -> Image.Image:
    """One palette for every frame, from frames spread over the show: each frame is then mapped
    onto it (no dithering: the drawing is flat colours and their edges), which is far faster
    than a palette per frame and keeps colours from flickering between frames."""
    from penpuppet.render import render_pose  # Pillow's drawing, only for picture exports

    times = frame_times(show, fps)
    view = view_frame(show, times)
    picks = np.unique(np.linspace(0, len(times) - 1, min(samples, len(times))).round())
    sheet = Image.new("RGB", (size[0], size[1] * len(picks)), (255, 255, 255))
    composer = show.composer
    for row, k in enumerate(picks):
        pose = composer.pose_at(float(times[int(k)]))
        img = render_pose(show.rig, pose, size, frame=view, skins=show.skins, folder=show.folder)
        sheet.paste(img, (0, row * size[1]))
    return sheet.quantize(colors=256, method=Image.Quantize.MEDIANCUT)


MAX_FRAMES = 200_000  # a picture export's frames at most: over two hours at 25 fps
MAX_ROWS = 2_000_000  # a CSV export's rows at most: eleven hours at 50 fps


def check_frames(show: Show, fps: float, count: int, limit: int = MAX_FRAMES) -> None:
    """Refuses, before any work, an export of more frames (or rows) than ``limit``."""
    if count > limit:
        raise FileProblem(
            show.name,
            None,
            f"a {show.duration:.0f} s show at {fps:g} fps is {count} frames: an export makes "
            f"at most {limit} (lower --fps)",
        )


GIF_MIN_CS = 2  # browsers show a frame of 0 or 1 centisecond for 10: never write one


def gif_timing(count: int, fps: float) -> tuple[list[int], list[int]]:
    """Which of ``count`` frames at ``fps`` a GIF keeps, and each one's duration in ms.

    A GIF times frames in whole centiseconds. Rounding every frame's 1/fps on its own drifts
    (30 fps: 3 cs a frame, a 4 s show in 3.63 s); instead each frame starts at its own time on
    the show's clock rounded to a centisecond, so the whole lasts ``count / fps`` to within
    one. A frame that would start under 2 cs after the one kept before it (above 50 fps) is
    left out, that one lasting until the next, so the GIF plays at the show's speed in every
    browser (they show a 0 or 1 cs frame for 10 cs)."""
    kept: list[int] = []
    starts: list[int] = []
    for k in range(count):
        start = round(100 * k / fps)  # centiseconds on the show's clock
        if not kept or start - starts[-1] >= GIF_MIN_CS:
            kept.append(k)
            starts.append(start)
    end = max(round(100 * count / fps), starts[-1] + GIF_MIN_CS) if kept else 0
    durations = [10 * (b - a) for a, b in zip(starts, [*starts[1:], end], strict=True)]
    return kept, durations


FRAME_MARK = "penpuppet-frame"  # a PNG text chunk: the frames an export wrote (and may remove)


def _our_frame(path: Path) -> bool:
    """Whether ``path`` is a frame a PNG export wrote (its name and its text chunk say so)."""
    from PIL import Image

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
) -> int:
    """Frames ``frame_NNNNN.png`` into ``folder`` (made if missing), the set whole or not at
    all: every frame is rendered and synced into a fresh temporary folder inside ``folder``
    first, and only then moved into place, under an exclusive flock on ``folder`` (two exports
    at once: the last one's set wins, whole). Frames that an earlier export wrote there beyond
    this one's count are then removed, so the folder holds a fresh set; any other file is left
    alone. On any failure (a full disk, an I/O error, a kill while rendering) the old frames
    stay as they were; the temporary folder of a killed export is removed by the next."""
    from PIL import PngImagePlugin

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
    with frames(show, fps, size, progress) as rendered:  # its workers before any lock
        return _write_pngs(rendered, out, made, info)


def _write_pngs(rendered: Frames, out: Path, made: bool, info) -> int:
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


def ffmpeg_path() -> str:
    found = shutil.which("ffmpeg")
    if found:
        return found
    try:
        import imageio_ffmpeg
    except ImportError:
        raise RuntimeError(
            "MP4 export needs ffmpeg: install penpuppet's video extra "
            "(pip install 'penpuppet[video]') or Debian's ffmpeg package"
        ) from None
    return imageio_ffmpeg.get_ffmpeg_exe()


def export_mp4(
    show: Show,
    path: str | os.PathLike[str],
    fps: float = 25.0,
    size: tuple[int, int] = (640, 360),
    progress: Progress | None = None,
) -> int:
    width, height = size[0] // 2 * 2, size[1] // 2 * 2  # H.264 wants even sizes
    check_frames(show, fps, frame_count(show, fps))
    count = 0
    with (
        frames(show, fps, (width, height), progress) as rendered,  # its workers before any lock
        atomic_output(path, ".mp4", writer="an mp4 export") as tmp,
    ):
        cmd = [
            ffmpeg_path(),
            "-y",
            "-loglevel",
            "error",
            "-f",
            "rawvideo",
            "-pix_fmt",
            "rgb24",
            "-s",
            f"{width}x{height}",
            "-r",
            f"{fps:g}",
            "-i",
            "-",
            "-an",
            "-c:v",
            "libx264",
            "-pix_fmt",
            "yuv420p",
            "-preset",
            "veryfast",
            "-f",
            "mp4",
            str(tmp),
        ]
        proc = subprocess.Popen(cmd, stdin=subprocess.PIPE, stderr=subprocess.PIPE)
        try:
            assert proc.stdin is not None
            for img in rendered:
                proc.stdin.write(img.tobytes())
                count += 1
            proc.stdin.close()
            err = proc.stderr.read().decode(errors="replace") if proc.stderr else ""
            if proc.wait() != 0:
                raise FileProblem(
                    path, None, f"ffmpeg failed: {ffmpeg_reason(err) or proc.returncode}"
                )
        except BrokenPipeError:
            err = proc.stderr.read().decode(errors="replace") if proc.stderr else ""
            proc.wait()
            why = ffmpeg_reason(err) or "it stopped"
            raise FileProblem(path, None, f"ffmpeg failed: {why}") from None
        finally:
            if proc.poll() is None:
                proc.kill()
                proc.wait()
    return count


_FFMPEG_SOURCE = re.compile(r"^\[[^\]]* @ 0x[0-9a-f]+\]\s*")  # "[out#0/mp4 @ 0x55d0c1] "
_FFMPEG_NOISE = ("conversion failed!", "exiting normally")  # a summary, never the reason


def ffmpeg_reason(stderr: str) -> str:
    """The last meaningful line of ffmpeg's standard error, without the "[muxer @ 0x...]"
    it starts with ("" if there is none): one line, what a message shows."""
    for line in reversed(stderr.splitlines()):
        text = _FFMPEG_SOURCE.sub("", line.strip()).strip()
        if text and not text.lower().startswith(_FFMPEG_NOISE):
            return text[:300]
    return ""


def progress_bar(label: str) -> Progress | None:
    """A one-line progress bar on stderr, when stderr is a terminal."""
    if not sys.stderr.isatty():
        return None

    def show(done: int, total: int) -> None:
        width = 30
        filled = width * done // total
        sys.stderr.write(f"\r{label} [{'#' * filled}{'.' * (width - filled)}] {done}/{total}")
        if done == total:
            sys.stderr.write("\n")
        sys.stderr.flush()

    return show
