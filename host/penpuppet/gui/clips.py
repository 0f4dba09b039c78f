"""A layer's row of clips on the timeline: one clip per take, from its start to its end, named
for what it drives. Click a clip to select it, drag it to move it, drag either edge to trim it,
Delete (or Backspace) removes it; each is one edit, undone by Undo. On the empty row: a click
moves the playhead there, a drag marks the loop range (played when Loop is on). The loop range
is shaded and the playhead is a line, as on the slider above; a take being recorded grows on
its row as it is performed.
"""

from __future__ import annotations

from typing import Protocol

from PySide6.QtCore import QPointF, QRectF, Qt, Signal
from PySide6.QtGui import QColor, QKeyEvent, QMouseEvent, QPainter, QPen
from PySide6.QtWidgets import QWidget

from penpuppet.gui import palette
from penpuppet.gui.arrange import Clip, describe
from penpuppet.gui.session import Session

EDGE = 6  # pixels at a clip's ends that trim rather than move
LOOP = QColor(255, 150, 190, 70)
TICK = QColor(226, 229, 235)
RECORDING = QColor(220, 40, 60)


class Rows(Protocol):
    """What a row asks of the timeline it is in: the seconds its width spans (one span for
    every row, held still while a clip is dragged), and the selected clip."""

    selected: Clip | None

    def span(self) -> float: ...
    def hold_span(self, on: bool) -> None: ...


