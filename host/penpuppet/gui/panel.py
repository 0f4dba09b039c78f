"""The control panel: a grid of blocks, each holding a pose (paper Fig. 7 and 8).

Colours as in the paper, as outlines and accents: the block under the pen is pink, blocks holding
bound poses are blue and show a small drawing of their pose, and the candidate blocks around the
pink one (its neighbours still free) are outlined black. The pen's point is drawn as a dot, as
large as it presses. While the show plays or is scrubbed, the dot and the pink block follow the
take that plays (see ``Session.played_pen``), so a take can be read off the panel.

Posing (draw and pose modes): click a block to bind the pose being edited to it (rebinding
replaces it), right-click to clear it, double-click to take its pose back for editing; hovering
over a bound block previews its pose on the canvas. Performing: press and move over the panel
(or hover) and the character follows; while recording, every sample is kept with its time.
"""

from __future__ import annotations

from PySide6.QtCore import QPointF, QRectF, Qt, Signal
from PySide6.QtGui import QColor, QMouseEvent, QPainter, QPen, QPixmap, QTabletEvent
from PySide6.QtWidgets import QMessageBox, QWidget

from penpuppet.gui import palette
from penpuppet.gui.session import Session
from penpuppet.perform.keys import Key, KeySet
from penpuppet.rig.kinematics import forward
from penpuppet.rig.model import Rig

# the paper's colours as accents (see ``palette``): pink fills the one block under the pen, blue
# and black are the edges of bound and candidate blocks over a tint
PINK = QColor(palette.PINK)
BLUE = QColor(palette.BLUE)
BOUND = QColor(palette.BLUE_TINT)
BLACK = QColor(palette.BLACK)
FREE = QColor(palette.FREE)
GRID = QColor(palette.LINE)
PEN = QColor(palette.PEN_DOT)
FIGURE = QColor(palette.TEXT)  # a thumbnail's bones


def thumbnail(rig: Rig, key: Key, width: int, height: int, ratio: float) -> QPixmap:
    """A key's pose drawn small: its bones, framed to fit the block (the root's place aside,
    so that every block shows its shape at the same size of figure)."""
    picture = QPixmap(max(1, round(width * ratio)), max(1, round(height * ratio)))
    picture.setDevicePixelRatio(ratio)
    picture.fill(Qt.GlobalColor.transparent)
    xy = forward(rig, key.pose)
    lo, hi = xy.min(axis=0), xy.max(axis=0)
    span = max(float(hi[0] - lo[0]), float(hi[1] - lo[1]), 1e-6)
    k = 0.8 * min(width, height) / span
    cx, cy = (lo + hi) / 2

    def at(i: int) -> QPointF:
        return QPointF(width / 2 + (xy[i, 0] - cx) * k, height / 2 - (xy[i, 1] - cy) * k)

    painter = QPainter(picture)
    painter.setRenderHint(QPainter.RenderHint.Antialiasing)
    pen = QPen(FIGURE, max(1.5, min(width, height) / 28))
    pen.setCapStyle(Qt.PenCapStyle.RoundCap)
    painter.setPen(pen)
    for i, parent in enumerate(rig.parent):
        if parent >= 0:
            painter.drawLine(at(parent), at(i))
    painter.end()
    return picture


def takes_text(session: Session, clips: list[tuple[str, int]]) -> str:
    """The takes an edit changes, named as the timeline shows them."""
    names = []
    for layer, i in clips[:4]:
        take = session.take((layer, i))
        names.append(f"{layer!r} take {i + 1} ({take.start:.2f} to {take.end:.2f} s)")
    more = f" and {len(clips) - 4} more" if len(clips) > 4 else ""
    return ", ".join(names) + more


