"""What the main window's parts share: ``window`` (the window, its edits and frame), ``menus``,
``file_actions`` and ``unsaved`` each add methods to :class:`WindowParts`, and
:class:`~penpuppet.gui.window.MainWindow` joins them. Here are the widgets and state its
``__init__`` makes, and the slots one part calls on another: declared for the type checker
only, each defined by the part named beside it.
"""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING, Any

from PySide6.QtCore import QEvent, QObject, Qt, QTimer
from PySide6.QtGui import QAction
from PySide6.QtWidgets import QAbstractSpinBox, QComboBox, QLineEdit, QMainWindow, QToolBar, QWidget

from penpuppet.gui.canvas import Canvas
from penpuppet.gui.help import HelpWindow
from penpuppet.gui.puppet_panel import PuppetPanel
from penpuppet.gui.recovery import Entry
from penpuppet.gui.session import Session
from penpuppet.gui.timeline import Timeline
from penpuppet.show.model import Show


class WindowParts(QMainWindow):
    session: Session
    canvas: Canvas
    puppet: PuppetPanel
    timeline: Timeline
    library: QComboBox
    toolbar: QToolBar
    file_actions: list[QAction]
    mode_actions: dict[str, QAction]
    undo_action: QAction
    redo_action: QAction
    root_action: QAction
    fit_action: QAction
    zoom_actions: list[QAction]  # in, out
    panel_action: QAction
    hid_action: QAction
    interpolator: QComboBox
    help: HelpWindow | None  # made when Help is first asked for
    recovery: Entry | None  # this document's recovery entry, made when needed
    autosave_timer: QTimer
    _stale_journal: bool  # a take's journal kept because its copy failed to save
    journal_note: str | None  # what recovering a show's journal did, when it was opened

    if TYPE_CHECKING:
        # window
        def say(self, text: str) -> None: ...
        def set_mode(self, mode: str) -> None: ...
        def on_changed(self) -> None: ...
        def undo(self) -> None: ...
        def redo(self) -> None: ...
        def root_tool(self) -> None: ...
        def rest_pose(self) -> None: ...
        def panel_size(self) -> None: ...
        def toggle_hid(self, on: bool, backend: Any = None) -> bool: ...
        def _on_interpolator(self, name: str) -> None: ...
        def _end_recording(self) -> None: ...

        # menus
        def _fill_library(self) -> None: ...

        # file_actions
        def load(self, show: Show, path: Path | None, modified: bool = False) -> None: ...
        def new_character(self) -> None: ...
        def open_dialog(self) -> None: ...
        def add_audio_dialog(self) -> None: ...
        def save(self) -> bool: ...
        def save_as(self) -> bool: ...
        def save_character_as(self) -> bool: ...
        def export_dialog(self) -> None: ...
        def keep_character(self) -> None: ...

        # unsaved
        def ask(self, title: str, text: str, buttons: tuple[str, ...]) -> str: ...
        def may_replace(self) -> bool: ...
        def offer_recovery(self, everything: bool = False) -> bool: ...
        def _forget_recovery(self) -> None: ...
        def _update_title(self) -> None: ...


class FocusReturn(QObject):
    """Gives the window's keys back after typing: Enter or Esc in a text field (a line edit,
    a spin box, an editable list) ends the edit as usual and then puts the focus on
    ``home`` (the canvas), where D, P, Space and the rest work again. Installed on each text
    field as it first takes the focus, so no other event passes through Python."""

    def __init__(self, home: QWidget) -> None:
        super().__init__(home)
        self.home = home
        self._watched: set[int] = set()

    def focus_changed(self, old: QWidget | None, new: QWidget | None) -> None:
        if new is None or id(new) in self._watched or not is_text_field(new):
            return
        if new.window() is not self.home.window():
            return  # a dialog's field: Enter there is the dialog's
        key = id(new)
        self._watched.add(key)
        new.installEventFilter(self)
        new.destroyed.connect(lambda _=None: self._watched.discard(key))

    def eventFilter(self, watched: QObject, event: QEvent) -> bool:
        if event.type() == QEvent.Type.KeyPress and event.key() in (  # type: ignore[attr-defined]
            Qt.Key.Key_Return,
            Qt.Key.Key_Enter,
            Qt.Key.Key_Escape,
        ):
            QTimer.singleShot(0, self._go_home)  # after the field has taken the key
        return False

    def _go_home(self) -> None:
        if self.home.isVisible():
            self.home.setFocus(Qt.FocusReason.ShortcutFocusReason)


def is_text_field(w: QWidget) -> bool:
    """Whether typing letters into ``w`` types them (so that they are not shortcuts there)."""
    if isinstance(w, QLineEdit):
        return not w.isReadOnly()
    return isinstance(w, QAbstractSpinBox) or (isinstance(w, QComboBox) and w.isEditable())
