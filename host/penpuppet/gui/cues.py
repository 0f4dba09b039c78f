"""The cue over the canvas that says which pose it shows: in pose mode the pose being edited (the
one a click on the panel binds), not the show at the playhead; in draw mode the drawing. Hidden
while performing, when the canvas shows the show itself."""

from __future__ import annotations

from PySide6.QtCore import Qt
from PySide6.QtWidgets import QLabel, QWidget

from penpuppet.gui.session import Session

STYLE = (
    "QLabel { background: rgba(238, 242, 250, 230); color: #28304a; border: 1px solid #5a8ceb;"
    " border-radius: 9px; padding: 3px 10px; }"
)


def cue_text(session: Session) -> str | None:
    """What the canvas shows, when it is not the show at the playhead; None when it is."""
    s = session
    if s.mode == "perform" or s.transport.playing or s.recording is not None:
        return None
    at = f"{s.time():.2f} s"
    if s.mode == "pose":
        return f"Editing a pose, not the show at {at}"
    return f"Drawing the character, not the show at {at}"


class PoseCue(QLabel):
    """A small label in the canvas's top left corner, over it (one short line: a fitted
    character stands in the middle)."""

    def __init__(self, session: Session, canvas: QWidget) -> None:
        super().__init__(canvas)
        self.session = session
        self.setStyleSheet(STYLE)
        self.setAttribute(Qt.WidgetAttribute.WA_TransparentForMouseEvents)
        self.setToolTip("Perform or Play shows the show at the playhead")
        self.refresh()

    def refresh(self) -> None:
        text = cue_text(self.session)
        if text is None or self.session.rig is None:  # nothing to pose yet: nothing to say
            self.hide()
            return
        if text != self.text():
            self.setText(text)
            self.adjustSize()
        self.move(8, 8)  # the corner: a fitted character stands in the middle
        self.show()
        self.raise_()
