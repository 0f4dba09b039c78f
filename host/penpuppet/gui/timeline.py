"""Time control at the bottom: record, play, pause, the slider, the layers and their curves.

The slider advances while playing or recording; dragging it scrubs (the composed show plays at
the slider, so the right moment can be found). Recording starts at the slider: dragged back,
the new take is composed with what is there (earlier layers play meanwhile); left at the end,
it appends. The layer list sets each layer's mask, mode, weight, mute and solo; the selected
layer's joint-angle curves are drawn under it.
"""

from __future__ import annotations

from typing import cast

import numpy as np
from PySide6.QtCore import QPointF, Qt, Signal
from PySide6.QtGui import QColor, QPainter, QPen, QPixmap, QPolygonF
from PySide6.QtWidgets import (
    QAbstractItemView,
    QCheckBox,
    QComboBox,
    QDoubleSpinBox,
    QHBoxLayout,
    QLabel,
    QLineEdit,
    QPushButton,
    QSlider,
    QTableWidget,
    QTableWidgetItem,
    QVBoxLayout,
    QWidget,
)

from penpuppet.gui.session import Session
from penpuppet.perform.layers import MODES

STEPS = 10000  # slider resolution
COLOURS = [QColor(c) for c in ("#3a6ee8", "#e8743a", "#2fa36b", "#c2417f", "#8a63d2", "#c9a227")]


class Curves(QWidget):
    """The selected layer's channels over the show, one line each, with the playhead."""

    def __init__(self, session: Session, parent: QWidget | None = None) -> None:
        super().__init__(parent)
        self.session = session
        self.setMinimumHeight(70)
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

    def paintEvent(self, event) -> None:
        """The curves come from a picture drawn once per change of the data or the size; each
        frame adds only the playhead."""
        data = self.curves()
        key = (id(data), self.width(), self.height(), self.devicePixelRatioF())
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
        if data:
            t = data["t"]
            span = max(float(t[-1]), 1e-6)
            for i, v in enumerate(v for k, v in data.items() if k != "t"):
                lo, hi = float(np.min(v)), float(np.max(v))
                rng = max(hi - lo, 1e-6)
                pts = QPolygonF(
                    [
                        QPointF(w * float(x) / span, h - 4 - (h - 8) * (float(y) - lo) / rng)
                        for x, y in zip(t, v, strict=True)
                    ]
                )
                painter.setPen(QPen(COLOURS[i % len(COLOURS)], 1.5))
                painter.drawPolyline(pts)
        else:
            painter.setPen(QColor(140, 140, 150))
            painter.drawText(self.rect(), Qt.AlignmentFlag.AlignCenter, "no take in this layer yet")
        painter.end()
        return picture


