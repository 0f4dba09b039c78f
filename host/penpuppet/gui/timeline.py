"""Time control at the bottom: record, play, pause, the slider, loop and speed, the layers with
their takes as clips, and the selected layer's curves.

The slider advances while playing or recording; dragging it scrubs (the composed show plays at
the slider, so the right moment can be found). Recording starts at the slider: dragged back,
the new take is composed with what is there (earlier layers play meanwhile); left at the end,
it appends. Loop plays the marked range over and over (marked by dragging on an empty part of a
layer's row; the selected clip, or the whole show, when none is marked), at the speed chosen.
The layer table (``layer_table``) sets each layer's name, colour, mask, mode, weight, mute,
solo and key set, and shows its takes as clips (see ``clips``); the buttons beside it add,
remove, duplicate and reorder layers. Under the layers, a row per audio track shows its
waveform on the same seconds (see ``waveform``). The selected layer's curves are drawn under
them (see ``curves``), their channel picked beside the layers.
"""

from __future__ import annotations

from PySide6.QtCore import QPoint, Qt, Signal
from PySide6.QtWidgets import (
    QCheckBox,
    QComboBox,
    QGridLayout,
    QHBoxLayout,
    QLabel,
    QPushButton,
    QSlider,
    QVBoxLayout,
    QWidget,
)

from penpuppet.gui.arrange import Clip
from penpuppet.gui.curves import ALL, Curves
from penpuppet.gui.layer_table import TAKES, LayerTable
from penpuppet.gui.session import Session
from penpuppet.gui.waveform import AudioRows
from penpuppet.perform.layers import channels

STEPS = 10000  # slider resolution
SPEEDS = ("0.25x", "0.5x", "1x", "1.5x", "2x")


