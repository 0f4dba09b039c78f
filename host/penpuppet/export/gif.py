"""Animated GIF: one palette for the whole show, exact timing at any frame rate, written a frame
at a time."""

from __future__ import annotations

import os
from typing import BinaryIO

import numpy as np
from PIL import Image

from penpuppet.export.framing import (
    Frames,
    Progress,
    check_frames,
    frame_count,
    frames,
)
from penpuppet.fileio import (
    atomic_output,
)
from penpuppet.show.files import skin_file
from penpuppet.show.model import Show

Box = tuple[int, int, int, int]  # left, top, right, bottom in pixels


def export_gif(
    show: Show,
    path: str | os.PathLike[str],
    fps: float = 25.0,
    size: tuple[int, int] = (640, 360),
    progress: Progress | None = None,
    skeleton: bool = True,
) -> int:
    count = frame_count(show, fps)
    check_frames(show, fps, count)
    kept, durations = gif_timing(count, fps)
    keep = set(kept)
    palette = gif_palette(show)
    made = frames(show, fps, size, progress, palette, keep.__contains__, skeleton=skeleton)
    with atomic_output(path, ".gif", writer="a gif export") as tmp, open(tmp, "wb") as out:
        _write_gif(out, made, durations, palette)
    return count


def gif_palette(show: Show) -> Image.Image:
    """One palette for every frame. A frame is drawn in known colours (the renderer's
    ``FRAME_COLOURS``) and each of its pixels is a blend of them, mostly of two (an edge), so
    the palette is each pair's blends in even steps, the finest from paper to ink (the most
    common edge): every pixel maps to within a few levels of its colour, with no frame drawn
    to find them. A show with skins gives most of it to the skins' own colours (a median cut
    of their images). Each frame is then mapped onto it (no dithering), far faster than a
    palette per frame, and no colour flickers from frame to frame."""
    from penpuppet.render import FRAME_COLOURS, INK, PAPER, load_skin_image  # Pillow drawing

    skins = []
    for skin in show.skins:
        found = skin_file(show.folder, skin.image)
        image = load_skin_image(str(found))[0] if found is not None else None
        if image is not None:
            skins.append(image)
    fine, coarse = (32, 8) if skins else (64, 24)
    distinct = list(dict.fromkeys(FRAME_COLOURS))
    colours: dict[tuple[int, ...], None] = {}
    for i, a in enumerate(distinct):
        for b in distinct[i + 1 :]:
            steps = fine if {a, b} == {PAPER, INK} else coarse
            for t in np.linspace(0.0, 1.0, steps):
                blend = np.round(np.array(a) + (np.array(b) - np.array(a)) * t)
                colours[tuple(int(v) for v in blend)] = None
    if skins:
        colours.update(dict.fromkeys(_skin_colours(skins, 256 - len(colours))))
    palette = Image.new("P", (1, 1))
    palette.putpalette([v for colour in colours for v in colour])
    return palette


def _skin_colours(images: list[Image.Image], count: int) -> list[tuple[int, int, int]]:
    """``count`` colours for the skins: a median cut of their images on paper."""
    side = 96
    sheet = Image.new("RGB", (side * len(images), side), (255, 255, 255))
    for i, image in enumerate(images):
        small = image.copy()
        small.thumbnail((side, side))
        sheet.paste(small, (i * side, 0), small)
    cut = sheet.quantize(colors=count, method=Image.Quantize.MEDIANCUT)
    flat = (cut.getpalette() or [])[: 3 * count]
    return [(flat[i], flat[i + 1], flat[i + 2]) for i in range(0, len(flat) - 2, 3)]


GIF_MIN_CS = 2  # browsers show a frame of 0 or 1 centisecond for 10: never write one
GIF_MAX_CS = 65535  # the longest a GIF frame can last (its delay is 16 bits)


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


def _write_gif(out: BinaryIO, made: Frames, durations: list[int], palette: Image.Image) -> None:
    """The frames into ``out`` as they come, one held at a time: each is written as the part
    of it that differs from the frame before (a GIF frame is drawn over the last one), and a
    frame the same as the one before lengthens that one instead."""
    from PIL import GifImagePlugin  # Pillow's GIF encoder: its header and frame writers

    width, height = made.size
    colours = palette.getpalette() or []
    previous: np.ndarray | None = None
    held: tuple[np.ndarray, Box, int] | None = None  # indices, the part to write, ms
    for data, duration in zip(made.raw(), durations, strict=True):
        now = np.frombuffer(data, np.uint8).reshape(height, width)
        if previous is None:
            first = Image.frombytes("P", (width, height), data)
            first.putpalette(colours)
            header, _ = GifImagePlugin.getheader(first, None, {"loop": 0, "duration": duration})
            out.write(b"".join(header))
            held = (now, (0, 0, width, height), duration)
        else:
            assert held is not None
            box = _changed(previous, now)
            if box is None:
                held = (held[0], held[1], held[2] + duration)
                continue
            _write_frame(out, *held)
            held = (now, box, duration)
        previous = now
    if held is not None:
        _write_frame(out, *held)
    out.write(b";")  # the GIF's trailer


def _changed(before: np.ndarray, now: np.ndarray) -> Box | None:
    """The smallest box holding every pixel that differs, None if none does."""
    differs = before != now
    rows = np.flatnonzero(differs.any(axis=1))
    if not rows.size:
        return None
    cols = np.flatnonzero(differs.any(axis=0))
    return (int(cols[0]), int(rows[0]), int(cols[-1]) + 1, int(rows[-1]) + 1)


def _write_frame(out: BinaryIO, indices: np.ndarray, box: Box, ms: int) -> None:
    """The part ``box`` of a frame, lasting ``ms``; past a GIF frame's longest, the rest as
    repeats of its first pixel (which change nothing)."""
    from PIL import GifImagePlugin  # Pillow's GIF encoder

    left, top, right, bottom = box
    part = np.ascontiguousarray(indices[top:bottom, left:right])
    cs = ms // 10
    while True:
        now = min(cs, GIF_MAX_CS)
        image = Image.frombytes("P", (part.shape[1], part.shape[0]), part.tobytes())
        out.write(b"".join(GifImagePlugin.getdata(image, (left, top), duration=10 * now)))
        cs -= now
        if cs <= 0:
            return
        part = part[:1, :1].copy()
