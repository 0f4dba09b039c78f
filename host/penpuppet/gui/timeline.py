"""Time control at the bottom: record, play, pause, the slider, loop and speed, the layers with
their takes as clips, and the selected layer's curves.

The slider advances while playing or recording; dragging it scrubs (the composed show plays at
the slider, so the right moment can be found). Recording starts at the slider: dragged back,
the new take is composed with what is there (earlier layers play meanwhile); left at the end,
it appends. Loop plays the marked range over and over (marked by dragging on an empty part of a
layer's row; the selected clip, or the whole show, when none is marked), at the speed chosen.
The layer table sets each layer's name (double-click it), mask, mode, weight, mute and solo, and
shows its takes as clips (see ``clips``); the buttons beside it add, remove, duplicate and
reorder layers. The selected layer's curves are drawn under it (see ``curves``).
"""

from __future__ import annotations

from typing import cast

from PySide6.QtCore import Qt, Signal
from PySide6.QtWidgets import (
    QAbstractItemView,
    QCheckBox,
    QComboBox,
    QDoubleSpinBox,
    QGridLayout,
    QHBoxLayout,
    QHeaderView,
    QLabel,
    QLineEdit,
    QPushButton,
    QSlider,
    QTableWidget,
    QTableWidgetItem,
    QVBoxLayout,
    QWidget,
)

from penpuppet.gui.arrange import Clip
from penpuppet.gui.clips import ClipRow
from penpuppet.gui.curves import ALL, Curves
from penpuppet.gui.mask_picker import add_picker, chosen, pick, show_mask
from penpuppet.gui.session import Session
from penpuppet.perform.layers import MODES, channels

