"""The editor a double-click on a joint opens over the canvas: its name, selected, beside it.
Enter (or clicking away) renames the joint everywhere the show names it, Esc leaves it; the
canvas does the renaming (``Canvas.finish_rename``)."""

from __future__ import annotations

from collections.abc import Callable

from PySide6.QtCore import QPointF
from PySide6.QtWidgets import QLineEdit, QWidget


class NameEditor(QLineEdit):
    """``done(True)`` on Enter or when the focus leaves it (the canvas's ``finish_rename``)."""

    def __init__(
        self, canvas: QWidget, joint: str, at: QPointF, done: Callable[[bool], object]
    ) -> None:
        super().__init__(joint, canvas)
        self.setToolTip("the joint's name: Enter renames it everywhere, Esc leaves it")
        self.selectAll()
        self.returnPressed.connect(lambda: done(True))
        self.editingFinished.connect(lambda: done(True))
        hint = self.sizeHint()
        self.resize(max(120, hint.width()), hint.height())
        x = min(max(0.0, at.x() + 14), canvas.width() - self.width())
        y = min(max(0.0, at.y() - self.height() - 10), canvas.height() - self.height())
        self.move(round(x), round(y))
        self.show()
        self.setFocus()

    def close_editor(self) -> str:
        """Takes the editor away; the name typed."""
        text = self.text().strip()
        self.blockSignals(True)  # losing the focus now is not another "finished"
        self.hide()
        self.deleteLater()
        return text
