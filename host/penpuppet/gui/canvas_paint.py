"""What the canvas draws: the skins (with their handles when one is selected), the bones and
joints, the joints' names (the hovered one and the selected one), the draw tool's rubber band and
its hint, and the drawing's problems in place."""

from __future__ import annotations

import math
from typing import Protocol

from PySide6.QtCore import QPointF, QRect, QRectF, QSize, Qt
from PySide6.QtGui import (
    QColor,
    QFont,
    QFontMetricsF,
    QImage,
    QPaintDevice,
    QPainter,
    QPen,
    QPolygonF,
)

from penpuppet.gui.session import Session
from penpuppet.gui.skin_handles import skin_box
from penpuppet.gui.view import View
from penpuppet.rig.pose import Pose
from penpuppet.show.model import Skin


class Canvas(Protocol):
    """What drawing reads of the canvas (``gui.canvas.Canvas``, which imports this)."""

    session: Session
    view: View
    preview: Pose | None
    selected: str | None
    hover: str | None
    renaming: str | None
    root_tool: bool
    scaled_images: dict[tuple[str, int, int], QImage]

    def rect(self) -> QRect: ...
    def width(self) -> int: ...
    def height(self) -> int: ...
    def font(self) -> QFont: ...
    def positions(self) -> dict[str, tuple[float, float]]: ...
    def to_screen(self, x: float, y: float) -> QPointF: ...
    def band(self) -> tuple[str | None, QPointF | None]: ...
    def skeleton_shown(self) -> bool: ...
    def selected_skin(self) -> tuple[Skin, QImage] | None: ...
    def image(self, path: str) -> QImage: ...


INK = QColor(40, 44, 52)
ROOT = QColor(40, 110, 230)  # the paper draws the root blue
EFFECTOR = QColor(250, 160, 40)
PIN = QColor(120, 120, 130)
PROBLEM = QColor(220, 40, 60)
SELECTED = QColor(40, 180, 120)
GHOST = QColor(40, 110, 230, 70)
HINT = QColor(110, 115, 125)  # neutral: a hint is not an error
HANDLE = QColor(40, 110, 230)
LABEL_BACK = QColor(255, 255, 255, 215)
SCALED_CACHE = 64  # skins pre-scaled for the current zoom, at most this many kept

EMPTY_HINT = (
    "Click to place the first joint.",
    "Each click places a joint linked to the selected one (the dashed line shows it);",
    "Esc stops the chain, so the next click places a joint on its own.",
    "Drag from joint to joint to link them.",
    "Each joint is named for where it is: hover to see it, double-click to rename it.",
    "Wheel, + or -: zoom  ·  middle-drag or Space-drag: pan  ·  F or Home: fit",
)


def paint(canvas: Canvas, device: QPaintDevice) -> None:
    """Draws ``canvas`` onto ``device`` (itself)."""
    s = canvas.session
    painter = QPainter(device)
    painter.setRenderHint(QPainter.RenderHint.Antialiasing)
    painter.fillRect(canvas.rect(), Qt.GlobalColor.white)
    pos = canvas.positions()
    d = s.state.drawing
    rig = s.rig
    unit = max(2.0, min(14.0, canvas.view.scale * (rig.mean_link_length if rig else 20.0) * 0.1))
    marks = s.marks() if rig is None else []
    if s.state.skins and rig is not None and canvas.preview is None:
        _skins(canvas, painter, pos)
    if canvas.skeleton_shown():
        _skeleton(canvas, painter, pos, unit, marks)
    _band(canvas, painter, pos, unit)
    if canvas.preview is None:
        _handles(canvas, painter, pos)
    _names(canvas, painter, pos, unit)
    if marks and d.joints:
        _marks(canvas, painter, pos, marks)
    _hint(canvas, painter)
    _caption(canvas, painter)
    painter.end()