class Panel(QWidget):
    changed = Signal()
    hovered = Signal(object)  # the pose of the bound block under the pen, or None
    message = Signal(str)

    def __init__(self, session: Session, parent: QWidget | None = None) -> None:
        super().__init__(parent)
        self.session = session
        self.setMinimumSize(200, 200)
        self.setMouseTracking(True)
        self.setAttribute(Qt.WidgetAttribute.WA_OpaquePaintEvent)
        self.pen_at: tuple[float, float] | None = None  # panel coordinates, 0..1
        self._down = False
        self._hover_block: tuple[int, int] | None = None
        self._bound: tuple[tuple[int, int], int] | None = None  # the last bind, for a double-click
        self.pressure = 1.0  # the pen's, for the dot
        # each bound block's thumbnail, with the rig, key and size it was drawn for
        self._thumbs: dict[tuple[int, int], tuple[Rig, Key, tuple[int, int, float], QPixmap]] = {}

    def confirm(self, title: str, text: str, yes: str) -> bool:
        """Asks before an edit of the keys that changes recorded takes."""
        box = QMessageBox(QMessageBox.Icon.Question, title, text, parent=self)
        go = box.addButton(yes, QMessageBox.ButtonRole.AcceptRole)
        box.addButton(QMessageBox.StandardButton.Cancel)
        box.exec()
        return box.clickedButton() is go

    def ask_key_edit(self, ks: KeySet, title: str, yes: str) -> list[tuple[str, int]] | None:
        """Before an edit that drops keys (the current key set becoming ``ks``): the takes it
        changes, asked about by name when there are any; None when the answer is no."""
        clips = self.session.takes_changed_by(ks)
        if clips and not self.confirm(
            title,
            f"This changes how recorded takes play: {takes_text(self.session, clips)}.\n\n"
            "Undo brings them back.",
            yes,
        ):
            self.message.emit("nothing changed")
            return None
        return clips

    def said(self, text: str, clips: list[tuple[str, int]]) -> None:
        """What an edit of the keys did, and the takes it changed (after it: by name)."""
        if clips:
            text += f": changed {takes_text(self.session, clips)} (Undo restores them)"
        self.message.emit(text)

    def to_panel(self, p: QPointF) -> tuple[float, float]:
        return (
            min(1.0, max(0.0, p.x() / max(self.width(), 1))),
            min(1.0, max(0.0, p.y() / max(self.height(), 1))),
        )

    def block_rect(self, block: tuple[int, int]) -> QRectF:
        ks = self.session.key_set
        w, h = self.width() / ks.cols, self.height() / ks.rows
        return QRectF(block[0] * w, block[1] * h, w, h)

    def block_centre(self, block: tuple[int, int]) -> QPointF:
        return self.block_rect(block).center()

    def shown_pen(self) -> tuple[float, float, float] | None:
        """The dot: the pen over the panel; else, while performing (playing, scrubbing), the
        pen of the take that plays at the playhead."""
        if self.pen_at is not None:  # hovering: the smallest dot
            return (*self.pen_at, self.pressure if self._down else 0.0)
        s = self.session
        if s.mode == "perform" and s.live is None:
            return s.played_pen()
        return None

    def _thumbnail(self, key: Key, rect: QRectF) -> QPixmap | None:
        rig = self.session.rig
        if rig is None or key.pose.values.size != 2 + len(rig.joints):
            return None
        size = (round(rect.width()), round(rect.height()), self.devicePixelRatioF())
        old = self._thumbs.get(key.block)
        if old is None or old[0] is not rig or old[1] is not key or old[2] != size:
            old = (rig, key, size, thumbnail(rig, key, size[0], size[1], size[2]))
            self._thumbs[key.block] = old
        return old[3]

    def paintEvent(self, event) -> None:
        ks = self.session.key_set
        painter = QPainter(self)
        painter.setRenderHint(QPainter.RenderHint.Antialiasing)
        painter.fillRect(self.rect(), Qt.GlobalColor.white)
        # one key per block: the one at no pressure where a block has several (``xyp``)
        keys = {k.block: k for k in sorted(ks.keys, key=lambda k: -k.pressure)}
        for gone in set(self._thumbs) - set(keys):
            del self._thumbs[gone]
        pen = self.shown_pen()
        current = ks.block_at(pen[0], pen[1]) if pen is not None else None
        candidates: set[tuple[int, int]] = set()
        if current is not None:
            c, r = current
            candidates = {
                (c + dc, r + dr)
                for dc in (-1, 0, 1)
                for dr in (-1, 0, 1)
                if (dc or dr) and 0 <= c + dc < ks.cols and 0 <= r + dr < ks.rows
            } - set(keys)
        for c in range(ks.cols):
            for r in range(ks.rows):
                block = (c, r)
                rect = self.block_rect(block).adjusted(3, 3, -3, -3)
                fill = PINK if block == current else BOUND if block in keys else FREE
                outline = QPen(GRID, 1)
                if block in keys:
                    outline = QPen(BLUE, 2)
                elif block in candidates:
                    outline = QPen(BLACK, 2)
                painter.setPen(outline)
                painter.setBrush(fill)
                painter.drawRoundedRect(rect, 6, 6)
                if block in keys:
                    picture = self._thumbnail(keys[block], rect)
                    if picture is not None:
                        painter.drawPixmap(rect.topLeft(), picture)
        if pen is not None:
            x, y, pressure = pen
            radius = 3.0 + 7.0 * min(max(pressure, 0.0), 1.0)
            painter.setPen(QPen(Qt.GlobalColor.white, 2))
            painter.setBrush(PEN)
            painter.drawEllipse(QPointF(x * self.width(), y * self.height()), radius, radius)
        painter.end()

    # -- input ---------------------------------------------------------------------------------

    def mousePressEvent(self, e: QMouseEvent) -> None:
        self._press(e.position(), e.button(), 1.0, (0.0, 0.0))

    def mouseMoveEvent(self, e: QMouseEvent) -> None:
        self._move(e.position(), 1.0, (0.0, 0.0))  # a mouse has no pressure: all of it

    def mouseReleaseEvent(self, e: QMouseEvent) -> None:
        self._release()

    def mouseDoubleClickEvent(self, e: QMouseEvent) -> None:
        """Takes a key's pose back for editing. The double-click's first press bound the pose
        being edited over that key: that bind is taken back first."""
        s = self.session
        if s.mode == "perform":
            return
        block = s.key_set.block_at(*self.to_panel(e.position()))
        if self._bound == (block, len(s.undo_stack)):
            s.undo()
        self._bound = None
        if s.pick_key(block):
            self.message.emit("the key's pose is on the canvas: adjust it, then bind it again")
        self.changed.emit()

    def leaveEvent(self, e) -> None:
        self.pen_at = None
        self._hover_block = None
        self.hovered.emit(None)
        if not self._down:
            self.session.lift()
        self.update()

    def tabletEvent(self, e: QTabletEvent) -> None:
        tilt = (e.xTilt(), e.yTilt())
        t = e.type()
        if t == QTabletEvent.Type.TabletPress:
            self._press(e.position(), Qt.MouseButton.LeftButton, e.pressure(), tilt)
        elif t == QTabletEvent.Type.TabletMove:
            self._move(e.position(), e.pressure(), tilt)
        elif t == QTabletEvent.Type.TabletRelease:
            self._release()
        e.accept()

    def _press(self, p: QPointF, button, pressure: float, tilt) -> None:
        s = self.session
        x, y = self.to_panel(p)
        self.pen_at, self.pressure = (x, y), pressure
        block = s.key_set.block_at(x, y)
        if s.mode == "perform":
            self._down = True
            s.perform(x, y, pressure, 1, tilt)
        elif button == Qt.MouseButton.RightButton:
            if s.key_set.key_at(block) is None:
                self.message.emit(f"block {block} holds no pose")
            else:
                clips = self.ask_key_edit(s.key_set.clear(block), "Clear the block", "Clear")
                if clips is not None:
                    s.clear(block)
                    self.said(f"block {block} cleared", clips)
        elif s.pose is not None:
            clips = s.takes_changed_by(s.key_set.bind(block, s.pose))
            s.bind(block)
            self._bound = (block, len(s.undo_stack))
            self.said(f"pose bound to block {block}", clips)
        else:
            self.message.emit("draw a character first: its pose is what a block holds")
        self.changed.emit()
        self.update()

    def _move(self, p: QPointF, pressure: float, tilt) -> None:
        s = self.session
        x, y = self.to_panel(p)
        self.pen_at, self.pressure = (x, y), pressure
        if s.mode == "perform":  # the character follows the pen, touching or hovering
            s.perform(x, y, pressure, 1 if self._down else 0, tilt)
            self.changed.emit()
        else:
            block = s.key_set.block_at(x, y)
            if block != self._hover_block:
                self._hover_block = block
                self.hovered.emit(s.key_pose(block))
        self.update()

    def _release(self) -> None:
        if self._down:
            self._down = False
            self.session.lift()
            self.changed.emit()
        self.update()
