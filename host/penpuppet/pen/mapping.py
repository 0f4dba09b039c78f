"""From the tablet's surface to the control panel.

The default: the whole tablet, its aspect kept (the panel takes the largest centred part of the
surface with the panel's shape, so a circle drawn on the tablet is a circle on the panel), and the
pen drives the panel whenever it is in range, hovering included; lifting it out of range holds the
character. ``hover="tip"`` drives only while the tip is down. ``area`` picks a region of the
tablet, ``[x0, y0, x1, y1]`` in [0, 1] (for example a corner for a small hand movement).
"""

from __future__ import annotations

from dataclasses import dataclass

HOVER_MODES = ("follow", "tip")


@dataclass(frozen=True)
class PanelMapping:
    area: tuple[float, float, float, float] = (0.0, 0.0, 1.0, 1.0)
    keep_aspect: bool = True
    hover: str = "follow"
    tablet_aspect: float = 16 / 10  # width / height of the surface (from the descriptor)
    panel_aspect: float = 1.0  # columns / rows of the panel

    def __post_init__(self) -> None:
        x0, y0, x1, y1 = self.area
        if not (0 <= x0 < x1 <= 1 and 0 <= y0 < y1 <= 1):
            raise ValueError(f"a tablet area runs [x0, y0, x1, y1] within 0..1, got {self.area}")
        if self.hover not in HOVER_MODES:
            raise ValueError(f"hover is one of {', '.join(HOVER_MODES)}, got {self.hover!r}")

    def drives(self, in_range: bool, tip: bool) -> bool:
        return tip if self.hover == "tip" else (in_range or tip)

    def __call__(self, x: float, y: float) -> tuple[float, float]:
        x0, y0, x1, y1 = self.area
        if self.keep_aspect:
            region = (x1 - x0) * self.tablet_aspect / (y1 - y0)  # the region's own shape
            if region > self.panel_aspect:  # too wide: use a centred part of its width
                w = (x1 - x0) * self.panel_aspect / region
                x0, x1 = (x0 + x1 - w) / 2, (x0 + x1 + w) / 2
            else:
                h = (y1 - y0) * region / self.panel_aspect
                y0, y1 = (y0 + y1 - h) / 2, (y0 + y1 + h) / 2
        u = (x - x0) / (x1 - x0)
        v = (y - y0) / (y1 - y0)
        return min(1.0, max(0.0, u)), min(1.0, max(0.0, v))