def _skeleton(canvas: Canvas, painter: QPainter, pos, unit: float, marks) -> None:
    s = canvas.session
    d, rig = s.state.drawing, s.rig
    bad_links = {frozenset(link) for m in marks for link in m.links}
    bad_joints = {j for m in marks for j in m.joints}
    for a, b in d.links:
        if a not in pos or b not in pos:
            continue
        colour = PROBLEM if frozenset((a, b)) in bad_links else INK
        if canvas.preview is not None:
            colour = GHOST  # a key's pose, previewed: not the one being edited
        painter.setPen(QPen(colour, unit, Qt.PenStyle.SolidLine, Qt.PenCapStyle.RoundCap))
        painter.drawLine(canvas.to_screen(*pos[a]), canvas.to_screen(*pos[b]))
    pinned = s.state.pinned
    radius = unit * 0.9
    for j in d.joints:
        if j.name not in pos:
            continue
        c = canvas.to_screen(*pos[j.name])
        if (rig is not None and j.name == rig.root) or (rig is None and j.name == d.root):
            fill = ROOT
        elif rig is not None and rig.is_effector(j.name):
            fill = EFFECTOR
        else:
            fill = QColor(Qt.GlobalColor.white)
        outline = PROBLEM if j.name in bad_joints else INK
        width = max(1.5, unit / 4)
        if j.name == canvas.selected and s.mode != "perform":
            outline, width = SELECTED, max(2.5, unit / 2.5)
        elif j.name == canvas.hover:
            width = max(2.5, unit / 2.5)
        painter.setPen(QPen(outline, width))
        painter.setBrush(fill)
        painter.drawEllipse(c, radius, radius)
        if j.name in pinned:
            r = radius * 1.7
            painter.setBrush(Qt.BrushStyle.NoBrush)
            painter.setPen(QPen(PIN, max(1.5, unit / 4)))
            painter.drawRect(QRectF(c.x() - r, c.y() - r, 2 * r, 2 * r))


def _band(canvas: Canvas, painter: QPainter, pos, unit: float) -> None:
    """Draw mode: the link a drag makes, or the one the next click makes (from the selected
    joint to the pointer, while the pointer is over empty canvas)."""
    start, end = canvas.band()
    if start is None or end is None or start not in pos:
        return
    painter.setPen(QPen(SELECTED, max(1.5, unit / 3), Qt.PenStyle.DashLine))
    painter.setBrush(Qt.BrushStyle.NoBrush)
    painter.drawLine(canvas.to_screen(*pos[start]), end)
    painter.drawEllipse(end, unit * 0.9, unit * 0.9)


def _label(painter: QPainter, at: QPointF, text: str, colour: QColor) -> None:
    metrics = QFontMetricsF(painter.font())
    box = metrics.boundingRect(text).adjusted(-4, -2, 4, 2)
    box.moveTopLeft(at)
    painter.setPen(Qt.PenStyle.NoPen)
    painter.setBrush(LABEL_BACK)
    painter.drawRoundedRect(box, 3, 3)
    painter.setPen(colour)
    painter.drawText(box, Qt.AlignmentFlag.AlignCenter, text)


def _names(canvas: Canvas, painter: QPainter, pos, unit: float) -> None:
    """The name of the joint under the pointer and of the selected one, beside them."""
    shown = [n for n in dict.fromkeys((canvas.selected, canvas.hover)) if n is not None]
    if canvas.renaming is not None:
        shown = [n for n in shown if n != canvas.renaming]  # its editor is there
    painter.setFont(QFont(canvas.font().family(), 10))
    for name in shown:
        if name not in pos:
            continue
        c = canvas.to_screen(*pos[name])
        colour = SELECTED if name == canvas.selected else INK
        _label(painter, QPointF(c.x() + unit + 6, c.y() - unit - 20), name, colour)


