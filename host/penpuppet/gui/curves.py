"""The curves strip under the layers: the selected layer's joint-angle curves over the show
(degrees; the root's place in rig units), each channel in its colour with a legend naming it,
one channel or all of them (the picker beside the layers), and the playhead. The legend keeps
to one line over the curves, the names that do not fit counted at its end ("+3"); the pointer
over a curve names it, with its value there."""

from __future__ import annotations

import numpy as np
from PySide6.QtCore import QPointF, QRectF, Qt
from PySide6.QtGui import QColor, QFontMetricsF, QMouseEvent, QPainter, QPen, QPixmap, QPolygonF
from PySide6.QtWidgets import QToolTip, QWidget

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
        self.setMouseTracking(True)  # the curve under the pointer is named
        self._cache: tuple[tuple, dict] | None = None
        self._picture: tuple[tuple, QPixmap] | None = None
        self.legend: list[str] = []  # the names the legend shows (the rest are counted)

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
        w = self.width()
        lines = self.shown(data) if data else []
        if lines:
            t = data["t"]
            span = max(float(t[-1]), 1e-6)
            for _, v, colour in lines:
                lo, hi = float(np.min(v)), float(np.max(v))
                rng = max(hi - lo, 1e-6)
                pts = QPolygonF(
                    [
                        QPointF(w * float(x) / span, self.to_y(float(y), lo, rng))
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
        """Each line's name in its colour, left to right along the top on one line (its range
        too when it is shown alone: each line is scaled to the strip's height); what does not
        fit is counted at the end ("+3": pick one beside the layers, or point at a curve)."""
        painter.setFont(self.font())  # (a picture's painter has the application's font)
        metrics = QFontMetricsF(self.font())
        x, y, h = 6.0, 3.0, metrics.height() + 4
        self.legend = []
        for i, (name, v, colour) in enumerate(lines):
            unit = "" if name in ("root_x", "root_y") else "°"
            text = (
                name if len(lines) > 1 else f"{name} {np.min(v):.0f}{unit} to {np.max(v):.0f}{unit}"
            )
            width = metrics.horizontalAdvance(text) + 18
            rest = len(lines) - i - 1

            def more(n: int) -> float:  # the chip that counts n names left out
                return metrics.horizontalAdvance(f"+{n}") + 12 if n else 0.0

            if x + width + more(rest) > self.width() - 4:
                chip = QRectF(x, y, more(rest + 1), h)
                self._chip(painter, chip, f"+{rest + 1}", QColor(90, 95, 105))
                return
            box = QRectF(x, y, width, h)
            self._chip(painter, box, text, colour.darker(130))
            painter.setBrush(colour)
            painter.drawRect(QRectF(x + 4, y + h / 2 - 1.5, 8, 3))
            self.legend.append(name)
            x += width + 4

    def _chip(self, painter: QPainter, box: QRectF, text: str, colour: QColor) -> None:
        painter.setPen(Qt.PenStyle.NoPen)
        painter.setBrush(QColor(255, 255, 255, 225))
        painter.drawRoundedRect(box, 3, 3)
        painter.setPen(colour)
        left = 15 if box.width() > 30 and not text.startswith("+") else 0
        flags = Qt.AlignmentFlag.AlignVCenter | (
            Qt.AlignmentFlag.AlignLeft if left else Qt.AlignmentFlag.AlignHCenter
        )
        painter.drawText(box.adjusted(left, 0, 0, 0), flags, text)

    def top(self) -> float:
        """Where the curves start: under the legend's line (so that it covers none)."""
        return 3.0 + QFontMetricsF(self.font()).height() + 4 + 3

    def to_y(self, value: float, lo: float, rng: float) -> float:
        """A value's height on the strip, its line scaled from ``lo`` over ``rng``."""
        top, bottom = self.top(), self.height() - 4
        return bottom - (bottom - top) * (value - lo) / rng

    def curve_at(self, x: float, y: float) -> tuple[str, float, float] | None:
        """The curve drawn nearest the point (within 8 pixels): its name, its time and value
        there; None off the curves."""
        data = self.curves()
        lines = self.shown(data) if data else []
        if not lines:
            return None
        t = data["t"]
        i = int(np.clip(round(x / max(self.width(), 1) * (len(t) - 1)), 0, len(t) - 1))
        best: tuple[float, str, float] | None = None
        for name, v, _ in lines:
            lo, hi = float(np.min(v)), float(np.max(v))
            at = self.to_y(float(v[i]), lo, max(hi - lo, 1e-6))
            if abs(at - y) <= 8 and (best is None or abs(at - y) < best[0]):
                best = (abs(at - y), name, float(v[i]))
        return None if best is None else (best[1], float(t[i]), best[2])

    def mouseMoveEvent(self, e: QMouseEvent) -> None:
        p = e.position()
        found = self.curve_at(p.x(), p.y())
        if found is None:
            QToolTip.hideText()
            return
        name, t, value = found
        unit = "" if name in ("root_x", "root_y") else "°"
        QToolTip.showText(e.globalPosition().toPoint(), f"{name}: {value:.1f}{unit} at {t:.2f} s")
