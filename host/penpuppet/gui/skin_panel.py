"""Skinning (the paper's users asked for it): an image on the bone that ends at the selected
joint, with its offset, rotation, scale and draw order (the canvas's handles edit the same).
Images are PNG or SVG; saving the show copies them beside it and names them by relative paths."""

from __future__ import annotations

from PySide6.QtCore import Signal
from PySide6.QtWidgets import (
    QDoubleSpinBox,
    QFileDialog,
    QFormLayout,
    QHBoxLayout,
    QLabel,
    QPushButton,
    QSpinBox,
    QVBoxLayout,
    QWidget,
)

from penpuppet.gui.session import Session
from penpuppet.show.model import Skin

FIELDS = (  # attribute, label, range (the show file's), step, decimals
    ("offset_x", "along the bone", (-1e4, 1e4), 1.0, 3),
    ("offset_y", "across the bone", (-1e4, 1e4), 1.0, 3),
    ("rotation", "rotation (deg)", (-360.0, 360.0), 5.0, 2),
    ("scale", "scale (units/px)", (1e-6, 1e6), 0.01, 6),
)


def _shown_alike(have, shown, attr: str) -> bool:
    """Whether a skin's value is what its field shows (fields round to their decimals)."""
    if attr == "order":
        return have == shown
    decimals = {f[0]: f[4] for f in FIELDS}
    places = decimals["offset_x"] if attr.startswith("offset") else decimals[attr]
    pairs = zip(have, shown, strict=True) if isinstance(have, tuple) else [(have, shown)]
    return all(abs(a - b) <= 0.5 * 10**-places for a, b in pairs)


class SkinPanel(QWidget):
    changed = Signal()
    message = Signal(str)

    def __init__(self, session: Session, parent: QWidget | None = None) -> None:
        super().__init__(parent)
        self.session = session
        self.joint: str | None = None
        self._shown: Skin | None = None  # the skin the fields show
        self.title = QLabel("<b>Skin</b>: pick a joint")
        self.attach = QPushButton("Image…")
        self.attach.setToolTip("put a PNG or SVG on the bone that ends at the selected joint")
        self.remove = QPushButton("Remove")
        self.spins: dict[str, QDoubleSpinBox] = {}
        form = QFormLayout()
        for attr, label, (lo, hi), step, decimals in FIELDS:
            spin = QDoubleSpinBox()
            spin.setDecimals(decimals)
            spin.setRange(lo, hi)
            spin.setSingleStep(step)
            spin.editingFinished.connect(lambda a=attr: self._edit(a))
            self.spins[attr] = spin
            form.addRow(label, spin)
        self.order = QSpinBox()
        self.order.setRange(-999, 999)
        self.order.editingFinished.connect(lambda: self._edit("order"))
        form.addRow("draw order", self.order)
        row = QHBoxLayout()
        row.addWidget(self.attach)
        row.addWidget(self.remove)
        box = QVBoxLayout(self)
        box.setContentsMargins(0, 0, 0, 0)
        box.addWidget(self.title)
        box.addLayout(row)
        box.addLayout(form)
        handles = QLabel(
            "On the canvas: drag the square to move it, a corner to scale it, the round knob "
            "to turn it."
        )
        handles.setWordWrap(True)
        handles.setStyleSheet("color: #6e737d")  # a hint, not a warning
        box.addWidget(handles)
        self.attach.clicked.connect(self.choose_image)
        self.remove.clicked.connect(self._remove)
        self.show_joint(None)

    def refresh(self) -> None:
        """After an edit elsewhere: shows the skin again only if it changed (undo, say), so
        that a value being typed is not overwritten."""
        if self.joint is not None and self.session.skin_of(self.joint) is not self._shown:
            self.show_joint(self.joint)

    def show_joint(self, joint: str | None) -> None:
        s = self.session
        self.joint = joint
        bone = s.bone_of(joint) if joint else None
        skin = s.skin_of(joint) if bone and joint else None
        self._shown = skin
        self.title.setText(
            f"<b>Skin</b>: {bone[0]} - {bone[1]}" if bone else "<b>Skin</b>: pick a joint"
        )
        self.attach.setEnabled(bone is not None)
        self.remove.setEnabled(skin is not None)
        values = {}
        if skin is not None:
            values = {
                "offset_x": skin.offset[0],
                "offset_y": skin.offset[1],
                "rotation": skin.rotation,
                "scale": skin.scale,
            }
        for attr, spin in self.spins.items():
            spin.blockSignals(True)
            spin.setEnabled(skin is not None)
            spin.setValue(values.get(attr, 0.0))
            spin.blockSignals(False)
        self.order.blockSignals(True)
        self.order.setEnabled(skin is not None)
        self.order.setValue(skin.order if skin else 0)
        self.order.blockSignals(False)

    def choose_image(self) -> None:
        path, _ = QFileDialog.getOpenFileName(
            self, "An image for the bone", "", "Images (*.png *.svg)"
        )
        if path:
            self.attach_image(path)

    def attach_image(self, path: str) -> bool:
        if self.joint is None:
            return False
        from penpuppet.render import load_skin_image  # Pillow: only once a skin is chosen

        # the loader the canvas and the exports use (Qt's would follow an SVG's references)
        image, problem = load_skin_image(path)
        if image is None:
            self.message.emit(f"cannot read {path} as an image: {problem or 'unreadable'}")
            return False
        try:
            self.session.attach_skin(self.joint, path, image.size)
        except ValueError as e:
            self.message.emit(str(e))
            return False
        self.message.emit(f"{path} on the bone to {self.joint}; saving the show keeps a copy")
        self.show_joint(self.joint)
        self.changed.emit()
        return True

    def _edit(self, attr: str) -> None:
        joint = self.joint
        skin = self.session.skin_of(joint) if joint else None
        if joint is None or skin is None:
            return
        change: dict[str, object]
        if attr in ("offset_x", "offset_y"):
            change = {"offset": (self.spins["offset_x"].value(), self.spins["offset_y"].value())}
        elif attr == "order":
            change = {"order": self.order.value()}
        else:
            change = {attr: self.spins[attr].value()}
        if all(_shown_alike(getattr(skin, k), v, attr) for k, v in change.items()):
            return  # only left the field: what it shows is what the skin has
        try:
            self.session.set_skin(joint, **change)
        except ValueError as e:
            self.message.emit(str(e))
        self._shown = self.session.skin_of(joint)
        self.changed.emit()

    def _remove(self) -> None:
        if self.joint is not None and self.session.skin_of(self.joint) is not None:
            self.session.remove_skin(self.joint)
            self.show_joint(self.joint)
            self.changed.emit()
