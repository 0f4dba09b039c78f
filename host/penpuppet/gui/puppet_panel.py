"""The puppet mirror: choose an output, connect, watch its status, and stop it at once.

The outputs are the command line's (``sim``, ``pca9685:BUS``, ``feetech:PORT[@BAUD]``,
``link:PORT[@BAUD]``); every one but ``sim`` goes through the puppet's calibration and safety
layer, starting softly. STOP (the window keeps it on its toolbar, always in view; or Esc
anywhere in the window) halts motion at once: the output goes to its safe state (PWM off, bus
servos limp, the firmware relaxed) and takes no more poses until connected again. With nothing
connected STOP is disabled and its tooltip says why (and Esc is left to the focused widget).

Connect with no character yet (nothing drawn, or a drawing that is not a valid rig) waits, and
the button reads Cancel: it connects once the drawing is a character and the mode is Pose or
Perform. The app's start-up connect waits so in Draw mode too, where every click changes the
joints the channels map to. The status is a few short lines of a fixed-width font, broken
between values only, so that it neither wraps mid-value nor jumps as the numbers change.
"""

from __future__ import annotations

import re
import textwrap
import time
from collections import deque

from PySide6.QtCore import Qt, Signal
from PySide6.QtGui import QFont, QFontDatabase, QFontMetrics
from PySide6.QtWidgets import (
    QComboBox,
    QHBoxLayout,
    QLabel,
    QPushButton,
    QVBoxLayout,
    QWidget,
)

from penpuppet.gui import palette
from penpuppet.gui.session import Session
from penpuppet.puppet import OutputError, open_output
from penpuppet.puppet.backend import Output
from penpuppet.puppet.files import puppet_for
from penpuppet.rig.model import Rig
from penpuppet.rig.pose import Pose
from penpuppet.stage.status import describe

SPECS = ("sim", "pca9685:sim", "feetech:/dev/ttyUSB0", "link:/dev/ttyACM0", "pca9685:1")


