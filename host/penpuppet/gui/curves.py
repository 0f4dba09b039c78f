"""The curves strip under the layers: the selected layer's joint-angle curves over the show
(degrees; the root's place in rig units), each channel in its colour with a legend naming it,
one channel or all of them (the picker beside the layers), and the playhead."""

from __future__ import annotations

import numpy as np
from PySide6.QtCore import QPointF, QRectF, Qt
from PySide6.QtGui import QColor, QFontMetricsF, QPainter, QPen, QPixmap, QPolygonF
from PySide6.QtWidgets import QWidget

from penpuppet.gui.session import Session

COLOURS = [QColor(c) for c in ("#3a6ee8", "#e8743a", "#2fa36b", "#c2417f", "#8a63d2", "#c9a227")]
ALL = "all channels"


class Curves(QWidget):
    """The selected layer's channels over the show, one line each, with the playhead."""

    def __init__(self, session: Session, parent: QWidget | None = None) -> None:
        super().__init__(parent)
        self.session = session
        self.channel = ALL  # the one channel shown, or ALL
        self.setMinimumHeight(56)
        self._cache: tuple[tuple, dict] | None = None
        self._picture: tuple[tuple, QPixmap] | None = None

    def curves(self) -> dict[str, np.ndarray]:
        s = self.session
        st = s.state  # what the curves depend on (not the pose being edited, say)
        key = (st.drawing.rig, st.key_sets, st.layers, s.layer_name)
        old = self._cache[0] if self._cache is not None else None
        if (
            old is None
            or any(a is not b for a, b in zip(old[:3], key[:3], strict=True))
            or (old[3] != key[3])
        ):
            try:
                data = s.curves(s.layer_name)
            except KeyError:
                data = {}
            self._cache = (key, data)
        assert self._cache is not None
        return self._cache[1]

    def shown(self, data: dict[str, np.ndarray]) -> list[tuple[str, np.ndarray, QColor]]:
        """The lines drawn: each channel with its colour (a channel keeps its colour when it
        is shown alone)."""
        lines = [(k, v) for k, v in data.items() if k != "t"]
        return [
            (k, v, COLOURS[i % len(COLOURS)])
            for i, (k, v) in enumerate(lines)
            if self.channel in (ALL, k)
        ]

    def paintEvent(self, event) -> None:
        """The curves come from a picture drawn once per change of the data, the channel or
        the size; each frame adds only the playhead."""
        data = self.curves()
        key = (id(data), self.channel, self.width(), self.height(), self.devicePixelRatioF())
        if self._picture is None or self._picture[0] != key:
            self._picture = (key, self._draw(data))
        painter = QPainter(self)
        painter.drawPixmap(0, 0, self._picture[1])
        if data:
            span = max(float(data["t"][-1]), 1e-6)
            x = self.width() * min(self.session.time(), span) / span
            painter.setPen(QPen(QColor(220, 40, 60), 1))
            painter.drawLine(QPointF(x, 0), QPointF(x, self.height()))
        painter.end()

    def _draw(self, data: dict) -> QPixmap:
        ratio = self.devicePixelRatioF()
        picture = QPixmap(round(self.width() * ratio), round(self.height() * ratio))
        picture.setDevicePixelRatio(ratio)
        painter = QPainter(picture)
        painter.setRenderHint(QPainter.RenderHint.Antialiasing)
        painter.fillRect(self.rect(), QColor(248, 249, 251))
        w, h = self.width(), self.height()
        lines = self.shown(data) if data else []
        if lines:
            t = data["t"]
            span = max(float(t[-1]), 1e-6)
            for _, v, colour in lines:
                lo, hi = float(np.min(v)), float(np.max(v))
                rng = max(hi - lo, 1e-6)
                pts = QPolygonF(
                    [
                        QPointF(w * float(x) / span, h - 4 - (h - 8) * (float(y) - lo) / rng)
                        for x, y in zip(t, v, strict=True)
                    ]
                )
                painter.setPen(QPen(colour, 1.5))
                painter.drawPolyline(pts)
            self._legend(painter, lines)
        else:
            painter.setPen(QColor(140, 140, 150))
            painter.drawText(self.rect(), Qt.AlignmentFlag.AlignCenter, "no take in this layer yet")
        painter.end()
        return picture

    def _legend(self, painter: QPainter, lines: list[tuple[str, np.ndarray, QColor]]) -> None:
        """Each line's name in its colour, left to right along the top (its range too when
        it is shown alone: each line is scaled to the strip's height)."""
        metrics = QFontMetricsF(self.font())
        x, y = 6.0, 4.0
        for name, v, colour in lines:
            unit = "" if name in ("root_x", "root_y") else "°"
            text = (
                name if len(lines) > 1 else f"{name} {np.min(v):.0f}{unit} to {np.max(v):.0f}{unit}"
            )
            width = metrics.horizontalAdvance(text) + 16
            if x + width > self.width() - 4:
                x, y = 6.0, y + metrics.height() + 2
            box = QRectF(x, y, width, metrics.height() + 2)
            painter.setPen(Qt.PenStyle.NoPen)
            painter.setBrush(QColor(255, 255, 255, 210))
            painter.drawRoundedRect(box, 3, 3)
            painter.setBrush(colour)
            painter.drawRect(QRectF(x + 3, y + box.height() / 2 - 1.5, 8, 3))
            painter.setPen(colour.darker(130))
            painter.drawText(box.adjusted(14, 0, 0, 0), Qt.AlignmentFlag.AlignVCenter, text)
            x += width + 4
