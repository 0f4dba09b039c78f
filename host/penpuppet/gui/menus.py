"""The window's toolbar, menus and character library: actions that call the window's slots."""

from __future__ import annotations

from PySide6.QtCore import Qt
from PySide6.QtGui import QAction, QActionGroup, QKeySequence
from PySide6.QtWidgets import QComboBox, QLabel

from penpuppet.gui.document import show_of_rig
from penpuppet.gui.file_actions import user_library
from penpuppet.gui.window_parts import WindowParts
from penpuppet.perform.keys import INTERPOLATORS
from penpuppet.rig.files import library_names as rigs
from penpuppet.rig.files import load_rig
from penpuppet.show.files import library_names as shows
from penpuppet.show.files import load_show

MODES = (("draw", "Draw"), ("pose", "Pose"), ("perform", "Perform"))


class Menus(WindowParts):
    """The main window's toolbar and menus (part of :class:`~penpuppet.gui.window.MainWindow`)."""

    # -- toolbar -------------------------------------------------------------------------------

    def _build_toolbar(self) -> None:
        bar = self.addToolBar("main")
        bar.setMovable(False)

        def action(text: str, slot, shortcut=None, tip: str = "") -> QAction:
            a = QAction(text, self)
            if shortcut is not None:
                a.setShortcut(shortcut)
            a.setToolTip(tip or text)
            a.triggered.connect(slot)
            bar.addAction(a)
            return a

        action("New", self.new_character, QKeySequence.StandardKey.New, "draw a new character")
        action("Open…", self.open_dialog, QKeySequence.StandardKey.Open)
        action("Save", self.save, QKeySequence.StandardKey.Save)
        action("Save as…", self.save_as, QKeySequence.StandardKey.SaveAs)
        self.library = QComboBox()
        self.library.setToolTip("the character library: bundled characters and shows, and yours")
        self._fill_library()
        self.library.activated.connect(self._on_library)
        bar.addWidget(self.library)
        action("Keep character", self.keep_character, tip="add this character to your library")
        bar.addSeparator()
        self.undo_action = action("Undo", self.undo, QKeySequence.StandardKey.Undo)
        self.redo_action = action("Redo", self.redo, QKeySequence.StandardKey.Redo)
        bar.addSeparator()
        group = QActionGroup(self)
        self.mode_actions: dict[str, QAction] = {}
        for mode, text in MODES:
            a = QAction(text, self)
            a.setCheckable(True)
            a.triggered.connect(lambda _=False, m=mode: self.set_mode(m))
            group.addAction(a)
            bar.addAction(a)
            self.mode_actions[mode] = a
        self.root_action = action(
            "Set root", self.root_tool, tip="click a joint to make it the root"
        )
        action("Rest pose", self.rest_pose, tip="back to the pose as drawn")
        action("Fit", self.canvas.fit, tip="frame the character")
        bar.addSeparator()
        bar.addWidget(QLabel(" interpolator "))
        self.interpolator = QComboBox()
        self.interpolator.addItems(INTERPOLATORS)
        self.interpolator.setCurrentText(self.session.key_set.interpolator)
        self.interpolator.currentTextChanged.connect(self._on_interpolator)
        bar.addWidget(self.interpolator)
        action("Panel size…", self.panel_size, tip="columns and rows of the control panel")
        self.hid_action = action(
            "HID tablet", self.toggle_hid, tip="read the tablet directly (hidapi) for the panel"
        )
        self.hid_action.setCheckable(True)

    def _build_menus(self) -> None:
        menu = self.menuBar().addMenu("&File")
        for text, slot in (
            ("New character", self.new_character),
            ("Open…", self.open_dialog),
            ("Save", self.save),
            ("Save as…", self.save_as),
            ("Save character as…", self.save_character_as),
            ("Export…", self.export_dialog),
            ("Keep character in my library…", self.keep_character),
        ):
            menu.addAction(text, slot)
        menu.addAction("Recover…", lambda: self.offer_recovery(everything=True))
        menu.addSeparator()
        quit_action = menu.addAction("Quit", self.close)
        quit_action.setShortcut(QKeySequence.StandardKey.Quit)  # Ctrl-Q: asks, as closing does
        quit_action.setShortcutContext(Qt.ShortcutContext.ApplicationShortcut)
        edit = self.menuBar().addMenu("&Edit")
        edit.addAction(self.undo_action)
        edit.addAction(self.redo_action)

    def _fill_library(self) -> None:
        self.library.clear()
        self.library.addItem("Library…", None)
        for name in shows():
            self.library.addItem(f"show: {name}", ("show", name))
        for name in rigs():
            self.library.addItem(f"character: {name}", ("rig", name))
        folder = user_library()
        if folder.is_dir():
            for path in sorted(folder.glob("*.json")):
                self.library.addItem(f"mine: {path.stem}", ("file", str(path)))

    def _on_library(self, index: int) -> None:
        item = self.library.itemData(index)
        self.library.setCurrentIndex(0)
        if not item or not self.may_replace():
            return
        kind, name = item
        try:
            if kind == "show":
                self.load(load_show(name), None)
            else:
                rig = load_rig(name)
                self.load(show_of_rig(rig), None)
        except Exception as e:  # a user's file may be anything: say so, keep what is open
            self.say(f"cannot open {name}: {e}")