STEPS = 10000  # slider resolution
SPEEDS = ("0.25x", "0.5x", "1x", "1.5x", "2x")
ROW = 30  # a layer row's height
ROWS_SHOWN = 2  # rows the table keeps room for, however small the window (it scrolls)
COLUMNS = ["layer", "mask", "mode", "weight", "mute", "solo", "panel", "takes"]
PANEL = 6  # the key set a layer is performed with
TAKES = 7  # the clips' column
NEW_PANEL = "new panel..."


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
        self.loop = QCheckBox("Loop")
        self.speed = QComboBox()
        self.speed.addItems(SPEEDS)
        self.speed.setCurrentText("1x")
        self.slider = QSlider(Qt.Orientation.Horizontal)
        self.slider.setRange(0, STEPS)
        self.time_label = QLabel("0.00 s")
        self.time_label.setMinimumWidth(160)
        self.layers = QTableWidget(0, len(COLUMNS))
        self.layers.setHorizontalHeaderLabels(COLUMNS)
        self.layers.setSelectionBehavior(QAbstractItemView.SelectionBehavior.SelectRows)
        self.layers.setSelectionMode(QAbstractItemView.SelectionMode.SingleSelection)
        self.layers.setEditTriggers(QAbstractItemView.EditTrigger.DoubleClicked)
        self.layers.verticalHeader().setVisible(False)
        self.layers.verticalHeader().setDefaultSectionSize(ROW)
        header = self.layers.horizontalHeader()
        self.layers.setMinimumHeight(header.sizeHint().height() + ROWS_SHOWN * ROW + 4)
        self.layers.setMaximumHeight(header.sizeHint().height() + 5 * ROW + 4)
        self.add_layer = QPushButton("+ Layer")
        self.remove_layer = QPushButton("- Layer")
        self.duplicate_layer = QPushButton("Duplicate")
        self.layer_up = QPushButton("Up")
        self.layer_down = QPushButton("Down")
        self.channel = QComboBox()
        self.channel.setToolTip("the channel the curves below show")
        self.curves = Curves(session)
        row = QHBoxLayout()
        for w in (self.record, self.play, self.pause):
            row.addWidget(w)
        row.addWidget(self.slider, 1)
        row.addWidget(self.time_label)
        row.addWidget(self.loop)
        row.addWidget(self.speed)
        layers_row = QHBoxLayout()
        layers_row.addWidget(self.layers, 1)
        buttons = QGridLayout()
        buttons.addWidget(self.add_layer, 0, 0)
        buttons.addWidget(self.remove_layer, 0, 1)
        buttons.addWidget(self.duplicate_layer, 1, 0)
        ups = QHBoxLayout()
        ups.addWidget(self.layer_up)
        ups.addWidget(self.layer_down)
        buttons.addLayout(ups, 1, 1)
        buttons.addWidget(QLabel("curves:"), 2, 0)
        buttons.addWidget(self.channel, 2, 1)
        buttons.setRowStretch(3, 1)
        layers_row.addLayout(buttons)
        box = QVBoxLayout(self)
        box.setContentsMargins(6, 2, 6, 6)
        box.addLayout(row)
        box.addLayout(layers_row)
        box.addWidget(self.curves)
        self._scale = 1.0  # seconds the slider and the clip rows span
        self._held: float | None = None  # the span held while a clip is dragged
        self.selected: Clip | None = None  # the clip selected on the rows
        self._names: list[str] | None = None  # the layers the table lists
        self._filling = False
        self._said_layer = False  # the layer being recorded into was told
        self._key_sets_seen = session.state.key_sets
        self.record.toggled.connect(self._on_record)
        self.play.clicked.connect(self._on_play)
        self.pause.clicked.connect(self._on_pause)
        self.loop.toggled.connect(self._on_loop)
        self.speed.currentTextChanged.connect(self._on_speed)
        self.record.setToolTip("record from the slider: perform on the panel, or drag a joint (R)")
        self.play.setToolTip("play from the slider (Space)")
        self.pause.setToolTip("pause (Space); a recording ends")
        self.loop.setToolTip(
            "play the loop range over and over: drag on an empty part of a layer's row to mark "
            "it (else the selected clip, or the whole show)"
        )
        self.speed.setToolTip("playback speed (a take is recorded in real time)")
        self.add_layer.setToolTip("a new layer on top")
        self.remove_layer.setToolTip("remove the selected layer and its takes (undo: back)")
        self.duplicate_layer.setToolTip("a copy of the selected layer, its takes too")
        self.layer_up.setToolTip("move the selected layer earlier (under the others)")
        self.layer_down.setToolTip("move the selected layer later (over the others)")
        self.slider.sliderMoved.connect(self._on_scrub)
        self.slider.sliderPressed.connect(lambda: self._on_scrub(self.slider.value()))
        self.layers.itemSelectionChanged.connect(self._on_select)
        self.layers.itemChanged.connect(self._on_rename)
        self.add_layer.clicked.connect(self._on_add_layer)
        self.remove_layer.clicked.connect(self._on_remove_layer)
        self.duplicate_layer.clicked.connect(self._on_duplicate)
        self.layer_up.clicked.connect(lambda: self._on_move_layer(-1))
        self.layer_down.clicked.connect(lambda: self._on_move_layer(1))
        self.channel.currentTextChanged.connect(self._on_channel)
        self.refresh()

    # -- the clip rows -------------------------------------------------------------------------

    def span(self) -> float:
        """The seconds the clip rows span (as the slider does), held still during a drag."""
        return self._held if self._held is not None else self._scale

    def hold_span(self, on: bool) -> None:
        self._held = self._scale if on else None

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
            s.seek(s.transport.loop[0] if s.transport.loop else 0.0)
        s.play()
        self.changed.emit()

    def _on_loop(self, on: bool) -> None:
        s = self.session
        if not on:
            s.set_loop(None)
        elif s.loop is None:
            span = None
            if self.selected is not None:
                take = s.take(self.selected)
                span = (take.start, take.end)
            elif s.show is not None and s.show.duration > 0:
                span = (0.0, s.show.duration)
            if span is None or not span[0] < span[1]:
                self.message.emit("nothing to loop yet: record a take first")
                self.loop.setChecked(False)
                return
            s.set_loop(span)
            self.message.emit(f"loop {span[0]:.2f} to {span[1]:.2f} s")
        self.changed.emit()

    def _on_speed(self, text: str) -> None:
        self.session.set_speed(float(text.rstrip("x")))
        self.message.emit(f"playing at {text} speed")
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
                self._filling = True
                self._fill_channels()  # the new layer's channels
                self._filling = False
                self.changed.emit()

    def _on_rename(self, item: QTableWidgetItem) -> None:
        if self._filling or item.column() != 0 or self._names is None:
            return
        old, new = self._names[item.row()], item.text().strip()
        if new == old:
            return
        try:
            self.session.rename_layer(old, new)  # (the table is rebuilt: the item goes)
        except ValueError as e:
            self.message.emit(str(e))
            self._filling = True
            item.setText(old)
            self._filling = False
            return
        self.message.emit(f"layer {old!r} is {new!r} now")
        self.changed.emit()

    def _on_duplicate(self) -> None:
        s = self.session
        if s.recording is None and s.layer_name in [x.name for x in s.state.layers]:
            name = s.duplicate_layer(s.layer_name)
            self.message.emit(f"layer {name!r}: a copy, its takes too (mute one to compare)")
            self.changed.emit()

    def _on_move_layer(self, by: int) -> None:
        s = self.session
        names = [x.name for x in s.state.layers]
        if s.recording is None and s.layer_name in names and s.move_layer(s.layer_name, by):
            self.changed.emit()

    def _on_panel(self, layer: str, box: QComboBox) -> None:
        s = self.session
        if s.recording is not None:
            self.message.emit("end the recording first")
            self.refresh()
            return
        s.layer_name = layer
        if box.currentText() == NEW_PANEL:
            name = s.add_key_set()
            self.message.emit(
                f"key set {name!r} for layer {layer!r}: pose, then click blocks to bind"
            )
        else:
            try:
                s.choose_key_set(box.currentText())
            except ValueError as e:  # (undone since the list was filled)
                self.message.emit(str(e))
            else:
                self.message.emit(
                    f"layer {layer!r} is performed with key set {box.currentText()!r}"
                )
        self.refresh()
        self.changed.emit()

    def _on_channel(self, text: str) -> None:
        if not self._filling and text:
            self.curves.channel = text
            self.curves.update()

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

    def pick_mask(self, name: str, field: QLineEdit, picked: str | None = None) -> None:
        """The mask from the list (``picked``: the entry clicked; by default, asked)."""
        rig, mask = self.session.rig or self.session.state.basis, self.session.layer(name).mask
        names = channels(rig) if rig is not None else []
        if names and (picked := picked or pick(self, field, names, mask)) is not None:
            self._edit(name, mask=chosen(mask, picked, names))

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
            show_mask(mask, layer.mask)
            panel = cast(QComboBox, cell(i, PANEL))
            names = [k.name for k in s.state.key_sets] + [NEW_PANEL]
            if [panel.itemText(j) for j in range(panel.count())] != names:
                panel.blockSignals(True)
                panel.clear()
                panel.addItems(names)
                panel.blockSignals(False)
            used = s.key_set_name if layer.name == s.layer_name else s.key_set_of(layer.name)
            editors = (mode, weight, mute, solo, panel)
            for editor in editors:
                editor.blockSignals(True)  # showing the value is not an edit
            mode.setCurrentText(layer.mode)
            weight.setValue(layer.weight)
            mute.setChecked(layer.mute)
            solo.setChecked(layer.solo)
            panel.setCurrentText(used or s.key_set_name)
            for editor in editors:
                editor.blockSignals(False)
            if layer.name == s.layer_name:
                self.layers.selectRow(i)
        self._fill_channels()
        if self.selected is not None:
            try:
                s.take(self.selected)
            except KeyError:
                self.selected = None  # undone, or removed
        self._filling = False
        self.tick()

    def _fill_channels(self) -> None:
        """The curves' channel picker: every channel the selected layer drives."""
        s = self.session
        rig = s.rig or s.state.basis
        try:
            mask = s.layer().mask
        except KeyError:
            mask = None
        names = [ALL] + [c for c in channels(rig) if mask is None or c in mask] if rig else [ALL]
        if [self.channel.itemText(i) for i in range(self.channel.count())] != names:
            self.channel.clear()
            self.channel.addItems(names)
        if self.curves.channel not in names:
            self.curves.channel = ALL
        self.channel.setCurrentText(self.curves.channel)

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
            item.setToolTip("double-click to rename")
            self.layers.setItem(i, 0, item)
            panel = QComboBox()
            panel.setToolTip("the key set this layer is performed with (the panel shows it)")
            panel.activated.connect(lambda _, n=layer.name, w=panel: self._on_panel(n, w))
            self.layers.setCellWidget(i, PANEL, panel)
            lane = ClipRow(self.session, layer.name, self)
            lane.changed.connect(self._on_lane)
            lane.message.connect(self.message)
            self.layers.setCellWidget(i, TAKES, lane)
            mask = QLineEdit()
            mask.setPlaceholderText("every channel")
            mask.editingFinished.connect(
                lambda n=layer.name, w=mask: self._edit(
                    n, mask=[c.strip() for c in w.text().split(",") if c.strip()] or None
                )
            )
            add_picker(mask, lambda n=layer.name, w=mask: self.pick_mask(n, w))  # type: ignore[misc]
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
        header = self.layers.horizontalHeader()
        header.setSectionResizeMode(TAKES, QHeaderView.ResizeMode.Stretch)

    def _on_lane(self) -> None:
        """A clip row was used: its layer is the current one."""
        s = self.session
        if s.layer_name in (self._names or []):
            self._filling = True
            self.layers.selectRow((self._names or []).index(s.layer_name))
            self._fill_channels()
            self._filling = False
        self.changed.emit()

    def tick(self) -> None:
        """Follows the playhead (called by the window's frame timer), and the key sets."""
        s = self.session
        if s.state.key_sets is not self._key_sets_seen:  # made, or undone: the panel column
            self._key_sets_seen = s.state.key_sets
            self.refresh()
            return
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
        if self.loop.isChecked() != (s.loop is not None):
            self.loop.blockSignals(True)
            self.loop.setChecked(s.loop is not None)
            self.loop.blockSignals(False)
        for row in range(self.layers.rowCount()):
            lane = self.layers.cellWidget(row, TAKES)
            if lane is not None:
                lane.update()
        if self.record.isChecked() != (s.recording is not None):
            self.record.blockSignals(True)
            self.record.setChecked(s.recording is not None)
            self.record.blockSignals(False)
        self.curves.update()
