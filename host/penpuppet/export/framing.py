"""The frames of an export: their times, the poses and pictures at them, the limits on their
count, and a progress bar.

Frames are sampled at ``k / fps`` for k = 0 .. floor(duration * fps), from the composed show, so
every export of a show is the same.
"""

from __future__ import annotations

import math
import sys
from collections.abc import Callable, Iterator
from typing import TYPE_CHECKING

import numpy as np
from PIL import Image

from penpuppet.fileio import (
    FileProblem,
)
from penpuppet.rig.kinematics import forward
from penpuppet.rig.pose import Pose
from penpuppet.show.model import Show

if TYPE_CHECKING:  # the annotation only: the renderer loads when pictures are made
    from penpuppet.render import Painter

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
    *,
    yuv: bool = False,
    skeleton: bool = True,
) -> Frames:
    """The show's frames in order, made as they are taken (mapped onto ``palette`` if given;
    only those ``keep`` takes; with ``yuv``, for an H.264 encoder: planar YUV 4:2:0 bytes from
    ``raw`` only; with ``skeleton`` False, the skins alone)."""
    mode = "YUV420" if yuv else "RGB" if palette is None else "P"
    return Frames(show, fps, size, progress, palette, keep, mode, skeleton)


Box = tuple[int, int, int, int]  # left, top, right, bottom in pixels


