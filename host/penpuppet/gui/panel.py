"""The control panel: a grid of blocks, each holding a pose (paper Fig. 7 and 8).

Colours as in the paper, as accents: the block under the pen is pink, blocks holding bound poses
are edged blue, and the candidate blocks around the pink one (its neighbours still free) are
edged black. The pen's point is drawn as a dot.

Posing (draw and pose modes): click a block to bind the pose being edited to it (rebinding
replaces it), right-click to clear it, double-click to take its pose back for editing; hovering
over a bound block previews its pose on the canvas. Performing: press and move over the panel
(or hover) and the character follows; while recording, every sample is kept with its time.
"""

from __future__ import annotations

from PySide6.QtCore import QPointF, QRectF, Qt, Signal
from PySide6.QtGui import QColor, QMouseEvent, QPainter, QPen, QTabletEvent
from PySide6.QtWidgets import QWidget

from penpuppet.gui import palette
from penpuppet.gui.session import Session

# the paper's colours as accents (see ``palette``): pink fills the one block under the pen, blue
# and black are the edges of bound and candidate blocks over a tint
PINK = QColor(palette.PINK)
BLUE = QColor(palette.BLUE)
BOUND = QColor(palette.BLUE_TINT)
BLACK = QColor(palette.BLACK)
FREE = QColor(palette.FREE)
GRID = QColor(palette.LINE)
PEN = QColor(palette.PEN_DOT)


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

    def paintEvent(self, event) -> None:
        ks = self.session.key_set
        painter = QPainter(self)
        painter.setRenderHint(QPainter.RenderHint.Antialiasing)
        painter.fillRect(self.rect(), Qt.GlobalColor.white)
        bound = {k.block for k in ks.keys}
        current = ks.block_at(*self.pen_at) if self.pen_at is not None else None
        candidates: set[tuple[int, int]] = set()
        if current is not None:
            c, r = current
            candidates = {
                (c + dc, r + dr)
                for dc in (-1, 0, 1)
                for dr in (-1, 0, 1)
                if (dc or dr) and 0 <= c + dc < ks.cols and 0 <= r + dr < ks.rows
            } - bound
        for c in range(ks.cols):
            for r in range(ks.rows):
                block = (c, r)
                edge = QPen(GRID, 1)
                if block == current:
                    fill = PINK
                elif block in bound:
                    fill, edge = BOUND, QPen(BLUE, 2)
                elif block in candidates:
                    fill, edge = FREE, QPen(BLACK, 2)
                else:
                    fill = FREE
                rect = self.block_rect(block).adjusted(3, 3, -3, -3)
                painter.setPen(edge)
                painter.setBrush(fill)
                painter.drawRoundedRect(rect, 6, 6)
                if block in bound and block == current:  # pink, but still a key: a blue ring
                    painter.setPen(QPen(BLUE, 3))
                    painter.setBrush(Qt.BrushStyle.NoBrush)
                    painter.drawRoundedRect(rect.adjusted(2, 2, -2, -2), 5, 5)
        if self.pen_at is not None:
            x, y = self.pen_at
            painter.setPen(QPen(Qt.GlobalColor.white, 2))
            painter.setBrush(PEN)
            painter.drawEllipse(QPointF(x * self.width(), y * self.height()), 6, 6)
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
        self.pen_at = (x, y)
        block = s.key_set.block_at(x, y)
        if s.mode == "perform":
            self._down = True
            s.perform(x, y, pressure, 1, tilt)
        elif button == Qt.MouseButton.RightButton:
            s.clear(block)
            self.message.emit(f"block {block} cleared")
        elif s.bind(block):
            self._bound = (block, len(s.undo_stack))
            self.message.emit(f"pose bound to block {block}")
        else:
            self.message.emit("draw a character first: its pose is what a block holds")
        self.changed.emit()
        self.update()

    def _move(self, p: QPointF, pressure: float, tilt) -> None:
        s = self.session
        x, y = self.to_panel(p)
        self.pen_at = (x, y)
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
