"""Pictures of a posed character, drawn in one antialiased pass.

Each shape (a bone, a joint, a marker) covers a pixel by its share, from the distance of the
pixel's centre to the shape's edge, and is laid over what is under it by that share (in C:
``raster.c``): smooth edges with no larger picture to draw and average down. A Painter keeps
its picture from frame to frame and clears only what the last frame drew on, so a frame of an
export costs its shapes and little else.
"""

from __future__ import annotations

import functools
import io
import math
import os
from collections.abc import Callable, Iterable, Mapping

import numpy as np
from PIL import Image

from penpuppet.fileio import write_atomic
from penpuppet.render import _raster
from penpuppet.render.skins import SkinPlacement, draw_skin, place_skin
from penpuppet.rig.kinematics import forward
from penpuppet.rig.model import Rig
from penpuppet.rig.pose import Pose
from penpuppet.show.model import Skin

Colour = tuple[int, int, int]
PAPER: Colour = (255, 255, 255)
INK: Colour = (40, 44, 52)
JOINT_FILL: Colour = (255, 255, 255)
ROOT_FILL: Colour = (40, 110, 230)  # the paper draws the root blue
EFFECTOR_FILL: Colour = (250, 160, 40)
PIN: Colour = (120, 120, 130)
TARGET: Colour = (220, 40, 60)
FRAME_COLOURS = (PAPER, INK, JOINT_FILL, ROOT_FILL, EFFECTOR_FILL)
"""The colours of an export's frame, besides its skins' (no pins or targets there): every pixel
of one is a blend of them, mostly of two."""

View = tuple[float, float, float, float]  # xmin, ymin, xmax, ymax in rig units
Box = tuple[int, int, int, int]  # left, top, right, bottom in pixels, the right and bottom out
ToPixels = Callable[[float, float], tuple[float, float]]  # rig units -> picture pixels


def render_pose(
    rig: Rig,
    pose: Pose,
    size: tuple[int, int] = (640, 640),
    *,
    targets: Mapping[str, tuple[float, float]] | None = None,
    pinned: Iterable[str] = (),
    frame: View | None = None,
    skins: Iterable[Skin] = (),
    folder: str | None = None,
    skeleton: bool = True,
) -> Image.Image:
    """The character as an RGB image. ``frame`` (xmin, ymin, xmax, ymax in rig units) fixes the
    view, as an animation needs; by default it fits the pose and its targets. ``skins`` are
    drawn under the bones, their images read from ``folder`` (as the app draws them);
    ``skeleton`` False leaves the bones and joints out (the skins alone)."""
    painter = Painter(rig, size, skins, folder, skeleton)
    painter.draw(pose, frame, targets, pinned)
    return Image.fromarray(painter.rgb())  # a copy (Pillow keeps RGB its own way)


