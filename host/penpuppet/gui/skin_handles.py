"""Where a skin is on the canvas, and what dragging its handles does to it, in rig units (no Qt
here): the centre square moves the image, the corners scale it, the knob past its top edge
turns it. The canvas converts to pixels and makes each drag one edit."""

from __future__ import annotations

import math
from dataclasses import dataclass

from penpuppet.show.model import Skin

Point = tuple[float, float]
KNOB_PX = 26.0  # the turning knob: this far past the image's top edge, in pixels


@dataclass(frozen=True)
class SkinBox:
    """A placed skin: its centre, corners (rig units, round the image), the turning knob,
    the bone's direction and the image's (radians, anticlockwise, rig y up)."""

    centre: Point
    corners: tuple[Point, Point, Point, Point]
    knob: Point
    bone: float
    turn: float


def skin_box(
    pos: dict[str, Point], skin: Skin, size: tuple[int, int], px_per_unit: float
) -> SkinBox | None:
    """The box of ``skin`` (an image of ``size`` pixels) on the bones at ``pos``; None when
    its bone is not drawn."""
    a, b = skin.link
    if a not in pos or b not in pos:
        return None
    (ax, ay), (bx, by) = pos[a], pos[b]
    bone = math.atan2(by - ay, bx - ax)
    ox, oy = skin.offset
    c, s = math.cos(bone), math.sin(bone)
    centre = (ax + ox * c - oy * s, ay + ox * s + oy * c)
    turn = bone + math.radians(skin.rotation)
    u = (math.cos(turn), math.sin(turn))  # the image's x
    v = (-math.sin(turn), math.cos(turn))  # the image's up
    hw, hh = size[0] * skin.scale / 2, size[1] * skin.scale / 2
    corners = tuple(
        (centre[0] + i * hw * u[0] + j * hh * v[0], centre[1] + i * hw * u[1] + j * hh * v[1])
        for i, j in ((-1, 1), (1, 1), (1, -1), (-1, -1))
    )
    reach = hh + KNOB_PX / max(px_per_unit, 1e-9)
    knob = (centre[0] + reach * v[0], centre[1] + reach * v[1])
    return SkinBox(centre, corners, knob, bone, turn)  # type: ignore[arg-type]


def moved(skin: Skin, box: SkinBox, start: Point, now: Point) -> dict[str, object]:
    """The change a drag of the centre from ``start`` to ``now`` makes: the offset, in the
    bone's frame."""
    dx, dy = now[0] - start[0], now[1] - start[1]
    c, s = math.cos(box.bone), math.sin(box.bone)
    ox, oy = skin.offset
    return {"offset": (ox + dx * c + dy * s, oy - dx * s + dy * c)}


def turned(skin: Skin, box: SkinBox, start: Point, now: Point) -> dict[str, object]:
    """The change a drag of the knob makes: the rotation, by the angle swept about the centre
    (kept within -180 to 180 degrees)."""
    cx, cy = box.centre
    swept = math.atan2(now[1] - cy, now[0] - cx) - math.atan2(start[1] - cy, start[0] - cx)
    degrees = skin.rotation + math.degrees(swept)
    return {"rotation": (degrees + 180.0) % 360.0 - 180.0}


def scaled(skin: Skin, box: SkinBox, start: Point, now: Point) -> dict[str, object]:
    """The change a drag of a corner makes: the scale, by how much nearer or further from the
    centre the pointer is."""
    cx, cy = box.centre
    was = math.hypot(start[0] - cx, start[1] - cy)
    factor = math.hypot(now[0] - cx, now[1] - cy) / max(was, 1e-9)
    return {"scale": max(1e-6, skin.scale * max(factor, 1e-3))}


DRAGS = {"move": moved, "turn": turned, "scale": scaled}
