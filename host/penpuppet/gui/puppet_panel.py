"""The puppet mirror: choose an output, connect, watch its status, and stop it at once.

The outputs are the command line's (``sim``, ``pca9685:BUS``, ``feetech:PORT[@BAUD]``,
``link:PORT[@BAUD]``); every one but ``sim`` goes through the puppet's calibration and safety
layer, starting softly. STOP (or Esc anywhere in the window) halts motion at once: the output
goes to its safe state (PWM off, bus servos limp, the firmware relaxed) and takes no more poses
until connected again.
"""

from __future__ import annotations

import time
from collections import deque

from PySide6.QtCore import Signal
from PySide6.QtGui import QFont
from PySide6.QtWidgets import (
    QComboBox,
    QHBoxLayout,
    QLabel,
    QPushButton,
    QVBoxLayout,
    QWidget,
)

from penpuppet.gui.session import Session
from penpuppet.puppet import OutputError, open_output
from penpuppet.puppet.backend import Output
from penpuppet.puppet.files import puppet_for
from penpuppet.rig.model import Rig
from penpuppet.rig.pose import Pose

SPECS = ("sim", "pca9685:sim", "feetech:/dev/ttyUSB0", "link:/dev/ttyACM0", "pca9685:1")


class PuppetPanel(QWidget):
    message = Signal(str)

    def __init__(self, session: Session, spec: str = "sim", parent: QWidget | None = None) -> None:
        super().__init__(parent)
        self.session = session
        self.output: Output | None = None
        self.rig: Rig | None = None  # the rig the output's channels were mapped on
        self.errors = 0
        self._sent: deque[float] = deque(maxlen=100)
        self._latency: deque[float] = deque(maxlen=100)
        self.spec = QComboBox()
        self.spec.setEditable(True)
        self.spec.addItems(SPECS)
        self.spec.setCurrentText(spec)
        self.spec.setToolTip("sim, pca9685:BUS, feetech:PORT[@BAUD] or link:PORT[@BAUD]")
        self.connect_button = QPushButton("Connect")
        self.stop_button = QPushButton("STOP")
        font = QFont(self.font())
        font.setPointSize(font.pointSize() + 6)
        font.setBold(True)
        self.stop_button.setFont(font)
        self.stop_button.setMinimumHeight(56)
        self.stop_button.setStyleSheet(
            "QPushButton { background: #d22b36; color: white; border-radius: 8px; }"
            "QPushButton:pressed { background: #a01a24; }"
        )
        self.stop_button.setToolTip("halt the puppet at once (Esc)")
        self.status = QLabel("not connected")
        self.status.setWordWrap(True)
        row = QHBoxLayout()
        row.addWidget(self.spec, 1)
        row.addWidget(self.connect_button)
        box = QVBoxLayout(self)
        box.addLayout(row)
        box.addWidget(self.stop_button)
        box.addWidget(self.status)
        box.addStretch(1)
        self.connect_button.clicked.connect(self.connect_output)
        self.stop_button.clicked.connect(self.stop)

    @property
    def connected(self) -> bool:
        return self.output is not None

    def connect_output(self) -> bool:
        self.stop()
        show = self.session.show
        if show is None:
            self.status.setText("draw a character first")
            return False
        spec = self.spec.currentText().strip()
        try:
            # the show's puppets, each checked against the drawing as it is now
            puppets = {b: puppet_for(show.rig, b, show.puppet) for b in show.puppet}
            self.output = open_output(spec, show.rig, puppets)
            self.rig = show.rig
        except (OutputError, ValueError, OSError) as e:
            self.output = None
            self.status.setText(f"cannot connect: {e}")
            self.message.emit(f"{spec}: {e}")
            return False
        self.errors = 0
        self.status.setText(f"{spec}: connected")
        self.message.emit(f"puppet on {spec}")
        return True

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
            self.status.setText(f"stopped: {e}")
            self.message.emit(f"the puppet output stopped: {e}")
            return
        now = time.perf_counter()
        self._latency.append(now - t0)
        self._sent.append(now)

    def stop(self) -> None:
        """Halts at once: the output's safe state, and no more poses until connected again."""
        out, self.output = self.output, None
        if out is not None:
            out.stop()
            self.status.setText("stopped: safe state (press Connect to go on)")
            self.message.emit("puppet stopped")

    def refresh(self) -> None:
        if self.output is None:
            return
        sent = list(self._sent)
        rate = (len(sent) - 1) / (sent[-1] - sent[0]) if len(sent) > 1 and sent[-1] > sent[0] else 0
        lat = sorted(self._latency)
        p99 = lat[min(len(lat) - 1, int(0.99 * len(lat)))] * 1e3 if lat else 0.0
        self.status.setText(
            f"{self.output.status()}\n{rate:.0f} poses/s from the app, "
            f"send p99 {p99:.2f} ms, {self.errors} errors"
        )
