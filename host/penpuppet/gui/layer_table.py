"""The layer table on the timeline: a row per layer with its name (double-click to rename; its
colour beside it), mask, mode, weight, mute, solo, the key set it is performed with, and its
takes as clips (see ``clips``). A right-click on a row offers rename, colour, where its weight
comes from (the pen's pressure or tilt: a layer on the jaw whose weight is the pressure is a
mouth the pen's pressure opens), duplicate, move and remove; the timeline's buttons do the
same to the selected layer. The key set column also makes, renames and removes key sets.
Every change is one edit of the session (undoable).
"""

from __future__ import annotations

from typing import cast

from PySide6.QtCore import QSize, Qt, Signal
from PySide6.QtGui import QColor, QContextMenuEvent, QIcon, QPixmap
from PySide6.QtWidgets import (
    QAbstractItemView,
    QCheckBox,
    QComboBox,
    QDoubleSpinBox,
    QHeaderView,
    QInputDialog,
    QLineEdit,
    QMenu,
    QSizePolicy,
    QTableWidget,
    QTableWidgetItem,
    QWidget,
)

from penpuppet.gui import palette
from penpuppet.gui.clips import ClipRow, Rows
from penpuppet.gui.mask_picker import add_picker, chosen, pick, show_mask
from penpuppet.gui.session import Session
from penpuppet.perform.layers import MODES, channels

ROW = 30  # a layer row's height
ROWS_SHOWN = 2  # rows the table keeps room for, however small the window (it scrolls)
COLUMNS = ["layer", "mask", "mode", "weight", "mute", "solo", "panel", "takes"]
PANEL = 6  # the key set a layer is performed with
TAKES = 7  # the clips' column
NEW_PANEL = "new key set…"
RENAME_PANEL = "rename key set…"
REMOVE_PANEL = "remove key set"
PANEL_ACTIONS = (NEW_PANEL, RENAME_PANEL, REMOVE_PANEL)
# where a layer's weight comes from: its weight column, or times the pen's pressure or tilt as
# it was performed (a layer on the jaw whose weight is the pressure: pressing opens the mouth)
WEIGHTS = ((None, "its weight alone"), ("pressure", "pen pressure"), ("tilt", "pen tilt"))


def ask_text(parent: QWidget, title: str, label: str, text: str) -> str | None:
    """A line of text from the user (None: cancelled). Tests replace this function."""
    value, ok = QInputDialog.getText(parent, title, label, text=text)
    return value if ok else None


def swatch(colour: str) -> QIcon:
    """A square of the colour, the same in a selected row (not tinted by the selection)."""
    picture = QPixmap(12, 12)
    picture.fill(QColor(colour))
    icon = QIcon(picture)
    icon.addPixmap(picture, QIcon.Mode.Selected)
    return icon


