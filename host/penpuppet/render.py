"""Pictures of a posed character (Pillow), for the headless demo and exports.

Drawn 4x larger and scaled down, which gives smooth edges without a vector back-end.
"""

from __future__ import annotations

import functools
import math
import os
from collections.abc import Iterable, Mapping

from PIL import Image, ImageDraw

from penpuppet.rig.kinematics import forward
from penpuppet.rig.model import Rig
from penpuppet.rig.pose import Pose
from penpuppet.show.model import Skin

SUPERSAMPLE = 4
INK = (40, 44, 52)
JOINT_FILL = (255, 255, 255)
ROOT_FILL = (40, 110, 230)  # the paper draws the root blue
EFFECTOR_FILL = (250, 160, 40)
PIN = (120, 120, 130)
TARGET = (220, 40, 60)


def render_pose(
    rig: Rig,
    pose: Pose,
    size: tuple[int, int] = (640, 640),
    *,
    targets: Mapping[str, tuple[float, float]] | None = None,
    pinned: Iterable[str] = (),
    frame: tuple[float, float, float, float] | None = None,
    skins: Iterable[Skin] = (),
    folder: str | None = None,
) -> Image.Image:
    """The character as an RGB image. ``frame`` (xmin, ymin, xmax, ymax in rig units) fixes the
    view, as an animation needs; by default it fits the pose and its targets. ``skins`` are
    drawn under the bones, their images read from ``folder`` (as the app draws them)."""
    xy = forward(rig, pose)
    targets = dict(targets or {})
    if frame is None:
        xs = [*xy[:, 0].tolist(), *(t[0] for t in targets.values())]
        ys = [*xy[:, 1].tolist(), *(t[1] for t in targets.values())]
        frame = (min(xs), min(ys), max(xs), max(ys))
    width, height = size
    x0, y0, x1, y1 = frame
    span_x, span_y = max(x1 - x0, 1e-9), max(y1 - y0, 1e-9)
    scale = 0.85 * min(width / span_x, height / span_y) * SUPERSAMPLE
    cx, cy = (x0 + x1) / 2, (y0 + y1) / 2
    W, H = width * SUPERSAMPLE, height * SUPERSAMPLE

    def px(x: float, y: float) -> tuple[float, float]:
        return (W / 2 + (x - cx) * scale, H / 2 - (y - cy) * scale)  # y up in the rig

    img = Image.new("RGB", (W, H), (255, 255, 255))
    for skin in sorted(skins, key=lambda s: s.order):
        _draw_skin(img, rig, xy, skin, folder, px, scale)
    draw = ImageDraw.Draw(img)
    thick = max(2, round(rig.mean_link_length * scale * 0.12))
    radius = thick * 0.9
    pts = [px(float(x), float(y)) for x, y in xy]
    for j, p in enumerate(rig.parent):
        if p >= 0:
            draw.line([pts[p], pts[j]], fill=INK, width=thick)
            for q in (pts[p], pts[j]):  # round caps
                draw.ellipse(_box(q, thick / 2), fill=INK)
    pinned = set(pinned)
    for j, name in enumerate(rig.joint_names):
        if j == rig.root_index:
            fill = ROOT_FILL
        elif rig.is_effector(name):
            fill = EFFECTOR_FILL
        else:
            fill = JOINT_FILL
        draw.ellipse(_box(pts[j], radius), fill=fill, outline=INK, width=max(1, thick // 4))
        if name in pinned:
            r = radius * 1.6
            x, y = pts[j]
            draw.rectangle((x - r, y - r, x + r, y + r), outline=PIN, width=max(1, thick // 4))
    for gx, gy in targets.values():
        x, y = px(gx, gy)
        r = radius * 1.8
        w = max(1, thick // 3)
        draw.line([(x - r, y - r), (x + r, y + r)], fill=TARGET, width=w)
        draw.line([(x - r, y + r), (x + r, y - r)], fill=TARGET, width=w)
    return img.resize((width, height), Image.Resampling.LANCZOS)


def _draw_skin(img: Image.Image, rig: Rig, xy, skin: Skin, folder: str | None, px, scale) -> None:
    """A skin in its bone's frame: its centre at ``offset`` from the parent joint (x along the
    bone), turned with the bone and by ``rotation``, ``scale`` rig units per image pixel."""
    from penpuppet.show.files import skin_file

    a, b = (rig.index.get(n) for n in skin.link)
    path = skin_file(folder, skin.image)
    source = skin_image(str(path)) if path is not None else None
    if a is None or b is None or source is None:
        return
    (ax, ay), (bx, by) = xy[a], xy[b]
    angle = math.atan2(by - ay, bx - ax)
    ox, oy = skin.offset
    cx = ax + ox * math.cos(angle) - oy * math.sin(angle)
    cy = ay + ox * math.sin(angle) + oy * math.cos(angle)
    k = skin.scale * scale  # image pixels -> picture pixels
    w, h = max(1, round(source.width * k)), max(1, round(source.height * k))
    turned = source.resize((w, h), Image.Resampling.BILINEAR).rotate(
        math.degrees(angle) + skin.rotation, Image.Resampling.BILINEAR, expand=True
    )
    x, y = px(cx, cy)
    img.paste(turned, (round(x - turned.width / 2), round(y - turned.height / 2)), turned)


@functools.lru_cache(maxsize=64)
def skin_image(path: str) -> Image.Image | None:
    """A skin's image as RGBA, read once per path; None when missing or unreadable (a show
    plays without it). PNG through Pillow; SVG through Qt's renderer, where PySide6 is."""
    try:
        if path.lower().endswith(".svg"):
            return _svg(path)
        with Image.open(path) as im:
            return im.convert("RGBA")
    except (OSError, ValueError):
        return None


def _svg(path: str) -> Image.Image | None:
    try:
        from PySide6.QtGui import QImage
    except ImportError:
        return None
    image = QImage(path)
    if image.isNull():
        return None
    image = image.convertToFormat(QImage.Format.Format_RGBA8888)
    data = bytes(image.constBits())[: image.sizeInBytes()]
    return Image.frombuffer(
        "RGBA", (image.width(), image.height()), data, "raw", "RGBA", image.bytesPerLine(), 1
    ).copy()


def _box(centre: tuple[float, float], r: float) -> tuple[float, float, float, float]:
    x, y = centre
    return (x - r, y - r, x + r, y + r)


def save_png(img: Image.Image, path: str | os.PathLike[str]) -> None:
    """Write a PNG atomically (a ``mkstemp`` file beside it, then a rename)."""
    from penpuppet.fileio import atomic_output

    with atomic_output(path, ".png") as tmp:
        img.save(tmp, format="PNG", optimize=True)
