"""The canvas's camera as plain numbers (no Qt here): which rig point is at the canvas's centre
and how many pixels a rig unit takes.

The camera moves only when the user moves it: Fit frames a box (and keeps it framed while the
canvas is resized, until the user pans or zooms), a pan slides the view, a zoom keeps the rig
point under the cursor where it is. Modes, playing and recording never touch it.
"""

from __future__ import annotations

import math
from collections.abc import Iterable

Box = tuple[float, float, float, float]  # xmin, ymin, xmax, ymax in rig units
EMPTY_BOX: Box = (-50.0, -50.0, 50.0, 50.0)  # a new drawing's canvas
MIN_SCALE, MAX_SCALE = 1e-3, 1e4  # pixels per rig unit


def box_around(points: Iterable[tuple[float, float]]) -> Box:
    """The box round ``points`` with a margin (a tenth of its size, at least 10 units); the
    empty canvas's box for no points."""
    pts = [p for p in points if math.isfinite(p[0]) and math.isfinite(p[1])]
    if not pts:
        return EMPTY_BOX
    xs, ys = [p[0] for p in pts], [p[1] for p in pts]
    pad = max(10.0, 0.1 * max(max(xs) - min(xs), max(ys) - min(ys)))
    return (min(xs) - pad, min(ys) - pad, max(xs) + pad, max(ys) + pad)


class View:
    """Rig units to canvas pixels: y up in the rig, down on the screen."""

    def __init__(self, width: int = 1, height: int = 1) -> None:
        self.cx, self.cy, self.scale = 0.0, 0.0, 1.0
        self.width, self.height = max(width, 1), max(height, 1)
        self._framed: Box | None = EMPTY_BOX  # kept framed on resize until the user moves
        self._frame()

    @property
    def transform(self) -> tuple[float, float, float]:
        """The camera: the rig point at the centre, pixels per rig unit."""
        return (self.cx, self.cy, self.scale)

    def fit(self, box: Box) -> None:
        self._framed = box
        self._frame()

    def resize(self, width: int, height: int) -> None:
        self.width, self.height = max(width, 1), max(height, 1)
        if self._framed is not None:
            self._frame()

    def _frame(self) -> None:
        assert self._framed is not None  # (called only then)
        x0, y0, x1, y1 = self._framed
        k = min(self.width / max(x1 - x0, 1e-6), self.height / max(y1 - y0, 1e-6))
        self.cx, self.cy = (x0 + x1) / 2, (y0 + y1) / 2
        self.scale = min(MAX_SCALE, max(MIN_SCALE, k))

    def pan(self, dx: float, dy: float) -> None:
        """Slides the picture by ``dx``, ``dy`` pixels (right and down)."""
        self._framed = None
        self.cx -= dx / self.scale
        self.cy += dy / self.scale

    def zoom_at(self, sx: float, sy: float, factor: float) -> None:
        """Zooms by ``factor`` about the pixel ``sx``, ``sy``: the rig point there stays."""
        x, y = self.to_rig(sx, sy)
        self._framed = None
        self.scale = min(MAX_SCALE, max(MIN_SCALE, self.scale * factor))
        self.cx = x - (sx - self.width / 2) / self.scale
        self.cy = y + (sy - self.height / 2) / self.scale

    def to_screen(self, x: float, y: float) -> tuple[float, float]:
        k = self.scale
        return (self.width / 2 + (x - self.cx) * k, self.height / 2 - (y - self.cy) * k)

    def to_rig(self, sx: float, sy: float) -> tuple[float, float]:
        k = self.scale
        return (self.cx + (sx - self.width / 2) / k, self.cy - (sy - self.height / 2) / k)
