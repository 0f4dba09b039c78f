"""The window's toolbar, menus and character library: actions that call the window's slots."""

from __future__ import annotations

from PySide6.QtCore import Qt
from PySide6.QtGui import QAction, QActionGroup, QKeySequence
from PySide6.QtWidgets import QComboBox, QHBoxLayout, QSizePolicy, QWidget

from penpuppet.gui.document import show_of_rig
from penpuppet.gui.file_actions import user_library
from penpuppet.gui.help import KEYS, HelpWindow, tip
from penpuppet.gui.window_parts import WindowParts
from penpuppet.perform.keys import INTERPOLATORS
from penpuppet.rig.files import library_names as rigs
from penpuppet.rig.files import load_rig
from penpuppet.show.files import library_names as shows
from penpuppet.show.files import load_show

MODES = (("draw", "Draw"), ("pose", "Pose"), ("perform", "Perform"))
ZOOM_STEP = 1.25  # a key's zoom: a notch of the wheel


class Menus(WindowParts):
    """The main window's toolbar and menus (part of :class:`~penpuppet.gui.window.MainWindow`)."""

    # -- toolbar -------------------------------------------------------------------------------

    def _build_toolbar(self) -> None:
        bar = self.addToolBar("main")
        bar.setObjectName("main")
        bar.setMovable(False)
        bar.setFloatable(False)
        self.toolbar = bar
        std = QKeySequence.StandardKey

        def action(text: str, slot, key=None, what: str = "", on_bar: bool = True) -> QAction:
            a = QAction(text, self)
            if key is not None:
                a.setShortcut(key)
            a.setToolTip(tip(what, key))
            a.triggered.connect(slot)
            if on_bar:
                bar.addAction(a)
            return a

        self.file_actions = [
            action("New", self.new_character, std.New, "draw a new character"),
            action("Open…", self.open_dialog, std.Open, "open a show or a character file"),
            action("Save", self.save, std.Save, "save the show (its skins beside it)"),
            action("Save as…", self.save_as, std.SaveAs, "save under another name", False),
        ]
        self.library = QComboBox()
        self.library.setToolTip("open a bundled character or show, or one of yours")
        self.library.setSizeAdjustPolicy(
            QComboBox.SizeAdjustPolicy.AdjustToMinimumContentsLengthWithIcon
        )
        self.library.setMinimumContentsLength(9)
        self._fill_library()
        self.library.activated.connect(self._on_library)
        bar.addWidget(self.library)
        bar.addSeparator()
        self.undo_action = action("Undo", self.undo, std.Undo, "take back the last edit")
        self.redo_action = action("Redo", self.redo, std.Redo, "do the undone edit again")
        bar.addSeparator()
        group = QActionGroup(self)
        self.mode_actions: dict[str, QAction] = {}
        for mode, text in MODES:
            key, what = KEYS[mode]
            a = action(text, lambda _=False, m=mode: self.set_mode(m), key, what.split(": ")[1])
            a.setCheckable(True)
            group.addAction(a)
            self.mode_actions[mode] = a
        self.root_action = action(
            "Set root", self.root_tool, what="then click the joint that is to be the root"
        )
        action("Rest pose", self.rest_pose, what="back to the pose as drawn")
        self.fit_action = action(
            "Fit", self.canvas.fit, KEYS["fit"][0], "frame the character and its travel"
        )
        self.fit_action.setShortcuts([self.fit_action.shortcut(), QKeySequence(Qt.Key.Key_Home)])
        self.zoom_actions = []  # in the View menu (the toolbar has no room at 1024 px)
        for name, text, standard, factor in (
            ("zoom_in", "Zoom in", std.ZoomIn, ZOOM_STEP),
            ("zoom_out", "Zoom out", std.ZoomOut, 1 / ZOOM_STEP),
        ):
            key, what = KEYS[name]
            a = action(text, lambda _=False, f=factor: self.zoom(f), key, what, on_bar=False)
            a.setShortcuts([QKeySequence(key), *QKeySequence.keyBindings(standard)])
            if name == "zoom_in":  # "=" is "+" without Shift on most keyboards
                a.setShortcuts([*a.shortcuts(), QKeySequence(Qt.Key.Key_Equal)])
            self.zoom_actions.append(a)
        bar.addSeparator()
        self.interpolator = QComboBox()
        self.interpolator.addItems(INTERPOLATORS)
        self.interpolator.setCurrentText(self.session.key_set.interpolator)
        self.interpolator.setToolTip("how the panel blends the bound poses between blocks")
        self.interpolator.currentTextChanged.connect(self._on_interpolator)
        bar.addWidget(self.interpolator)
        self.panel_action = action(
            "Panel size…", self.panel_size, what="the panel's columns and rows", on_bar=False
        )
        self.hid_action = action(
            "Read the tablet directly",
            self.toggle_hid,
            what="the pen drives the panel through hidapi, not the desktop",
            on_bar=False,
        )
        self.hid_action.setCheckable(True)
        gap = QWidget()
        gap.setSizePolicy(QSizePolicy.Policy.Expanding, QSizePolicy.Policy.Preferred)
        bar.addWidget(gap)
        holder = QWidget()  # STOP always in view, whichever tab is open; a margin around it
        box = QHBoxLayout(holder)
        box.setContentsMargins(8, 2, 6, 2)
        box.addWidget(self.puppet.stop_button)
        bar.addWidget(holder)

    def _build_menus(self) -> None:
        menu = self.menuBar().addMenu("&File")
        new, open_, save, save_as = self.file_actions
        for a in (new, open_, save, save_as):
            menu.addAction(a)
        for text, slot in (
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
        edit.addSeparator()
        edit.addAction(self.panel_action)
        table = self.timeline.layers  # the panel's key set: the current layer's
        edit.addAction("Rename key set…", table.rename_key_set).setToolTip(
            "rename the panel's key set (its takes follow)"
        )
        edit.addAction("Remove key set", table.remove_key_set).setToolTip(
            "remove the panel's key set, when no take plays through it"
        )
        edit.setToolTipsVisible(True)
        edit.addAction("Add audio…", self.add_audio_dialog).setToolTip(
            "a sound file as a track of the show, copied beside it (right-click its row to "
            "mute it, set its gain or offset, or remove it)"
        )
        edit.addAction(self.hid_action)
        view = self.menuBar().addMenu("&View")
        view.setToolTipsVisible(True)  # what each entry does, as on the toolbar
        for a in self.mode_actions.values():
            view.addAction(a)
        view.addSeparator()
        for a in self.zoom_actions:
            view.addAction(a)
        view.addAction(self.fit_action)
        view.addAction(self.root_action)
        self.skeleton_action = view.addAction("Bones and joints over the skins")
        self.skeleton_action.setCheckable(True)
        self.skeleton_action.setChecked(True)
        self.skeleton_action.setToolTip(
            "off: the skins alone, on the canvas and in exports (drawing always shows the bones)"
        )
        self.skeleton_action.toggled.connect(self._on_skeleton)
        self.view_menu = view
        help_menu = self.menuBar().addMenu("&Help")
        help_menu.addAction("The walk in five steps", lambda: self.show_help("steps"))
        help_menu.addAction("Keys", lambda: self.show_help("keys"))
        self.help_menu = help_menu

    def zoom(self, factor: float) -> None:
        """Zooms the canvas by ``factor`` about its middle (the wheel zooms about the
        pointer); the view stays there until Fit."""
        c = self.canvas
        c.view.zoom_at(c.width() / 2, c.height() / 2, factor)
        c.update()

    def show_help(self, page: str) -> None:
        """Help beside the window (not modal: the steps can be followed while it is open)."""
        if self.help is None:
            self.help = HelpWindow(self)
        self.help.show_page(page)

    def _on_skeleton(self, shown: bool) -> None:
        self.canvas.skeleton = shown
        self.canvas.update()

    def _fill_library(self) -> None:
        self.library.clear()
        self.library.addItem("Library…", None)
        for name in shows(one_character=True):  # the app edits one character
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
