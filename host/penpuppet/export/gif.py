"""Animated GIF: one palette for the whole show, exact timing at any frame rate."""

from __future__ import annotations

import os

import numpy as np
from PIL import Image

from penpuppet.export.framing import (
    Progress,
    check_frames,
    frame_count,
    frame_times,
    frames,
    view_frame,
)
from penpuppet.fileio import (
    atomic_output,
)
from penpuppet.show.model import Show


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