class Timeline(QWidget):
    changed = Signal()
    message = Signal(str)

    def __init__(self, session: Session, parent: QWidget | None = None) -> None:
        super().__init__(parent)
        self.session = session
        self.record = QPushButton("● Record")
        self.record.setCheckable(True)
        self.play = QPushButton("▶ Play")
        self.pause = QPushButton("❚❚ Pause")
        self.slider = QSlider(Qt.Orientation.Horizontal)
        self.slider.setRange(0, STEPS)
        self.time_label = QLabel("0.00 s")
        self.time_label.setMinimumWidth(160)
        self.layers = QTableWidget(0, 6)
        self.layers.setHorizontalHeaderLabels(["layer", "mask", "mode", "weight", "mute", "solo"])
        self.layers.setSelectionBehavior(QAbstractItemView.SelectionBehavior.SelectRows)
        self.layers.setSelectionMode(QAbstractItemView.SelectionMode.SingleSelection)
        self.layers.verticalHeader().setVisible(False)
        self.layers.verticalHeader().setDefaultSectionSize(30)
        self.layers.setMaximumHeight(130)
        self.add_layer = QPushButton("+ Layer")
        self.remove_layer = QPushButton("- Layer")
        self.remove_layer.setToolTip("remove the selected layer and its takes (undo: back)")
        self.curves = Curves(session)
        row = QHBoxLayout()
        for w in (self.record, self.play, self.pause):
            row.addWidget(w)
        row.addWidget(self.slider, 1)
        row.addWidget(self.time_label)
        layers_row = QHBoxLayout()
        layers_row.addWidget(self.layers, 1)
        buttons = QVBoxLayout()
        buttons.addWidget(self.add_layer)
        buttons.addWidget(self.remove_layer)
        buttons.addStretch(1)
        layers_row.addLayout(buttons)
        box = QVBoxLayout(self)
        box.setContentsMargins(6, 2, 6, 6)
        box.addLayout(row)
        box.addLayout(layers_row)
        box.addWidget(self.curves)
        self._scale = 1.0  # seconds the slider spans
        self._names: list[str] | None = None  # the layers the table lists
        self._filling = False
        self._said_layer = False  # the layer being recorded into was told
        self.record.toggled.connect(self._on_record)
        self.play.clicked.connect(self._on_play)
        self.pause.clicked.connect(self._on_pause)
        self.record.setToolTip("record from the slider: perform on the panel, or drag a joint (R)")
        self.play.setToolTip("play from the slider (Space)")
        self.pause.setToolTip("pause (Space); a recording ends")
        self.slider.sliderMoved.connect(self._on_scrub)
        self.slider.sliderPressed.connect(lambda: self._on_scrub(self.slider.value()))
        self.layers.itemSelectionChanged.connect(self._on_select)
        self.add_layer.clicked.connect(self._on_add_layer)
        self.remove_layer.clicked.connect(self._on_remove_layer)
        self.refresh()

    # -- transport -----------------------------------------------------------------------------

    def _on_record(self, on: bool) -> None:
        s = self.session
        if on and s.recording is None:
            before = s.mode
            try:
                s.mode = "perform"
                s.start_recording()
            except ValueError as e:
                s.mode = before
                self.message.emit(str(e))
                self.record.setChecked(False)
                return
            self._said_layer = False
            self.message.emit(
                "armed: the take starts with the first stroke on the panel or the first joint "
                "dragged (R ends it)"
            )
        elif not on and s.recording is not None:
            take = s.stop_recording()
            self.message.emit(
                f"a {take.end - take.start:.2f} s take in layer {s.layer_name!r}"
                if take
                else "nothing was performed: no take"
            )
        self.changed.emit()

    def _on_play(self) -> None:
        s = self.session
        s.mode = "perform"
        if s.transport.position(s.clock()) >= s.transport.end:
            s.seek(0.0)
        s.play()
        self.changed.emit()

    def _on_pause(self) -> None:
        if self.session.recording is not None:
            self.record.setChecked(False)
        self.session.pause()
        self.changed.emit()

    def _on_scrub(self, value: int) -> None:
        s = self.session
        s.mode = "perform"
        s.seek(value / STEPS * self._scale)
        self.changed.emit()

    # -- layers --------------------------------------------------------------------------------

    def _on_select(self) -> None:
        if self._filling:
            return
        rows = self.layers.selectionModel().selectedRows()
        if rows:
            item = self.layers.item(rows[0].row(), 0)
            if item is not None:
                self.session.layer_name = item.text()
                self.changed.emit()

    def _on_add_layer(self) -> None:
        name = self.session.add_layer()
        self.message.emit(f"layer {name!r}: set its mask, then record")
        self.changed.emit()

    def _on_remove_layer(self) -> None:
        s = self.session
        if s.recording is not None:
            self.message.emit("end the recording first")
            return
        name = s.layer_name
        if name in [x.name for x in s.state.layers]:
            s.remove_layer(name)
            self.message.emit(f"layer {name!r} removed (undo brings it back)")
            self.changed.emit()

    def _edit(self, name: str, **changes) -> None:
        try:
            self.session.set_layer(name, **changes)
        except ValueError as e:
            self.message.emit(str(e))
        self.changed.emit()

    def refresh(self) -> None:
        """Shows the session's layers: the editors are updated where they are when the same
        layers are listed (an editor in use keeps its focus), rebuilt when layers came or
        went."""
        s = self.session
        layers = s.state.layers
        self._filling = True
        if [layer.name for layer in layers] != self._names:
            self._rebuild(layers)
        for i, layer in enumerate(layers):
            cell = self.layers.cellWidget
            mask, mode = cast(QLineEdit, cell(i, 1)), cast(QComboBox, cell(i, 2))
            weight = cast(QDoubleSpinBox, cell(i, 3))
            mute, solo = (
                cast(QCheckBox, cell(i, 4)),
                cast(QCheckBox, cell(i, 5)),
            )  # as _rebuild made
            text = ", ".join(sorted(layer.mask)) if layer.mask else ""
            if not mask.hasFocus() and mask.text() != text:
                mask.setText(text)
            editors = (mode, weight, mute, solo)
            for editor in editors:
                editor.blockSignals(True)  # showing the value is not an edit
            mode.setCurrentText(layer.mode)
            weight.setValue(layer.weight)
            mute.setChecked(layer.mute)
            solo.setChecked(layer.solo)
            for editor in editors:
                editor.blockSignals(False)
            if layer.name == s.layer_name:
                self.layers.selectRow(i)
        self._filling = False
        self.tick()

    def _rebuild(self, layers) -> None:
        for row in range(self.layers.rowCount()):  # the old editors go now, not at idle
            for col in range(1, self.layers.columnCount()):
                old = self.layers.cellWidget(row, col)
                if old is not None:
                    old.hide()
                    old.deleteLater()
        self.layers.setRowCount(len(layers))
        self._names = [layer.name for layer in layers]
        for i, layer in enumerate(layers):
            item = QTableWidgetItem(layer.name)
            item.setFlags(item.flags() & ~Qt.ItemFlag.ItemIsEditable)
            self.layers.setItem(i, 0, item)
            mask = QLineEdit()
            mask.setPlaceholderText("every channel")
            mask.editingFinished.connect(
                lambda n=layer.name, w=mask: self._edit(
                    n, mask=[c.strip() for c in w.text().split(",") if c.strip()] or None
                )
            )
            self.layers.setCellWidget(i, 1, mask)
            mode = QComboBox()
            mode.addItems(MODES)
            mode.currentTextChanged.connect(lambda m, n=layer.name: self._edit(n, mode=m))
            self.layers.setCellWidget(i, 2, mode)
            weight = QDoubleSpinBox()
            weight.setRange(0.0, 1.0)
            weight.setSingleStep(0.1)
            weight.setKeyboardTracking(False)  # a value when typed out, not per keystroke
            weight.valueChanged.connect(lambda v, n=layer.name: self._edit(n, weight=v))
            self.layers.setCellWidget(i, 3, weight)
            for col, attr in ((4, "mute"), (5, "solo")):
                box = QCheckBox()
                box.toggled.connect(lambda on, n=layer.name, a=attr: self._edit(n, **{a: on}))
                self.layers.setCellWidget(i, col, box)
        self.layers.resizeColumnsToContents()

    def tick(self) -> None:
        """Follows the playhead (called by the window's frame timer)."""
        s = self.session
        t = s.time()
        duration = s.show.duration if s.show is not None else 0.0
        self._scale = max(duration, t, 1.0) * (1.1 if s.recording else 1.0)
        if not self.slider.isSliderDown():
            self.slider.blockSignals(True)
            self.slider.setValue(round(min(t / self._scale, 1.0) * STEPS))
            self.slider.blockSignals(False)
        rec, take = s.recording, s.take_time()
        if rec is not None and take is None:
            self.time_label.setText(f"● armed at {t:.2f} s")
        elif rec is not None and take is not None:
            self.time_label.setText(f"● REC {rec.layer}  {take:.2f} s")
            if not self._said_layer:  # the first stroke placed the take: say where
                self._said_layer = True
                self.message.emit(f"recording into layer {rec.layer!r} from {rec.start:.2f} s")
        else:
            state = "▶ " if s.transport.playing else ""
            self.time_label.setText(f"{state}{t:5.2f} / {duration:.2f} s")
        if self.record.isChecked() != (s.recording is not None):
            self.record.blockSignals(True)
            self.record.setChecked(s.recording is not None)
            self.record.blockSignals(False)
        self.curves.update()