class ClipRow(QWidget):
    changed = Signal()
    message = Signal(str)

    def __init__(self, session: Session, layer: str, rows: Rows) -> None:
        super().__init__()
        self.session = session
        self.layer = layer
        self.rows = rows
        self.setMinimumWidth(160)
        self.setMouseTracking(True)
        self.setFocusPolicy(Qt.FocusPolicy.ClickFocus)
        self._drag: tuple[str, Clip, float] | None = None  # what, which clip, the grab offset
        self._loop_from: float | None = None
        self._moved = False

    def to_time(self, x: float) -> float:
        return max(0.0, x / max(self.width(), 1) * self.rows.span())

    def to_x(self, t: float) -> float:
        return t / self.rows.span() * self.width()

    def clip_rects(self) -> list[tuple[Clip, QRectF]]:
        try:
            takes = self.session.layer(self.layer).takes
        except KeyError:
            return []
        h = self.height()
        return [
            (
                (self.layer, i),
                QRectF(self.to_x(k.start), 3, max(self.to_x(k.end) - self.to_x(k.start), 4), h - 6),
            )
            for i, k in enumerate(takes)
        ]

    def clip_at(self, p: QPointF) -> tuple[Clip, str] | None:
        """The clip under a point and what a drag there does: ``move``, or ``start`` or
        ``end`` to trim. The newest clip wins where they overlap (it is the one that plays)."""
        for clip, rect in reversed(self.clip_rects()):
            if rect.adjusted(-2, 0, 2, 0).contains(p):
                if p.x() <= rect.left() + EDGE and rect.width() > 3 * EDGE:
                    return clip, "start"
                if p.x() >= rect.right() - EDGE:
                    return clip, "end"
                return clip, "move"
        return None

    def colours(self) -> tuple[QColor, QColor]:
        """The layer's colour (its own, or its place's) for the clips' edges, and their fill:
        the same colour, light."""
        layers = self.session.state.layers
        place = next((i for i, x in enumerate(layers) if x.name == self.layer), 0)
        own = layers[place].colour if place < len(layers) else None
        colour = palette.layer_colour(own, place)
        return QColor(colour), QColor(palette.tint(colour, 0.78))

    def paintEvent(self, event) -> None:
        s = self.session
        painter = QPainter(self)
        painter.setRenderHint(QPainter.RenderHint.Antialiasing)
        painter.fillRect(self.rect(), QColor(252, 252, 253))
        span, h = self.rows.span(), self.height()
        painter.setPen(QPen(TICK, 1))
        step = 1.0 if span <= 20 else 5.0
        t = step
        while t < span:
            painter.drawLine(QPointF(self.to_x(t), 0), QPointF(self.to_x(t), h))
            t += step
        if s.loop is not None:
            a, b = s.loop
            painter.fillRect(QRectF(self.to_x(a), 0, self.to_x(b) - self.to_x(a), h), LOOP)
        names = [x.name for x in s.state.layers]
        takes = s.layer(self.layer).takes if self.layer in names else ()
        edge, fill = self.colours()
        for (clip, rect), take in zip(self.clip_rects(), takes, strict=True):
            chosen = clip == self.rows.selected
            painter.setPen(QPen(edge.darker(160) if chosen else edge, 2 if chosen else 1))
            painter.setBrush(fill)
            painter.drawRoundedRect(rect, 4, 4)
            painter.setPen(edge.darker(200))
            painter.drawText(
                rect.adjusted(6, 0, -4, 0),
                Qt.AlignmentFlag.AlignVCenter | Qt.AlignmentFlag.AlignLeft,
                describe(take),
            )
        rec = s.recording
        if rec is not None and not rec.armed and rec.layer == self.layer:  # the take so far
            rect = QRectF(
                self.to_x(rec.start), 3, self.to_x(s.time()) - self.to_x(rec.start), h - 6
            )
            painter.setPen(QPen(RECORDING, 2))
            painter.setBrush(RECORDING.lighter(185))
            painter.drawRoundedRect(rect, 4, 4)
        x = self.to_x(s.time())
        painter.setPen(QPen(QColor(220, 40, 60), 1))
        painter.drawLine(QPointF(x, 0), QPointF(x, h))
        painter.end()

    # -- input ---------------------------------------------------------------------------------

    def mousePressEvent(self, e: QMouseEvent) -> None:
        s = self.session
        if e.button() != Qt.MouseButton.LeftButton or s.recording is not None:
            return
        s.layer_name = self.layer
        hit = self.clip_at(e.position())
        self._moved = False
        if hit is None:
            self.rows.selected = None
            self._loop_from = self.to_time(e.position().x())
        else:
            clip, what = hit
            self.rows.selected = clip
            take = s.take(clip)
            grab = self.to_time(e.position().x()) - take.start
            self._drag = (what, clip, grab)
            self.rows.hold_span(True)
            s.begin_drag()
            self.message.emit(
                f"{describe(take)}: {take.start:.2f} to {take.end:.2f} s "
                "(drag to move, drag an edge to trim, Delete removes it)"
            )
        self.changed.emit()

    def mouseMoveEvent(self, e: QMouseEvent) -> None:
        x = e.position().x()
        if self._drag is None and self._loop_from is None:
            hit = self.clip_at(e.position())
            shape = Qt.CursorShape.ArrowCursor
            if hit is not None:
                shape = (
                    Qt.CursorShape.SizeAllCursor
                    if hit[1] == "move"
                    else Qt.CursorShape.SizeHorCursor
                )
            self.setCursor(shape)
            return
        self._moved = True
        t = self.to_time(x)
        if self._drag is not None:
            what, clip, grab = self._drag
            if what == "move":
                self.session.move_take(clip, t - grab)
            elif what == "start":
                self.session.trim_take(clip, start=t)
            else:
                self.session.trim_take(clip, end=t)
        self.changed.emit()
        self.update()

    def mouseReleaseEvent(self, e: QMouseEvent) -> None:
        s = self.session
        if self._drag is not None:
            s.end_drag()
            self.rows.hold_span(False)
            what, clip, _ = self._drag
            self._drag = None
            if self._moved:
                take = s.take(clip)
                done = "moved" if what == "move" else "trimmed"
                self.message.emit(f"{done}: {take.start:.2f} to {take.end:.2f} s (undo: back)")
        elif self._loop_from is not None:
            a, b = sorted((self._loop_from, self.to_time(e.position().x())))
            self._loop_from = None
            if self._moved and b - a > 0.05:
                s.set_loop((a, b))
                self.message.emit(f"loop {a:.2f} to {b:.2f} s (Loop plays it)")
            else:
                s.mode = "perform"
                s.seek(a)
        self.changed.emit()

    def keyPressEvent(self, e: QKeyEvent) -> None:
        clip = self.rows.selected
        s = self.session
        delete = e.key() in (Qt.Key.Key_Delete, Qt.Key.Key_Backspace)
        if delete and clip is not None and clip[0] == self.layer and s.recording is None:
            s.remove_take(clip)
            self.rows.selected = None
            self.message.emit(f"take removed from layer {clip[0]!r} (undo brings it back)")
            self.changed.emit()
            return
        super().keyPressEvent(e)
