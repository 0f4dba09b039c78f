"""The show's audio on the timeline: a row per audio track under the layers, its waveform drawn
under the layers' clips, on the same seconds (the rows' span: as it grows or shrinks the
waveform follows), from the track's cached peak pyramid (``sound.peaks``: one min/max pair a
pixel column, whatever the zoom). Left of it, the file's name; a muted track is drawn grey and
says so, a file that cannot be played says why in its row. A right-click on a row mutes the
track, sets its gain or offset, or removes it, each an edit (Edit > Add audio… adds one)."""

from __future__ import annotations

import math
from collections.abc import Callable

import numpy as np
from PySide6.QtCore import QLineF, QPointF, QRectF, QSize, Qt, Signal
from PySide6.QtGui import QColor, QContextMenuEvent, QPainter, QPen
from PySide6.QtWidgets import QInputDialog, QMenu, QSizePolicy, QWidget

from penpuppet.gui import palette
from penpuppet.gui.clips import LOOP, TICK, Rows
from penpuppet.gui.session import Session
from penpuppet.show.model import AudioTrack
from penpuppet.show.tracks import GAIN_DB
from penpuppet.sound.peaks import Peaks, file_peaks
from penpuppet.sound.read import AudioError

ROW = 30  # a track's row, as tall as a layer's
SOUND = QColor(palette.BLUE)
MUTED = QColor(palette.LINE).darker(115)
PLAYHEAD = QColor(220, 40, 60)  # as on the layers' rows


def ask_number(
    parent: QWidget, title: str, label: str, value: float, lo: float, hi: float
) -> float | None:
    """A number from the user (None: cancelled). Tests replace this function."""
    got, ok = QInputDialog.getDouble(parent, title, label, value, lo, hi, 2)
    return got if ok else None


def draw_waveform(
    painter: QPainter,
    rect: QRectF,
    peaks: Peaks,
    start: float,
    end: float,
    gain_db: float = 0.0,
    colour: QColor = SOUND,
) -> int:
    """Draws seconds ``start`` to ``end`` of the sound across ``rect``, a vertical line a pixel
    column from its least to its greatest sample (times the gain, within full scale), at least a
    pixel tall where there is sound (silence is a flat line); nothing where the sound is not.
    Returns the columns drawn."""
    columns = max(1, int(rect.width()))
    mins, maxs = peaks.span(start, end, columns)
    there = np.flatnonzero(np.isfinite(mins))
    if not there.size:
        return 0
    scale = 10.0 ** (gain_db / 20.0)
    half = rect.height() / 2 - 1
    mid = rect.top() + rect.height() / 2
    top = mid - np.clip(maxs[there] * scale, -1.0, 1.0) * half
    bottom = mid - np.clip(mins[there] * scale, -1.0, 1.0) * half
    bottom = np.maximum(bottom, top + 1.0)  # a pixel at least: silence shows as a line
    xs = rect.left() + there + 0.5
    lines = [
        QLineF(x, a, x, b)
        for x, a, b in zip(xs.tolist(), top.tolist(), bottom.tolist(), strict=True)
    ]
    painter.setPen(QPen(colour, 1))
    painter.drawLines(lines)
    return len(lines)


