"""The frames of an export: their times, the poses and pictures at them (rendered on every core
for long exports), the limits on their count, and a progress bar.

Frames are sampled at ``k / fps`` for k = 0 .. floor(duration * fps), from the composed show, so
every export of a show is the same.
"""

from __future__ import annotations

import contextlib
import math
import os
import sys
import threading
from collections.abc import Callable, Iterator
from types import ModuleType
from typing import TYPE_CHECKING

import numpy as np
from PIL import Image

from penpuppet.fileio import (
    FileProblem,
)
from penpuppet.rig.kinematics import forward
from penpuppet.rig.pose import Pose
from penpuppet.show.model import Show

if TYPE_CHECKING:  # the annotations only: multiprocessing loads when an export forks
    from multiprocessing.pool import Pool

Progress = Callable[[int, int], None]
View = tuple[float, float, float, float]  # xmin, ymin, xmax, ymax in rig units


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


def view_frame(show: Show, times: np.ndarray) -> View:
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
    def __init__(
        self,
        show: Show,
        fps: float,
        size: tuple[int, int],
        progress: Progress | None,
        palette: Image.Image | None,
        keep: Callable[[int], bool] | None,
    ) -> None:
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

    def __init__(
        self,
        show: Show,
        times: np.ndarray,
        view: View,
        size: tuple[int, int],
        palette: Image.Image | None,
    ) -> None:
        self.show, self.times, self.view, self.size, self.palette = show, times, view, size, palette

    def image(self, k: int) -> Image.Image:
        from penpuppet.render import render_pose  # Pillow's drawing: only picture exports load it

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
    cores = len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else os.cpu_count()
    if (
        frames < MIN_POOLED_FRAMES
        or "fork" not in _mp().get_all_start_methods()
        or threading.active_count() > 1
        or "PySide6" in sys.modules
    ):
        return 1
    return max(1, min(4, cores or 1))


def _mp() -> ModuleType:
    import multiprocessing  # only long exports use workers

    return multiprocessing


def _start_pool(job: _Job, workers: int) -> Pool:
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
