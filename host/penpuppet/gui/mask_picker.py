"""A layer's mask picked from a list: the mask field's arrow opens a menu of the rig's channels
(every joint, then the root's travel), each checked when the mask holds it, and "every channel"
for no mask. Typing names still works; the field's tooltip shows the whole mask, which the
table's column may cut."""

from __future__ import annotations

from collections.abc import Callable, Collection, Sequence

from PySide6.QtCore import QPointF, Qt
from PySide6.QtGui import QAction, QColor, QIcon, QPainter, QPixmap, QPolygonF
from PySide6.QtWidgets import QLineEdit, QMenu, QWidget

from penpuppet.gui import palette

EVERY = "every channel"


def arrow() -> QIcon:
    """A small grey arrow, as a list's (the style's own was a heavy black triangle that drew
    the eye from the names)."""
    picture = QPixmap(16, 16)
    picture.fill(Qt.GlobalColor.transparent)
    painter = QPainter(picture)
    painter.setRenderHint(QPainter.RenderHint.Antialiasing)
    painter.setPen(Qt.PenStyle.NoPen)
    painter.setBrush(QColor(palette.HINT))
    painter.drawPolygon(QPolygonF([QPointF(4, 6), QPointF(12, 6), QPointF(8, 11)]))
    painter.end()
    return QIcon(picture)


def add_picker(field: QLineEdit, pick: Callable[[], None]) -> QAction:
    """The arrow at the field's end that opens the list (``pick``)."""
    action = QAction(arrow(), "pick the channels from a list", field)
    action.setToolTip("pick the channels from a list")
    action.triggered.connect(lambda _=False: pick())
    field.addAction(action, QLineEdit.ActionPosition.TrailingPosition)
    return action


def mask_menu(parent: QWidget, names: Sequence[str], mask: Collection[str] | None) -> QMenu:
    """The list: ``EVERY`` (checked for no mask), then each channel, checked when masked in."""
    menu = QMenu(parent)
    every = menu.addAction(EVERY)
    every.setCheckable(True)
    every.setChecked(mask is None)
    menu.addSeparator()
    for name in names:
        a = menu.addAction(name)
        a.setCheckable(True)
        a.setChecked(mask is not None and name in mask)
    return menu


def chosen(mask: Collection[str] | None, picked: str, names: Sequence[str]) -> list[str] | None:
    """The mask after ``picked`` was clicked in the list: ``EVERY`` clears it; a channel is
    added or taken away (the last one taken away: every channel again). In the rig's order."""
    if picked == EVERY:
        return None
    now = set(mask or ())
    now ^= {picked}
    return [n for n in names if n in now] or None


def pick(
    parent: QWidget, field: QLineEdit, names: Sequence[str], mask: Collection[str] | None
) -> str | None:
    """The entry clicked in the list shown under the field (None: none)."""
    action = show_menu(mask_menu(parent, names, mask), field)
    return None if action is None else action.text()


def show_menu(menu: QMenu, field: QLineEdit) -> QAction | None:
    """The menu shown under the field until an entry is clicked (or it is closed)."""
    return menu.exec(field.mapToGlobal(field.rect().bottomLeft()))


def show_mask(field: QLineEdit, mask: Collection[str] | None) -> None:
    """The mask in its field (not while it is being typed in), from its start where the column
    cuts it, and whole in its tooltip."""
    text = ", ".join(sorted(mask)) if mask else ""
    if not field.hasFocus() and field.text() != text:
        field.setText(text)
        field.setCursorPosition(0)
    field.setToolTip(f"{text or EVERY}: type names, or pick them with the arrow")