class LayerTable(QTableWidget):
    changed = Signal()
    message = Signal(str)
    layer_chosen = Signal()  # the current layer changed here (the curves follow it)

    def __init__(self, session: Session, rows: Rows, parent: QWidget | None = None) -> None:
        super().__init__(0, len(COLUMNS), parent)
        self.session = session
        self.rows = rows  # what the clip rows ask of the timeline
        self.setHorizontalHeaderLabels(COLUMNS)
        self.setSelectionBehavior(QAbstractItemView.SelectionBehavior.SelectRows)
        self.setSelectionMode(QAbstractItemView.SelectionMode.SingleSelection)
        self.setEditTriggers(QAbstractItemView.EditTrigger.DoubleClicked)
        self.verticalHeader().setVisible(False)
        self.verticalHeader().setDefaultSectionSize(ROW)
        header = self.horizontalHeader()
        self.setMinimumHeight(header.sizeHint().height() + ROWS_SHOWN * ROW + 4)
        self.setMaximumHeight(header.sizeHint().height() + 5 * ROW + 4)
        self.setSizePolicy(QSizePolicy.Policy.Expanding, QSizePolicy.Policy.Maximum)
        self.names: list[str] | None = None  # the layers the table lists
        self.filling = False
        self.itemSelectionChanged.connect(self._on_select)
        self.itemChanged.connect(self._on_rename)

    def sizeHint(self) -> QSize:
        """Room for its rows (two at least, five at most: it scrolls), so that a tall window
        gives the curves under it the rest."""
        rows = max(ROWS_SHOWN, min(self.rowCount(), 5))
        return QSize(
            super().sizeHint().width(), self.horizontalHeader().sizeHint().height() + rows * ROW + 4
        )

    # -- the layers ----------------------------------------------------------------------------

    def _free(self) -> bool:
        if self.session.recording is not None:
            self.message.emit("end the recording first")
            return False
        return self.session.layer_name in [x.name for x in self.session.state.layers]

    def add_layer(self) -> None:
        name = self.session.add_layer()
        self.message.emit(f"layer {name!r}: set its mask, then record")
        self.changed.emit()

    def remove_layer(self) -> None:
        s = self.session
        if self._free():
            name = s.layer_name
            s.remove_layer(name)
            self.message.emit(f"layer {name!r} removed (undo brings it back)")
            self.changed.emit()

    def duplicate_layer(self) -> None:
        s = self.session
        if self._free():
            name = s.duplicate_layer(s.layer_name)
            self.message.emit(f"layer {name!r}: a copy, its takes too (mute one to compare)")
            self.changed.emit()

    def move_layer(self, by: int) -> None:
        s = self.session
        if self._free() and s.move_layer(s.layer_name, by):
            self.changed.emit()

    def rename_layer(self) -> None:
        """Starts editing the current layer's name in place (as a double-click does)."""
        if self._free() and self.names is not None:
            item = self.item(self.names.index(self.session.layer_name), 0)
            if item is not None:
                self.editItem(item)

    def set_colour(self, name: str, colour: str | None) -> None:
        """A layer's colour (None: the palette's by its place), one edit."""
        self.edit_layer(name, colour=colour)
        shown = next((n for n, c in palette.LAYER_COLOURS if c == colour), colour)
        self.message.emit(f"layer {name!r} is drawn in {shown or 'the colour of its place'}")

    def contextMenuEvent(self, e: QContextMenuEvent) -> None:
        row = self.rowAt(e.pos().y())
        if row < 0 or self.names is None or row >= len(self.names):
            return
        self.selectRow(row)  # the current layer: what the entries act on
        self.menu_for(self.names[row]).exec(e.globalPos())

    def menu_for(self, name: str) -> QMenu:
        """The right-click menu of a layer's row."""
        menu = QMenu(self)
        menu.addAction("Rename", self.rename_layer)
        colours = menu.addMenu("Colour")
        places = [x.name for x in self.session.state.layers]
        auto = palette.layer_colour(None, places.index(name))
        colours.addAction(swatch(auto), "By its place", lambda: self.set_colour(name, None))
        for label, colour in palette.LAYER_COLOURS:
            colours.addAction(swatch(colour), label, lambda c=colour: self.set_colour(name, c))
        weights = menu.addMenu("Weight from")  # the pen's pressure (or tilt) performs it
        now = self.session.layer(name).weight_from
        for source, label in WEIGHTS:

            def weigh(_: bool = False, source: str | None = source) -> None:
                self.edit_layer(name, weight_from=source)

            a = weights.addAction(label, weigh)
            a.setCheckable(True)
            a.setChecked(source == now)
        menu.addAction("Duplicate", self.duplicate_layer)
        menu.addAction("Move up (earlier)", lambda: self.move_layer(-1))
        menu.addAction("Move down (later)", lambda: self.move_layer(1))
        menu.addSeparator()
        menu.addAction("Remove", self.remove_layer)
        return menu

    def _on_select(self) -> None:
        if self.filling:
            return
        rows = self.selectionModel().selectedRows()
        if rows:
            item = self.item(rows[0].row(), 0)
            if item is not None:
                self.session.layer_name = item.text()
                self.layer_chosen.emit()
                self.changed.emit()

    def _on_rename(self, item: QTableWidgetItem) -> None:
        if self.filling or item.column() != 0 or self.names is None:
            return
        old, new = self.names[item.row()], item.text().strip()
        if new == old:
            return
        try:
            self.session.rename_layer(old, new)  # (the table is rebuilt: the item goes)
        except ValueError as e:
            self.message.emit(str(e))
            self.filling = True
            item.setText(old)
            self.filling = False
            return
        self.message.emit(f"layer {old!r} is {new!r} now")
        self.changed.emit()

    def pick_mask(self, name: str, field: QLineEdit, picked: str | None = None) -> None:
        """The mask from the list (``picked``: the entry clicked; by default, asked)."""
        rig, mask = self.session.rig or self.session.state.basis, self.session.layer(name).mask
        names = channels(rig) if rig is not None else []
        if names and (picked := picked or pick(self, field, names, mask)) is not None:
            self.edit_layer(name, mask=chosen(mask, picked, names))

    def edit_layer(self, name: str, **changes) -> None:
        try:
            self.session.set_layer(name, **changes)
        except ValueError as e:
            self.message.emit(str(e))
        self.changed.emit()

    def _on_lane(self) -> None:
        """A clip row was used: its layer is the current one."""
        s = self.session
        if s.layer_name in (self.names or []):
            self.filling = True
            self.selectRow((self.names or []).index(s.layer_name))
            self.filling = False
            self.layer_chosen.emit()
        self.changed.emit()

    # -- key sets ------------------------------------------------------------------------------

    def _on_panel(self, layer: str, box: QComboBox) -> None:
        s = self.session
        if s.recording is not None:
            self.message.emit("end the recording first")
            self.refresh()
            return
        s.layer_name = layer
        picked = box.currentText()
        if picked == NEW_PANEL:
            name = s.add_key_set()
            self.message.emit(
                f"key set {name!r} for layer {layer!r}: pose, then click blocks to bind"
            )
        elif picked == RENAME_PANEL:
            self.rename_key_set()
        elif picked == REMOVE_PANEL:
            self.remove_key_set()
        else:
            try:
                s.choose_key_set(picked)
            except ValueError as e:  # (undone since the list was filled)
                self.message.emit(str(e))
            else:
                self.message.emit(f"layer {layer!r} is performed with key set {picked!r}")
        self.refresh()
        self.changed.emit()

    def rename_key_set(self) -> None:
        """Renames the panel's key set (the current layer's), asking for the name."""
        s = self.session
        old = s.key_set_name
        if s.recording is not None or old not in [k.name for k in s.state.key_sets]:
            self.message.emit("end the recording first" if s.recording else "bind a key first")
            return
        new = ask_text(self, "Rename key set", f"a new name for key set {old!r}:", old)
        if new is None:
            return
        try:
            s.rename_key_set(old, new)
        except ValueError as e:
            self.message.emit(str(e))
            return
        if new.strip() != old:
            self.message.emit(f"key set {old!r} is {new.strip()!r} now, in its takes too")
        self.changed.emit()

    def remove_key_set(self) -> None:
        """Removes the panel's key set, or says why it cannot go."""
        s = self.session
        name = s.key_set_name
        if s.recording is not None:
            self.message.emit("end the recording first")
            return
        try:
            s.remove_key_set(name)
        except ValueError as e:
            self.message.emit(f"key set {name!r} stays: {e}")
            return
        self.message.emit(f"key set {name!r} removed (undo brings it back)")
        self.changed.emit()

    # -- showing the session -------------------------------------------------------------------

    def refresh(self) -> None:
        """Shows the session's layers: the editors are updated where they are when the same
        layers are listed (an editor in use keeps its focus), rebuilt when layers came or
        went."""
        s = self.session
        layers = s.state.layers
        was, self.filling = self.filling, True
        if [layer.name for layer in layers] != self.names:
            self._rebuild(layers)
        for i, layer in enumerate(layers):
            cell = self.cellWidget
            mask, mode = cast(QLineEdit, cell(i, 1)), cast(QComboBox, cell(i, 2))
            weight = cast(QDoubleSpinBox, cell(i, 3))
            mute, solo = cast(QCheckBox, cell(i, 4)), cast(QCheckBox, cell(i, 5))
            show_mask(mask, layer.mask)
            colour = palette.layer_colour(layer.colour, i)
            item = self.item(i, 0)
            if item is not None and item.data(Qt.ItemDataRole.UserRole) != colour:
                item.setData(Qt.ItemDataRole.UserRole, colour)
                item.setIcon(swatch(colour))
            panel = cast(QComboBox, cell(i, PANEL))
            sets = [k.name for k in s.state.key_sets]
            if [panel.itemText(j) for j in range(panel.count())] != [*sets, "", *PANEL_ACTIONS]:
                panel.blockSignals(True)
                panel.clear()
                panel.addItems([*sets, *PANEL_ACTIONS])
                panel.insertSeparator(len(sets))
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
                self.selectRow(i)
        self.filling = was

    def _rebuild(self, layers) -> None:
        for row in range(self.rowCount()):  # the old editors go now, not at idle
            for col in range(1, self.columnCount()):
                old = self.cellWidget(row, col)
                if old is not None:
                    old.hide()
                    old.deleteLater()
        self.setRowCount(len(layers))
        self.names = [layer.name for layer in layers]
        for i, layer in enumerate(layers):
            item = QTableWidgetItem(layer.name)
            item.setToolTip("double-click to rename; right-click: colour, duplicate, move, remove")
            colour = palette.layer_colour(layer.colour, i)
            item.setData(Qt.ItemDataRole.UserRole, colour)
            item.setIcon(swatch(colour))  # (before the columns take their widths)
            self.setItem(i, 0, item)
            panel = QComboBox()
            panel.setToolTip(
                "the key set this layer is performed with (the panel shows it); "
                "below: a new one, or rename or remove this one"
            )
            panel.activated.connect(lambda _, n=layer.name, w=panel: self._on_panel(n, w))
            self.setCellWidget(i, PANEL, panel)
            lane = ClipRow(self.session, layer.name, self.rows)
            lane.changed.connect(self._on_lane)
            lane.message.connect(self.message)
            self.setCellWidget(i, TAKES, lane)
            mask = QLineEdit()
            mask.setPlaceholderText("every channel")
            mask.editingFinished.connect(
                lambda n=layer.name, w=mask: self.edit_layer(
                    n, mask=[c.strip() for c in w.text().split(",") if c.strip()] or None
                )
            )
            add_picker(mask, lambda n=layer.name, w=mask: self.pick_mask(n, w))  # type: ignore[misc]
            self.setCellWidget(i, 1, mask)
            mode = QComboBox()
            mode.addItems(MODES)
            mode.currentTextChanged.connect(lambda m, n=layer.name: self.edit_layer(n, mode=m))
            self.setCellWidget(i, 2, mode)
            weight = QDoubleSpinBox()
            weight.setRange(0.0, 1.0)
            weight.setSingleStep(0.1)
            weight.setKeyboardTracking(False)  # a value when typed out, not per keystroke
            weight.valueChanged.connect(lambda v, n=layer.name: self.edit_layer(n, weight=v))
            self.setCellWidget(i, 3, weight)
            for col, attr in ((4, "mute"), (5, "solo")):
                box = QCheckBox()
                box.toggled.connect(lambda on, n=layer.name, a=attr: self.edit_layer(n, **{a: on}))
                self.setCellWidget(i, col, box)
        self.resizeColumnsToContents()
        self.horizontalHeader().setSectionResizeMode(TAKES, QHeaderView.ResizeMode.Stretch)
        self.updateGeometry()  # (its size follows its rows)

    def update_lanes(self) -> None:
        for row in range(self.rowCount()):
            lane = self.cellWidget(row, TAKES)
            if lane is not None:
                lane.update()