class Timeline(QWidget):
    changed = Signal()
    message = Signal(str)

    def __init__(self, session: Session, parent: QWidget | None = None) -> None:
        super().__init__(parent)
        self.session = session
        self.record = QPushButton("● Record")
        self.record.setCheckable(True)
        self.play = QPushButton("▶ Play")
        self.pause = QPushButton("❚❚ Pause")
        self.loop = QCheckBox("Loop")
        self.speed = QComboBox()
        self.speed.addItems(SPEEDS)
        self.speed.setCurrentText("1x")
        self.slider = QSlider(Qt.Orientation.Horizontal)
        self.slider.setRange(0, STEPS)
        self.time_label = QLabel("0.00 s")
        self.time_label.setMinimumWidth(160)
        self.layers = LayerTable(session, self)
        self.add_layer = QPushButton("+ Layer")
        self.remove_layer = QPushButton("- Layer")
        self.duplicate_layer = QPushButton("Duplicate")
        self.layer_up = QPushButton("Up")
        self.layer_down = QPushButton("Down")
        self.channel = QComboBox()
        self.channel.setToolTip("the channel the curves below show")
        self.curves = Curves(session)
        row = QHBoxLayout()
        for w in (self.record, self.play, self.pause):
            row.addWidget(w)
        row.addWidget(self.slider, 1)
        row.addWidget(self.time_label)
        row.addWidget(self.loop)
        row.addWidget(self.speed)
        layers_row = QHBoxLayout()
        layers_row.addWidget(self.layers, 1)
        buttons = QGridLayout()
        buttons.addWidget(self.add_layer, 0, 0)
        buttons.addWidget(self.remove_layer, 0, 1)
        buttons.addWidget(self.duplicate_layer, 1, 0)
        ups = QHBoxLayout()
        ups.addWidget(self.layer_up)
        ups.addWidget(self.layer_down)
        buttons.addLayout(ups, 1, 1)
        buttons.addWidget(QLabel("curves:"), 2, 0)
        buttons.addWidget(self.channel, 2, 1)
        buttons.setRowStretch(3, 1)
        layers_row.addLayout(buttons)
        box = QVBoxLayout(self)
        box.setContentsMargins(6, 2, 6, 6)
        box.addLayout(row)
        box.addLayout(layers_row)
        self.audio = AudioRows(session, self, self._audio_lane)
        self.audio.changed.connect(self.changed)
        self.audio.message.connect(self.message)
        box.addWidget(self.audio)
        box.addWidget(self.curves, 1)  # a tall window's room goes to the curves
        self._scale = 1.0  # seconds the slider and the clip rows span
        self._held: float | None = None  # the span held while a clip is dragged
        self.selected: Clip | None = None  # the clip selected on the rows
        self._filling = False
        self._said_layer = False  # the layer being recorded into was told
        self._key_sets_seen = session.state.key_sets
        self.record.toggled.connect(self._on_record)
        self.play.clicked.connect(self._on_play)
        self.pause.clicked.connect(self._on_pause)
        self.loop.toggled.connect(self._on_loop)
        self.speed.currentTextChanged.connect(self._on_speed)
        self.record.setToolTip("record from the slider: perform on the panel, or drag a joint (R)")
        self.play.setToolTip("play from the slider (Space)")
        self.pause.setToolTip("pause (Space); a recording ends")
        self.loop.setToolTip(
            "play the loop range over and over: drag on an empty part of a layer's row to mark "
            "it (else the selected clip, or the whole show)"
        )
        self.speed.setToolTip("playback speed (a take is recorded in real time)")
        self.add_layer.setToolTip("a new layer on top")
        self.remove_layer.setToolTip("remove the selected layer and its takes (undo: back)")
        self.duplicate_layer.setToolTip("a copy of the selected layer, its takes too")
        self.layer_up.setToolTip("move the selected layer earlier (under the others)")
        self.layer_down.setToolTip("move the selected layer later (over the others)")
        self.slider.sliderMoved.connect(self._on_scrub)
        self.slider.sliderPressed.connect(lambda: self._on_scrub(self.slider.value()))
        self.layers.changed.connect(self.changed)
        self.layers.message.connect(self.message)
        self.layers.layer_chosen.connect(self._on_chosen)
        self.add_layer.clicked.connect(self.layers.add_layer)
        self.remove_layer.clicked.connect(self.layers.remove_layer)
        self.duplicate_layer.clicked.connect(self.layers.duplicate_layer)
        self.layer_up.clicked.connect(lambda: self.layers.move_layer(-1))
        self.layer_down.clicked.connect(lambda: self.layers.move_layer(1))
        self.channel.currentTextChanged.connect(self._on_channel)
        self.refresh()

    # -- the clip rows -------------------------------------------------------------------------

    def span(self) -> float:
        """The seconds the clip rows span (as the slider does), held still during a drag."""
        return self._held if self._held is not None else self._scale

    def hold_span(self, on: bool) -> None:
        self._held = self._scale if on else None

    def _audio_lane(self) -> tuple[float, float]:
        """Where the layers' clips are across the audio rows: their column of the table."""
        table = self.layers
        at = table.viewport().mapTo(self, QPoint(table.columnViewportPosition(TAKES), 0))
        return float(self.audio.mapFrom(self, at).x()), float(table.columnWidth(TAKES))

    # -- transport -----------------------------------------------------------------------------

    def _on_record(self, on: bool) -> None:
        s = self.session
        if on and s.recording is None:
            before = s.mode
            try:
                s.mode = "perform"
                s.start_recording()
            except ValueError as e:
                s.mode = before
                self.message.emit(str(e))
                self.record.setChecked(False)
                return
            self._said_layer = False
            self.message.emit(
                "armed: the take starts with the first stroke on the panel or the first joint "
                "dragged (R ends it)"
            )
        elif not on and s.recording is not None:
            take = s.stop_recording()
            self.message.emit(
                f"a {take.end - take.start:.2f} s take in layer {s.layer_name!r}"
                if take
                else "nothing was performed: no take"
            )
        self.changed.emit()

    def _on_play(self) -> None:
        s = self.session
        s.mode = "perform"
        if s.transport.position(s.clock()) >= s.transport.end:
            s.seek(s.transport.loop[0] if s.transport.loop else 0.0)
        s.play()
        self.changed.emit()

    def _on_loop(self, on: bool) -> None:
        s = self.session
        if not on:
            s.set_loop(None)
        elif s.loop is None:
            span = None
            if self.selected is not None:
                take = s.take(self.selected)
                span = (take.start, take.end)
            elif s.show is not None and s.show.duration > 0:
                span = (0.0, s.show.duration)
            if span is None or not span[0] < span[1]:
                self.message.emit("nothing to loop yet: record a take first")
                self.loop.setChecked(False)
                return
            s.set_loop(span)
            self.message.emit(f"loop {span[0]:.2f} to {span[1]:.2f} s")
        self.changed.emit()

    def _on_speed(self, text: str) -> None:
        self.session.set_speed(float(text.rstrip("x")))
        self.message.emit(f"playing at {text} speed")
        self.changed.emit()

    def _on_pause(self) -> None:
        if self.session.recording is not None:
            self.record.setChecked(False)
        self.session.pause()
        self.changed.emit()

    def _on_scrub(self, value: int) -> None:
        s = self.session
        s.mode = "perform"
        s.scrub(value / STEPS * self._scale)  # paused, a snippet of the sound there
        self.changed.emit()

    # -- layers --------------------------------------------------------------------------------

    def _on_chosen(self) -> None:
        """Another layer is the current one: the curves' picker lists its channels."""
        self._filling = True
        self._fill_channels()
        self._filling = False

    def _on_channel(self, text: str) -> None:
        if not self._filling and text:
            self.curves.channel = text
            self.curves.update()

    def refresh(self) -> None:
        """Shows the session's layers (see ``LayerTable.refresh``), the selected layer's
        channels and the playhead."""
        s = self.session
        self._filling = True
        self.layers.refresh()
        self.audio.sync()
        self._fill_channels()
        if self.selected is not None:
            try:
                s.take(self.selected)
            except KeyError:
                self.selected = None  # undone, or removed
        self._filling = False
        self.tick()

    def _fill_channels(self) -> None:
        """The curves' channel picker: every channel the selected layer drives."""
        s = self.session
        rig = s.rig or s.state.basis
        try:
            mask = s.layer().mask
        except KeyError:
            mask = None
        names = [ALL] + [c for c in channels(rig) if mask is None or c in mask] if rig else [ALL]
        if [self.channel.itemText(i) for i in range(self.channel.count())] != names:
            self.channel.clear()
            self.channel.addItems(names)
        if self.curves.channel not in names:
            self.curves.channel = ALL
        self.channel.setCurrentText(self.curves.channel)

    def tick(self) -> None:
        """Follows the playhead (called by the window's frame timer), and the key sets."""
        s = self.session
        if s.state.key_sets is not self._key_sets_seen:  # made, or undone: the panel column
            self._key_sets_seen = s.state.key_sets
            self.refresh()
            return
        t = s.time()
        duration = s.show.duration if s.show is not None else 0.0
        self._scale = max(duration, t, 1.0) * (1.1 if s.recording else 1.0)
        if not self.slider.isSliderDown():
            self.slider.blockSignals(True)
            self.slider.setValue(round(min(t / self._scale, 1.0) * STEPS))
            self.slider.blockSignals(False)
        rec, take = s.recording, s.take_time()
        if rec is not None and take is None:
            self.time_label.setText(f"● armed at {t:.2f} s")
        elif rec is not None and take is not None:
            self.time_label.setText(f"● REC {rec.layer}  {take:.2f} s")
            if not self._said_layer:  # the first stroke placed the take: say where
                self._said_layer = True
                self.message.emit(f"recording into layer {rec.layer!r} from {rec.start:.2f} s")
        else:
            state = "▶ " if s.transport.playing else ""
            self.time_label.setText(f"{state}{t:5.2f} / {duration:.2f} s")
        if self.loop.isChecked() != (s.loop is not None):
            self.loop.blockSignals(True)
            self.loop.setChecked(s.loop is not None)
            self.loop.blockSignals(False)
        self.layers.update_lanes()
        self.audio.update()
        if self.record.isChecked() != (s.recording is not None):
            self.record.blockSignals(True)
            self.record.setChecked(s.recording is not None)
            self.record.blockSignals(False)
        self.curves.update()
