"""Pictures of a posed character (Pillow), for the headless demo and exports.

Drawn 4x larger and scaled down, which gives smooth edges without a vector back-end.
"""

from __future__ import annotations

import os
from collections.abc import Iterable, Mapping

from PIL import Image, ImageDraw

from penpuppet.rig.kinematics import forward
from penpuppet.rig.model import Rig
from penpuppet.rig.pose import Pose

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
) -> Image.Image:
    """The character as an RGB image. ``frame`` (xmin, ymin, xmax, ymax in rig units) fixes the
    view, as an animation needs; by default it fits the pose and its targets."""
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


def _box(centre: tuple[float, float], r: float) -> tuple[float, float, float, float]:
    x, y = centre
    return (x - r, y - r, x + r, y + r)


def save_png(img: Image.Image, path: str | os.PathLike[str]) -> None:
    """Write a PNG atomically (a temporary file in the same folder, then a rename)."""
    folder = os.path.dirname(os.fspath(path)) or "."
    tmp = os.path.join(folder, f".{os.path.basename(os.fspath(path))}.tmp")
    try:
        img.save(tmp, format="PNG", optimize=True)
        os.replace(tmp, path)
    except BaseException:
        if os.path.exists(tmp):
            os.unlink(tmp)
        raise