class PuppetPanel(QWidget):
    message = Signal(str)
    armed = Signal(bool)  # whether STOP (and Esc) has something to stop

    def __init__(self, session: Session, spec: str = "sim", parent: QWidget | None = None) -> None:
        super().__init__(parent)
        self.session = session
        self.output: Output | None = None
        self.rig: Rig | None = None  # the rig the output's channels were mapped on
        self.waiting = False  # Connect was asked for a character still being drawn
        self.errors = 0
        self._sent: deque[float] = deque(maxlen=100)
        self._latency: deque[float] = deque(maxlen=100)
        self._text = ""
        self._error = False
        self.spec = QComboBox()
        self.spec.setEditable(True)
        self.spec.addItems(SPECS)
        self.spec.setCurrentText(spec)
        self.spec.setToolTip(
            "the puppet's output: sim, pca9685:BUS, feetech:PORT[@BAUD] or link:PORT[@BAUD]"
        )
        self.connect_button = QPushButton("Connect")
        self.stop_button = QPushButton("STOP")
        font = QFont(self.font())
        font.setPointSize(font.pointSize() + 2)
        font.setBold(True)
        self.stop_button.setFont(font)
        self.stop_button.setMinimumSize(96, 30)
        self.stop_button.setObjectName("stop")  # styled by the palette's sheet
        self.status = QLabel()
        self.status.setFont(QFontDatabase.systemFont(QFontDatabase.SystemFont.FixedFont))
        self.status.setWordWrap(False)
        self.status.setAlignment(Qt.AlignmentFlag.AlignLeft | Qt.AlignmentFlag.AlignTop)
        lines = QFontMetrics(self.status.font()).lineSpacing()
        self.status.setMinimumHeight(3 * lines)  # a steady height: the panel does not jump
        self.status.setMinimumWidth(40)
        self.status.setStyleSheet(f"color: {palette.TEXT};")
        row = QHBoxLayout()
        row.addWidget(self.spec, 1)
        row.addWidget(self.connect_button)
        box = QVBoxLayout(self)
        box.setContentsMargins(6, 6, 6, 6)
        box.addLayout(row)
        box.addWidget(self.status, 1)  # STOP is the window's to place: always in view
        self.connect_button.clicked.connect(self._on_connect_button)
        self.stop_button.clicked.connect(self.stop)
        self.character_changed()

    @property
    def connected(self) -> bool:
        return self.output is not None

    def connect_output(self, wait_in_draw: bool = False) -> bool:
        """Connects now when there is a character to drive; else waits for one (see the
        module's text). ``wait_in_draw``: in Draw mode wait too (the start-up's connect:
        the character is still being drawn)."""
        self.stop()
        show = self.session.show
        spec = self.spec.currentText().strip()
        if show is None or (wait_in_draw and self.session.mode == "draw"):
            self.waiting = True
            self.character_changed()
            return False
        try:
            # the show's puppets, each checked against the drawing as it is now
            puppets = {b: puppet_for(show.rig, b, show.puppet) for b in show.puppet}
            self.output = open_output(spec, show.rig, puppets)
            self.rig = show.rig
        except (OutputError, ValueError, OSError) as e:
            self.output = None
            self._set_status(f"cannot connect: {e}", error=True)
            self.message.emit(f"{spec}: {e}")
            self._arm()
            return False
        self.errors = 0
        self._set_status(f"{spec}: connected")
        self.message.emit(f"puppet on {spec}")
        self._arm()
        return True

    def _on_connect_button(self) -> None:
        if self.waiting:  # the button reads Cancel
            self.waiting = False
            self._set_status("not connected: the waiting Connect was called off")
            self._arm()
        else:
            self.connect_output()

    def character_changed(self) -> None:
        """The drawing or the mode changed: a waiting Connect goes through once there is a
        character to pose; the status says what Connect is waiting for."""
        if self.output is not None:
            return
        if self.waiting:
            s = self.session
            if s.show is not None and s.mode != "draw":
                self.waiting = False
                self.connect_output()
                return
            spec = self.spec.currentText().strip()
            if s.show is None:
                self._set_status(f"{spec}: connects once there is a character to pose")
            else:
                self._set_status(f"{spec}: connects in Pose or Perform")
        elif not self._text:
            self._set_status("not connected: choose an output, press Connect")
        self._arm()

    def _arm(self) -> None:
        """STOP (and Esc) only while something is connected, else disabled with the reason;
        Connect reads Cancel while it waits."""
        live = self.output is not None
        if live != self.stop_button.isEnabled() or not self.stop_button.toolTip():
            self.stop_button.setEnabled(live)
            self.stop_button.setToolTip(
                "halt the puppet at once: safe state, no more poses (Esc)"
                if live
                else "nothing is connected: STOP works once Connect has a puppet"
            )
            self.armed.emit(live)
        self.connect_button.setText("Cancel" if self.waiting else "Connect")
        self.connect_button.setToolTip(
            "call off the waiting Connect"
            if self.waiting
            else "send the shown pose to the output, 50 times a second"
        )

    def send(self, pose: Pose | None) -> None:
        """The frame's pose to the puppet (the output paces and limits it)."""
        if self.output is None or pose is None:
            return
        t0 = time.perf_counter()
        try:
            self.output.send(pose)
        except Exception as e:  # the output reports it; the puppet is already safe
            self.errors += 1
            self.stop()
            self._set_status(f"stopped: {e}", error=True)
            self.message.emit(f"the puppet output stopped: {e}")
            return
        now = time.perf_counter()
        self._latency.append(now - t0)
        self._sent.append(now)

    def stop(self) -> None:
        """Halts at once: the output's safe state, and no more poses until connected again.
        A waiting Connect is called off."""
        out, self.output = self.output, None
        if out is not None:
            out.stop()
            self._set_status("stopped: safe state (press Connect to go on)")
            self.message.emit("puppet stopped")
        self.waiting = False
        self._arm()

    def refresh(self) -> None:
        if self.output is None:
            return
        sent = list(self._sent)
        rate = (len(sent) - 1) / (sent[-1] - sent[0]) if len(sent) > 1 and sent[-1] > sent[0] else 0
        lat = sorted(self._latency)
        p99 = lat[min(len(lat) - 1, int(0.99 * len(lat)))] * 1e3 if lat else 0.0
        figures = self.output.figures()
        self._set_status(
            f"{describe(figures)}; app {rate:3.0f} poses/s, send p99 {p99:5.2f} ms, "
            f"{self.errors} errors",
            error=any(f.startswith(("lost:", "error:")) for f in figures.faults),
        )

    def _set_status(self, text: str, error: bool = False) -> None:
        """The status; ``error``: in the one colour for errors (else the ordinary text's)."""
        if error != self._error:
            self._error = error
            self.status.setStyleSheet(f"color: {palette.ERROR if error else palette.TEXT};")
        if text != self._text:
            self._text = text
            self._show_status()

    def _show_status(self) -> None:
        metrics = QFontMetrics(self.status.font())
        char = metrics.horizontalAdvance("0" * 40) / 40  # a fixed font: every character alike
        width = max(16, int(self.status.contentsRect().width() / max(char, 1.0)))
        lines = status_lines(self._text, width)
        room = max(1, self.status.contentsRect().height() // max(1, metrics.lineSpacing()))
        if len(lines) > room:  # the rest is in the tooltip
            lines = [*lines[: room - 1], lines[room - 1][: width - 1] + "…"]
        self.status.setText("\n".join(lines))
        self.status.setToolTip(self._text)

    def resizeEvent(self, event) -> None:
        super().resizeEvent(event)
        self._show_status()


def status_lines(text: str, width: int) -> list[str]:
    """``text`` in lines of at most ``width`` characters, broken after a value's comma or
    semicolon or before a bracket (never inside one), so that no number is parted from its
    unit; only prose longer than a line (an error message, the simulated puppet's list of
    angles) is broken between its words, a ``name=`` kept with its value."""
    text = re.sub(r"= +", "=\u00a0", text)  # a name= and its value: one piece ("foot_l= +3.1")
    parts, depth, start = [], 0, 0
    for i, ch in enumerate(text):
        if ch == "(" and depth == 0 and i > start and text[i - 1] == " ":
            parts.append(text[start : i - 1])  # a bracket's note may go to the next line
            start = i
        depth += ch == "("
        depth -= ch == ")"
        if ch in ",;" and depth == 0 and text[i + 1 : i + 2] == " ":
            parts.append(text[start : i + 1])
            start = i + 2
    parts.append(text[start:])
    lines: list[str] = []
    for part in parts:
        if lines and len(lines[-1]) + 1 + len(part) <= width:
            lines[-1] += " " + part
        elif len(part) <= width:
            lines.append(part)
        else:  # a number kept with its unit, a p99 with its number ("p99 22.28 ms")
            part = re.sub(r"(\d) +(ms|Hz|s|frames|channels|errors|poses/s)\b", "\\1\u00a0\\2", part)
            part = re.sub(r"\b(p\d\d) +(\d)", "\\1\u00a0\\2", part)
            lines += textwrap.wrap(part, width, break_on_hyphens=False) or [""]
    return lines