def _marks(canvas: Canvas, painter: QPainter, pos, marks) -> None:
    painter.setFont(QFont(canvas.font().family(), 10))
    y = 22.0
    for m in marks:
        anchor = next((pos[j] for j in m.joints if j in pos), None)
        painter.setPen(PROBLEM)
        if anchor is not None:
            p = canvas.to_screen(*anchor)
            painter.drawText(QPointF(p.x() + 12, p.y() + 24), m.message)
        else:
            painter.drawText(QPointF(12, y), m.message)
            y += 18


def _hint(canvas: Canvas, painter: QPainter) -> None:
    """What a click does now, in words, at the canvas's foot (draw mode); on an empty canvas,
    the drawing tool explained in the middle."""
    s = canvas.session
    if s.mode != "draw":
        return
    painter.setFont(QFont(canvas.font().family(), 10))
    painter.setPen(HINT)
    if not s.state.drawing.joints:
        metrics = QFontMetricsF(painter.font())
        h = metrics.height() + 4
        top = canvas.height() / 2 - h * len(EMPTY_HINT) / 2
        for i, line in enumerate(EMPTY_HINT):
            box = QRectF(0, top + i * h, canvas.width(), h)
            painter.drawText(box, Qt.AlignmentFlag.AlignHCenter, line)
        return
    width = canvas.width() - 20
    text = QFontMetricsF(painter.font()).elidedText(
        draw_hint(canvas), Qt.TextElideMode.ElideRight, width
    )
    painter.drawText(
        QRectF(10, canvas.height() - 26, width, 20),
        Qt.AlignmentFlag.AlignLeft | Qt.AlignmentFlag.AlignVCenter,
        text,
    )


def caption(canvas: Canvas) -> str:
    """Which pose the canvas shows: the one being edited, a block's previewed, or the show's
    at the playhead."""
    s = canvas.session
    if s.rig is None or s.mode == "draw":
        return ""
    if canvas.preview is not None:
        return "a block's pose (the pointer is over it)"
    if s.mode != "perform" and not s.transport.playing and s.recording is None:
        return "the pose being edited: bind it to a block"
    return f"the show at {s.time():.2f} s"


def caption_at(canvas: Canvas) -> tuple[str, float] | None:
    """The caption and the height it is written at: at the top, or under the pose cue when
    that is over the corner (``cues``: posing or drawing); none when the cue says it all (it
    showed through the cue, doubling it)."""
    s = canvas.session
    text = caption(canvas)
    if not text:
        return None
    cued = s.mode != "perform" and not s.transport.playing and s.recording is None
    if cued and canvas.preview is None:
        return None
    return text, (50.0 if cued else 18.0)


def _caption(canvas: Canvas, painter: QPainter) -> None:
    found = caption_at(canvas)
    if found is not None:
        painter.setFont(QFont(canvas.font().family(), 9))
        painter.setPen(HINT)
        painter.drawText(QPointF(10, found[1]), found[0])


def draw_hint(canvas: Canvas) -> str:
    """Draw mode: what a click does now."""
    if canvas.root_tool:
        return "click the joint that is to be the root"
    if canvas.selected is not None:  # (short: it fits the canvas at 1024 px)
        return (
            f"click: a joint linked to {canvas.selected}  ·  Esc: one on its own  ·  "
            "drag to a joint: link  ·  right-click: remove"
        )
    return (
        "click: a joint on its own  ·  click a joint: go on from it  ·  "
        "drag to a joint: link  ·  right-click: remove"
    )


# -- skins ---------------------------------------------------------------------------------------


def load_image(path: str) -> QImage:
    """A skin's image (PNG, or SVG at its own size); null if unreadable. Through the loader
    the exports and ``check`` use: bounded in size, an SVG with no text, fonts or other files
    (Qt's own loader would follow an SVG's external references)."""
    from penpuppet.render import load_skin_image  # Pillow: only once a skin is drawn

    img, _ = load_skin_image(path)
    if img is None:
        return QImage()
    rgba = img.convert("RGBA")
    data = rgba.tobytes()
    q = QImage(data, rgba.width, rgba.height, 4 * rgba.width, QImage.Format.Format_RGBA8888)
    # its own pixels (`data` goes away), premultiplied: what the painter blends
    return q.convertToFormat(QImage.Format.Format_ARGB32_Premultiplied)


