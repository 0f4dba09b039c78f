"""Help beside the window: the paper's workflow in five steps, and the keys.

``KEYS`` is the one table of single keys: the window's shortcuts, the toolbar's tooltips and
the Keys page all read it. The keys are window-wide, so a focused button or list keeps them; a
text field takes its own letters, and Enter or Esc in it gives the keys back (the window puts
the focus back on the canvas).
"""

from __future__ import annotations

from html import escape

from PySide6.QtGui import QKeySequence
from PySide6.QtWidgets import QDialog, QTabWidget, QTextBrowser, QVBoxLayout, QWidget

from penpuppet.gui import palette

KEYS: dict[str, tuple[str, str]] = {
    "draw": ("D", "Draw: click to place joints, drag joint to joint to link"),
    "pose": ("P", "Pose: drag joints (IK at the ends, FK in the middle), click an end to pin it"),
    "perform": ("E", "Perform: the pen on the panel moves the character"),
    "fit": ("F", "Fit (or Home): frame the whole character and where the show takes it"),
    "zoom_in": ("+", "Zoom in about the canvas's middle (the wheel zooms about the pointer)"),
    "zoom_out": ("-", "Zoom out about the canvas's middle"),
    "play": ("Space", "Play or pause, from the slider"),
    "record": ("R", "Record from the slider; R again keeps the take"),
    "stop": ("Esc", "STOP the puppet at once (while one is connected)"),
}

# keys that are the platform's own (Ctrl+Z...), listed on the Keys page after the table
STANDARD = (
    (QKeySequence.StandardKey.New, "a new character"),
    (QKeySequence.StandardKey.Open, "open a show or character"),
    (QKeySequence.StandardKey.Save, "save"),
    (QKeySequence.StandardKey.SaveAs, "save as"),
    (QKeySequence.StandardKey.Undo, "undo"),
    (QKeySequence.StandardKey.Redo, "redo"),
    (QKeySequence.StandardKey.ZoomIn, "zoom in"),
    (QKeySequence.StandardKey.ZoomOut, "zoom out"),
    (QKeySequence.StandardKey.Quit, "quit (asks about unsaved work)"),
)

# The paper's walk (Yu & Wang 2010, Fig. 7-9), as a new user builds it with the mouse or pen.
STEPS = (
    (
        "Draw the character",
        "<b>New</b> (Ctrl+N), then in <b>Draw</b> (D) click the canvas to place joints: each "
        "new joint links to the selected one. Place the hip, then the chest and the head above "
        "it; click the hip again to select it and place a knee and a foot below, then once more "
        "from the hip for the other leg. Drag from one joint to another to link two joints. "
        "The first joint is the root, drawn blue (<b>Set root</b>, then a click, moves it). "
        "Each joint is named for where it is (a left leg: down_left_1, down_left_2); hover a "
        "joint to see its name, double-click it to rename it.",
    ),
    (
        "Pose it",
        "<b>Pose</b> (P). Click a foot to pin it (it stays put), then drag the other foot: the "
        "leg bends by IK. Drag a middle joint (a knee) to turn just that bone. <b>Rest pose</b> "
        "takes the pose back to the drawing.",
    ),
    (
        "Bind two poses to the panel",
        "Pose a step with the left leg forward and click a block on the left of the "
        "<b>control panel</b>: the pose is bound to it (the block is outlined blue). Pose the "
        "other leg forward and click a block on the right. Hover a bound block to see its "
        "pose; right-click clears it; double-click takes its pose back to edit.",
    ),
    (
        "Perform the legs: the first layer",
        "Press <b>Record</b> (R), then move the pen (or the mouse, button held) on the "
        "panel from one bound block to the other and back, a few times: the legs swing, "
        "the pink block follows the pen. Press R again to keep the take. Space plays it.",
    ),
    (
        "Move the root: the second layer",
        "Drag the slider back to the start, press <b>Record</b> (R) and drag the blue root "
        "across the canvas while the legs play: the take goes on a layer of its own (the "
        "travel). R again keeps it. Drag the slider back to the start and press Space: the "
        "whole walk plays, the legs swinging as the character travels. <b>Save</b> (Ctrl+S); "
        "<b>Connect</b> (under the panel) sends it to the puppet.",
    ),
)


def tip(text: str, key: QKeySequence | QKeySequence.StandardKey | str | None) -> str:
    """A tooltip: what a control does, then its key in brackets (as this platform writes it)."""
    if key is None:
        return text
    seq = key if isinstance(key, QKeySequence) else QKeySequence(key)
    shown = seq.toString(QKeySequence.SequenceFormat.NativeText)
    return f"{text} ({shown})" if shown else text


def steps_html() -> str:
    items = "".join(f"<li><p><b>{escape(t)}</b><br>{body}</p></li>" for t, body in STEPS)
    return (
        f"<h3>The walk in five steps</h3><ol>{items}</ol>"
        f"<p style='color:{palette.HINT}'>Each edit can be undone (Ctrl+Z). Problems in a "
        "drawing are marked on its joints and links until they are fixed.</p>"
    )


def keys_html() -> str:
    rows = [(key, what) for key, what in KEYS.values()]
    rows += [
        (QKeySequence(k).toString(QKeySequence.SequenceFormat.NativeText), what)
        for k, what in STANDARD
    ]
    body = "".join(
        f"<tr><td style='padding-right:14px'><b>{escape(k)}</b></td><td>{escape(w)}</td></tr>"
        for k, w in rows
        if k
    )
    return (
        f"<h3>Keys</h3><table>{body}</table><p style='color:{palette.HINT}'>While a text field "
        "has the focus its letters are typed; Enter or Esc there hands the keys back.</p>"
    )


class HelpWindow(QDialog):
    """The five steps and the keys, in a window of their own beside the main one."""

    def __init__(self, parent: QWidget | None = None) -> None:
        super().__init__(parent)
        self.setWindowTitle("penpuppet help")
        self.setModal(False)
        self.resize(460, 560)
        self.tabs = QTabWidget()
        self.pages: dict[str, QTextBrowser] = {}
        for name, title, html in (
            ("steps", "The walk in five steps", steps_html()),
            ("keys", "Keys", keys_html()),
        ):
            page = QTextBrowser()
            page.setHtml(html)
            self.pages[name] = page
            self.tabs.addTab(page, title)
        box = QVBoxLayout(self)
        box.addWidget(self.tabs)

    def show_page(self, name: str) -> None:
        self.tabs.setCurrentWidget(self.pages[name])
        if not self.isVisible():
            self.place_beside()
        self.show()
        self.raise_()

    def place_beside(self) -> None:
        """Beside the main window where the screen has room (right, else left), so that the
        steps can be followed with the canvas and the panel in view; else at the screen's
        right edge. (Seen on an X server: it opened over the middle of the canvas.)"""
        main = self.parentWidget()
        screen = main.screen() if main is not None else None
        if main is None or screen is None:
            return
        room, frame = screen.availableGeometry(), main.frameGeometry()
        width = min(self.width(), room.width())
        if frame.right() + 8 + width <= room.right():
            x = frame.right() + 8
        elif frame.left() - 8 - width >= room.left():
            x = frame.left() - 8 - width
        else:
            x = room.right() - width
        y = max(room.top(), min(frame.top(), room.bottom() - self.height()))
        self.move(x, y)