class Painter:
    """Pictures of one rig at one size, drawn again and again onto one canvas.

    ``planes`` holds the picture: red, green and blue planes of floats from 0 to 255 (a plane a
    colour, so that each step runs along whole rows); ``rgb()`` gives it as bytes. ``drawn`` is
    the box this picture drew on (all else is paper), ``changed`` the box outside which it is
    the same as the picture before."""

    def __init__(
        self,
        rig: Rig,
        size: tuple[int, int],
        skins: Iterable[Skin] = (),
        folder: str | None = None,
        skeleton: bool = True,  # False: the skins alone, no bones or joints
    ) -> None:
        self.skeleton = skeleton
        self.rig, self.folder = rig, folder
        self.skins = sorted(skins, key=lambda s: s.order)
        self.width, self.height = size
        self.planes = np.full((3, self.height, self.width), 255.0, np.float32)
        self.drawn: Box | None = None
        self.changed: Box | None = None
        self._bytes = np.full((self.height, self.width, 3), 255, np.uint8)
        self._stale: Box | None = None  # where ``_bytes`` is behind ``planes``
        self._bones = [(p, j) for j, p in enumerate(rig.parent) if p >= 0 and skeleton]
        self._fills = [
            ROOT_FILL
            if j == rig.root_index
            else EFFECTOR_FILL
            if rig.is_effector(name)
            else JOINT_FILL
            for j, name in enumerate(rig.joint_names)
        ]

    def draw(
        self,
        pose: Pose,
        view: View | None = None,
        targets: Mapping[str, tuple[float, float]] | None = None,
        pinned: Iterable[str] = (),
    ) -> None:
        """Draws ``pose``. ``view`` (xmin, ymin, xmax, ymax in rig units) fixes what the
        picture shows, as an animation needs; by default it fits the pose and ``targets``."""
        rig = self.rig
        xy = forward(rig, pose)
        goals = dict(targets or {})
        if view is None:
            xs = [*xy[:, 0].tolist(), *(t[0] for t in goals.values())]
            ys = [*xy[:, 1].tolist(), *(t[1] for t in goals.values())]
            view = (min(xs), min(ys), max(xs), max(ys))
        x0, y0, x1, y1 = view
        scale = 0.85 * min(self.width / max(x1 - x0, 1e-9), self.height / max(y1 - y0, 1e-9))
        cx, cy = (x0 + x1) / 2, (y0 + y1) / 2
        ox, oy = self.width / 2 - cx * scale, self.height / 2 + cy * scale

        def px(x: float, y: float) -> tuple[float, float]:
            return (ox + x * scale, oy - y * scale)  # y up in the rig

        thick = max(0.5, rig.mean_link_length * scale * 0.12)
        radius, ring = thick * 0.9, max(0.25, thick / 4)
        last = self.drawn
        if last is not None:
            left, top, right, bottom = last
            self.planes[:, top:bottom, left:right] = 255.0
        placed = [found for s in self.skins if (found := place_skin(rig, xy, s, self.folder))]
        boxes = [self._skins(placed, px, scale) if placed else None]
        pts = np.column_stack((ox + xy[:, 0] * scale, oy - xy[:, 1] * scale)).tolist()
        planes = self.planes
        for p, j in self._bones:
            (a, b), (c, d) = pts[p], pts[j]
            boxes.append(_raster.capsule(planes, a, b, c, d, thick / 2, INK))
        for (x, y), fill in zip(pts if self.skeleton else (), self._fills, strict=False):
            boxes.append(_raster.disc(planes, x, y, radius, ring, INK, fill))
        if pinned:
            wanted = set(pinned)
            for (x, y), name in zip(pts, rig.joint_names, strict=True):
                if name in wanted:
                    boxes.append(_raster.square(planes, x, y, radius * 1.6, ring, PIN))
        for gx, gy in goals.values():
            x, y = px(gx, gy)
            r, half = radius * 1.8, max(0.25, thick / 3) / 2
            boxes.append(_raster.capsule(planes, x - r, y - r, x + r, y + r, half, TARGET))
            boxes.append(_raster.capsule(planes, x - r, y + r, x + r, y - r, half, TARGET))
        self.drawn = functools.reduce(union, boxes)
        self.changed = union(last, self.drawn)
        self._stale = union(self._stale, self.changed)

    def rgb(self) -> np.ndarray:
        """The picture as rows of RGB bytes: the painter's own array, good until it draws the
        next picture."""
        if self._stale is not None:
            left, top, right, bottom = self._stale
            for c in range(3):  # rounded, not cut
                np.add(
                    self.planes[c, top:bottom, left:right],
                    0.5,
                    out=self._bytes[top:bottom, left:right, c],
                    casting="unsafe",
                )
            self._stale = None
        return self._bytes

    def _skins(self, placed: list[SkinPlacement], px: ToPixels, scale: float) -> Box | None:
        """The skins, under everything else, drawn by Pillow onto the part of the picture they
        can reach (the box returned)."""
        spans = []
        for cx, cy, w, h, _, _ in placed:
            x, y = px(cx, cy)
            r = math.hypot(w * scale, h * scale) / 2 + 2
            spans.append((x - r, y - r, x + r, y + r))
        edges = [min(s[0] for s in spans), min(s[1] for s in spans)]
        edges += [max(s[2] for s in spans), max(s[3] for s in spans)]
        if not all(math.isfinite(v) for v in edges):
            return None
        left, top = max(0, math.floor(edges[0])), max(0, math.floor(edges[1]))
        right = min(self.width, max(left, math.ceil(edges[2])))
        bottom = min(self.height, max(top, math.ceil(edges[3])))
        if left >= right or top >= bottom:
            return None
        region = Image.new("RGB", (right - left, bottom - top), PAPER)  # nothing under skins

        def here(x: float, y: float) -> tuple[float, float]:
            u, v = px(x, y)
            return (u - left, v - top)

        for placement in placed:
            draw_skin(region, placement, here, scale)
        self.planes[:, top:bottom, left:right] = np.asarray(region).transpose(2, 0, 1)
        return (left, top, right, bottom)


def union(a: Box | None, b: Box | None) -> Box | None:
    """The smallest box holding both (None: no box)."""
    if a is None:
        return b
    if b is None:
        return a
    return (min(a[0], b[0]), min(a[1], b[1]), max(a[2], b[2]), max(a[3], b[3]))


def save_png(img: Image.Image, path: str | os.PathLike[str]) -> None:
    """Write a PNG atomically (``fileio.write_atomic``)."""
    buf = io.BytesIO()
    img.save(buf, format="PNG", optimize=True)
    write_atomic(path, buf.getvalue())