def _skins(canvas: Canvas, painter: QPainter, pos) -> None:
    """Each image in its bone's frame: origin at the parent joint, x along the bone; scaled
    smoothly (an image drawn much smaller than it is goes through a pre-scaled copy, averaged
    down, so its edges do not break up)."""
    painter.save()
    painter.setRenderHint(QPainter.RenderHint.SmoothPixmapTransform)
    k = canvas.view.scale
    for skin in sorted(canvas.session.state.skins, key=lambda x: x.order):
        a, b = skin.link
        path = canvas.session.image_path(skin)
        image = canvas.image(str(path)) if path is not None else None
        if a not in pos or b not in pos or image is None or image.isNull():
            continue
        (ax, ay), (bx, by) = pos[a], pos[b]
        w, h = image.width() * skin.scale * k, image.height() * skin.scale * k
        if not (math.isfinite(w) and math.isfinite(h)) or w < 0.5 or h < 0.5:
            continue
        painter.save()
        painter.translate(canvas.to_screen(ax, ay))
        painter.rotate(-math.degrees(math.atan2(by - ay, bx - ax)))  # y is down on screen
        painter.translate(skin.offset[0] * k, -skin.offset[1] * k)
        painter.rotate(-skin.rotation)
        drawn = _scaled(canvas, str(path), image, w, h)
        painter.scale(w / drawn.width(), h / drawn.height())
        painter.drawImage(QPointF(-drawn.width() / 2, -drawn.height() / 2), drawn)
        painter.restore()
    painter.restore()


def _scaled(canvas: Canvas, key: str, image: QImage, w: float, h: float) -> QImage:
    """``image`` for drawing at ``w`` by ``h`` pixels: itself when it is drawn at about its
    own size or larger (bilinear does that well), else a smoothly scaled copy, kept for the
    zoom."""
    if w * 1.5 >= image.width() and h * 1.5 >= image.height():
        return image
    size = QSize(max(1, round(w)), max(1, round(h)))
    cache = canvas.scaled_images
    found = cache.get((key, size.width(), size.height()))
    if found is None:
        if len(cache) >= SCALED_CACHE:
            cache.clear()
        found = image.scaled(
            size, Qt.AspectRatioMode.IgnoreAspectRatio, Qt.TransformationMode.SmoothTransformation
        )
        cache[(key, size.width(), size.height())] = found
    return found


def _handles(canvas: Canvas, painter: QPainter, pos) -> None:
    """The selected joint's skin: its outline, the corners that scale it, the centre square
    that moves it and the knob that turns it."""
    found = canvas.selected_skin()
    if found is None:
        return
    skin, image = found
    box = skin_box(pos, skin, (image.width(), image.height()), canvas.view.scale)
    if box is None:
        return
    corners = [canvas.to_screen(*c) for c in box.corners]
    painter.setBrush(Qt.BrushStyle.NoBrush)
    painter.setPen(QPen(HANDLE, 1.2, Qt.PenStyle.DashLine))
    painter.drawPolygon(QPolygonF(corners))
    top = (corners[0] + corners[1]) / 2
    knob = canvas.to_screen(*box.knob)
    painter.setPen(QPen(HANDLE, 1.2))
    painter.drawLine(top, knob)
    painter.setBrush(QColor(Qt.GlobalColor.white))
    for c in corners:
        painter.drawRect(QRectF(c.x() - 4, c.y() - 4, 8, 8))
    painter.drawEllipse(knob, 5, 5)
    centre = canvas.to_screen(*box.centre)
    painter.setBrush(HANDLE)
    painter.drawRect(QRectF(centre.x() - 5, centre.y() - 5, 10, 10))