class Frames:
    """An export's frames, drawn one after another on one picture kept from frame to frame.
    Only what a frame drew on, or the one before it did, is turned into the frame's form
    (palette indices, YUV): the rest stays as it was. (Workers on other cores would cost more
    than they save: a frame draws in a fraction of a millisecond, and handing its pixels back
    from another process costs more than that.)"""

    def __init__(
        self,
        show: Show,
        fps: float,
        size: tuple[int, int],
        progress: Progress | None,
        palette: Image.Image | None,
        keep: Callable[[int], bool] | None,
        mode: str = "RGB",
        skeleton: bool = True,
    ) -> None:
        self.show, self.size, self.progress, self.palette = show, size, progress, palette
        self.skeleton = skeleton
        self.mode = mode
        if mode == "YUV420" and (size[0] % 2 or size[1] % 2):
            raise ValueError(f"YUV 4:2:0 frames need an even size, not {size[0]}x{size[1]}")
        self.times = frame_times(show, fps)
        self.total = len(self.times)
        self.wanted = [k for k in range(self.total) if keep is None or keep(k)]
        self.view = view_frame(show, self.times)
        self._painter: Painter | None = None
        self._indices: np.ndarray | None = None  # the last frame's, on the palette
        self._paper = 0  # paper's index in the palette
        self._mapped: Box | None = None  # what the last frame's indices hold besides paper
        self._planes: tuple[np.ndarray, np.ndarray, np.ndarray] | None = None  # Y, U, V
        self._running: Iterator[Image.Image] | None = None

    def raw(self) -> Iterator[bytes]:
        """The frames' pixels, in order: rows of RGB bytes, of palette indices (mode P), or
        the Y, U and V planes (mode YUV420)."""
        for k in self.wanted:
            data = self.frame(k)
            if self.progress:
                self.progress(k + 1, self.total)
            yield data
        if self.progress and self.wanted and self.wanted[-1] + 1 < self.total:
            self.progress(self.total, self.total)

    def __iter__(self) -> Iterator[Image.Image]:
        return map(self.decode, self.raw())

    def __next__(self) -> Image.Image:
        if self._running is None:
            self._running = self.__iter__()
        return next(self._running)

    def frame(self, k: int) -> bytes:
        """Frame ``k``'s pixels in the frames' mode."""
        painter = self._painter
        if painter is None:
            from penpuppet.render import Painter  # Pillow and the C shapes: picture exports

            show = self.show
            painter = self._painter = Painter(
                show.rig, self.size, show.skins, show.folder, self.skeleton
            )
        painter.draw(self.show.composer.pose_at(float(self.times[k])), self.view)
        if self.mode == "YUV420":
            return self._yuv(painter.planes, painter.changed)
        if self.palette is None:
            return painter.rgb().tobytes()
        return self._on_palette(painter.rgb(), painter.drawn, self.palette).tobytes()

    def decode(self, data: bytes) -> Image.Image:
        if self.mode == "YUV420":
            raise ValueError("YUV frames are for an encoder: their bytes, not images")
        img = Image.frombytes(self.mode, self.size, data)
        if self.palette is not None:
            img.putpalette(self.palette.getpalette() or [])
        return img

    def _on_palette(
        self, canvas: np.ndarray, drawn: Box | None, palette: Image.Image
    ) -> np.ndarray:
        """The frame as palette indices: only the part drawn on is mapped (the nearest colour,
        no dithering: the drawing is flat colours and their edges), the rest is paper's."""
        if self._indices is None:
            paper = Image.new("RGB", (1, 1), (255, 255, 255)).quantize(
                palette=palette, dither=Image.Dither.NONE
            )
            self._paper = int(np.asarray(paper)[0, 0])
            self._indices = np.full(canvas.shape[:2], self._paper, np.uint8)
        indices = self._indices
        if self._mapped is not None:
            left, top, right, bottom = self._mapped
            indices[top:bottom, left:right] = self._paper
        if drawn is not None:
            left, top, right, bottom = drawn
            part = Image.fromarray(canvas[top:bottom, left:right])
            mapped = part.quantize(palette=palette, dither=Image.Dither.NONE)
            indices[top:bottom, left:right] = np.asarray(mapped)
        self._mapped = drawn
        return indices

    def _yuv(self, rgb: np.ndarray, changed: Box | None) -> bytes:
        """The frame as H.264 takes it: a Y plane, then U and V at half the width and height
        (each the mean of a 2x2 block), BT.601 in TV range, as ffmpeg converts RGB by default
        (done here, on what changed only, it costs a fraction of ffmpeg's whole-frame pass)."""
        width, height = self.size
        if self._planes is None:  # paper
            self._planes = (
                np.full((height, width), 235, np.uint8),
                np.full((height // 2, width // 2), 128, np.uint8),
                np.full((height // 2, width // 2), 128, np.uint8),
            )
        y_plane, u_plane, v_plane = self._planes
        if changed is not None:
            left, top, right, bottom = changed
            left, top = left & ~1, top & ~1  # whole 2x2 blocks
            right, bottom = min(width, right + 1) & ~1, min(height, bottom + 1) & ~1
            rgb = rgb[:, top:bottom, left:right]
            _mix(rgb, _YUV[0], 16.5, y_plane[top:bottom, left:right])  # + 0.5: rounded
            blocks = rgb[:, :, 0::2] + rgb[:, :, 1::2]
            blocks = (blocks[:, 0::2] + blocks[:, 1::2]) * 0.25
            sub = slice(top // 2, bottom // 2), slice(left // 2, right // 2)
            _mix(blocks, _YUV[1], 128.5, u_plane[sub])
            _mix(blocks, _YUV[2], 128.5, v_plane[sub])
        return b"".join(plane.tobytes() for plane in self._planes)


# BT.601 in TV range (Y from 16 to 235, U and V about 128 +- 112), per unit of 0..255 RGB;
# Python floats, which keep numpy's sums in float32
_YUV = tuple(
    (r / 255, g / 255, b / 255)
    for r, g, b in ((65.481, 128.553, 24.966), (-37.797, -74.203, 112.0), (112.0, -93.786, -18.214))
)


def _mix(rgb: np.ndarray, row: tuple[float, float, float], offset: float, out: np.ndarray) -> None:
    """``out`` = row . rgb + offset, into bytes (cut: the offset carries the rounding)."""
    total = rgb[0] * row[0]
    total += rgb[1] * row[1]
    total += rgb[2] * row[2]
    total += offset
    np.copyto(out, total, casting="unsafe")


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