class AudioRows(QWidget):
    """The rows of the show's audio tracks. ``lane`` says where the layers' clips are across
    this widget (x and width), so that a second is at the same place in both."""

    changed = Signal()
    message = Signal(str)

    def __init__(
        self, session: Session, rows: Rows, lane: Callable[[], tuple[float, float]]
    ) -> None:
        super().__init__()
        self.session = session
        self.rows = rows
        self.lane = lane
        self.setSizePolicy(QSizePolicy.Policy.Expanding, QSizePolicy.Policy.Fixed)
        self._count = -1
        self.sync()

    def tracks(self) -> tuple[AudioTrack, ...]:
        return self.session.state.audio

    def sync(self) -> None:
        """Room for a row a track (none: the widget takes no room)."""
        n = len(self.tracks())
        if n != self._count:
            self._count = n
            self.setFixedHeight(n * ROW + (2 if n else 0))
            self.setVisible(n > 0)
            self.updateGeometry()

    def sizeHint(self) -> QSize:
        return QSize(200, self.height())

    def peaks(self, track: AudioTrack) -> Peaks | str:
        """The track's pyramid (built once per file, see ``file_peaks``), or why not."""
        path = self.session.audio_path(track)
        if path is None:
            return "not in the show's folder"
        try:
            return file_peaks(path)
        except AudioError as e:
            return e.message

    def lane_rect(self, i: int) -> QRectF:
        x, width = self.lane()
        return QRectF(x, i * ROW + 2, max(width, 1.0), ROW - 4)

    def paintEvent(self, event) -> None:
        s = self.session
        painter = QPainter(self)
        painter.fillRect(self.rect(), QColor(palette.FRAME))
        span = self.rows.span()
        for i, track in enumerate(self.tracks()):
            lane = self.lane_rect(i)
            painter.fillRect(lane, QColor(252, 252, 253))
            painter.setPen(QPen(TICK, 1))
            step = 1.0 if span <= 20 else 5.0
            for k in range(1, math.ceil(span / step)):
                x = lane.left() + k * step / span * lane.width()
                painter.drawLine(QPointF(x, lane.top()), QPointF(x, lane.bottom()))
            if s.loop is not None:
                a, b = (lane.left() + t / span * lane.width() for t in s.loop)
                painter.fillRect(QRectF(a, lane.top(), b - a, lane.height()), LOOP)
            found = self.peaks(track)
            name = track.file.rsplit("/", 1)[-1]
            if isinstance(found, Peaks):
                colour = MUTED if track.mute else SOUND
                start = -track.offset  # the file's time at the lane's left edge
                draw_waveform(painter, lane, found, start, start + span, track.gain_db, colour)
            else:
                painter.setPen(QColor(palette.ERROR))
                painter.drawText(
                    lane.adjusted(6, 0, -4, 0),
                    Qt.AlignmentFlag.AlignVCenter | Qt.AlignmentFlag.AlignLeft,
                    f"cannot be played: {found}",
                )
            label = f"♪ {name}" + ("  (muted)" if track.mute else "")
            room = int(max(lane.left() - 10, 40))
            painter.setPen(QColor(palette.HINT if track.mute else palette.TEXT))
            painter.drawText(
                QRectF(6, lane.top(), room, lane.height()),
                Qt.AlignmentFlag.AlignVCenter | Qt.AlignmentFlag.AlignLeft,
                painter.fontMetrics().elidedText(label, Qt.TextElideMode.ElideMiddle, room),
            )
            x = lane.left() + min(s.time() / span, 1.0) * lane.width()
            painter.setPen(QPen(PLAYHEAD, 1))
            painter.drawLine(QPointF(x, lane.top()), QPointF(x, lane.bottom()))
        painter.end()

    # -- editing -------------------------------------------------------------------------------

    def row_at(self, y: float) -> int | None:
        i = int(y // ROW)
        return i if 0 <= i < len(self.tracks()) else None

    def contextMenuEvent(self, e: QContextMenuEvent) -> None:
        i = self.row_at(e.pos().y())
        if i is not None:
            self.menu_for(i).exec(e.globalPos())

    def menu_for(self, i: int) -> QMenu:
        """What a right-click on track ``i`` offers."""
        track = self.tracks()[i]
        menu = QMenu(self)
        menu.addAction(
            "Unmute" if track.mute else "Mute", lambda: self.edit(i, mute=not track.mute)
        )
        menu.addAction("Gain…", lambda: self._ask(i, "gain_db"))
        menu.addAction("Offset…", lambda: self._ask(i, "offset"))
        menu.addAction("Remove", lambda: self.remove(i))
        return menu

    def _ask(self, i: int, what: str) -> None:
        track = self.tracks()[i]
        if what == "gain_db":
            got = ask_number(
                self, "Gain", "dB (louder +, quieter -):", track.gain_db, -GAIN_DB, GAIN_DB
            )
        else:
            got = ask_number(
                self, "Offset", "where on the show it starts (s):", track.offset, -3600.0, 3600.0
            )
        if got is not None:
            self.edit(i, **{what: got})

    def edit(self, i: int, **changes: float | bool) -> None:
        if self.session.recording is not None:
            self.message.emit("end the recording first")
            return
        try:
            track = self.session.set_audio(i, **changes)  # type: ignore[arg-type]
        except ValueError as e:
            self.message.emit(str(e))
            return
        state = "muted" if track.mute else f"{track.gain_db:+.1f} dB from {track.offset:.2f} s"
        self.message.emit(f"{track.file}: {state}")
        self.changed.emit()

    def remove(self, i: int) -> None:
        if self.session.recording is not None:
            self.message.emit("end the recording first")
            return
        name = self.tracks()[i].file
        self.session.remove_audio(i)
        self.message.emit(f"{name}: removed from the show (undo brings it back)")
        self.changed.emit()
