"""The show's audio on the app's timeline, offscreen: a row per track under the layers, its
waveform drawn from the peak pyramid on the same seconds as the clips, loud parts tall and
silence flat, following the rows' span, a muted track grey, a file that cannot be played said."""

from __future__ import annotations

import os
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
import soundfile

os.environ.setdefault("QT_QPA_PLATFORM", "offscreen")
pytest.importorskip("PySide6")
pytest.importorskip("pytestqt")

from PySide6.QtCore import QPoint, QRectF
from PySide6.QtGui import QColor, QImage, QPainter

from penpuppet.gui.layer_table import TAKES
from penpuppet.gui.panel import Panel
from penpuppet.gui.waveform import MUTED, ROW, SOUND, draw_waveform
from penpuppet.gui.window import MainWindow, make_window
from penpuppet.show.files import load_show
from penpuppet.show.model import AudioTrack
from penpuppet.sound.peaks import Peaks
from penpuppet.sound.read import Sound

RATE = 8000


@pytest.fixture(autouse=True)
def no_questions(monkeypatch, tmp_path):
    monkeypatch.setattr(MainWindow, "ask", lambda self, title, text, buttons: "Discard")
    monkeypatch.setattr(Panel, "confirm", lambda self, title, text, yes: True)
    monkeypatch.setenv("XDG_STATE_HOME", str(tmp_path / "state"))


def quiet_loud_quiet() -> np.ndarray:
    """A second of silence, a second of a loud tone, a second of a soft one."""
    t = np.arange(RATE) / RATE
    tone = np.sin(2 * np.pi * 200 * t)
    return np.concatenate([np.zeros(RATE), 0.9 * tone, 0.1 * tone]).astype(np.float32)


def heights(image: QImage, colour: QColor, top: int = 0, bottom: int | None = None) -> np.ndarray:
    """How many pixels of each column of ``image`` (rows ``top`` to ``bottom``) are ``colour``."""
    bottom = image.height() if bottom is None else bottom
    want = colour.rgb()
    return np.array(
        [sum(image.pixel(x, y) == want for y in range(top, bottom)) for x in range(image.width())]
    )


def drawn(peaks: Peaks, start: float, end: float, **kw) -> QImage:
    image = QImage(300, 60, QImage.Format.Format_RGB32)
    image.fill(QColor("white"))
    painter = QPainter(image)
    draw_waveform(painter, QRectF(0, 0, 300, 60), peaks, start, end, **kw)
    painter.end()
    return image


def test_loud_parts_are_tall_silence_is_flat_and_nothing_is_drawn_past_the_sound(qtbot) -> None:
    peaks = Peaks.of(Sound(quiet_loud_quiet()[:, None], RATE))
    h = heights(drawn(peaks, 0.0, 3.0), SOUND)  # 100 columns a second
    assert ((h[:98] >= 1) & (h[:98] <= 2)).all()  # silence: a flat line
    assert (h[102:198] >= 50).all()  # the loud tone fills most of the 60 pixels
    assert (h[202:298] >= 4).all() and (h[202:298] <= 8).all()  # the soft one, a ninth of it
    # zoomed out (six seconds across the same width) the sound takes the left half; nothing
    # is drawn where there is none
    h = heights(drawn(peaks, 0.0, 6.0), SOUND)
    assert (h[52:98] >= 50).all() and (h[152:] == 0).all()
    # the track's gain: 20 dB louder, the soft tone is as tall as the loud one was
    h = heights(drawn(peaks, 0.0, 3.0, gain_db=20.0), SOUND)
    assert (h[202:298] >= 50).all()


def voiced_walk(folder: Path, *, mute: bool = False, offset: float = 0.5):
    soundfile.write(folder / "voice.wav", quiet_loud_quiet(), RATE)
    track = AudioTrack("voice.wav", offset, 0.0, mute)
    return replace(load_show("walk"), folder=str(folder), audio=(track,))


def open_window(qtbot, show) -> MainWindow:
    w = make_window(show)
    qtbot.addWidget(w)
    w.resize(1280, 800)
    w.show()
    qtbot.waitExposed(w)
    w.frame()
    return w


def lane_image(w: MainWindow) -> tuple[QImage, int, int]:
    """The audio row as drawn, and where its lane is across it (x, width)."""
    rows = w.timeline.audio
    image = rows.grab().toImage()
    x, width = rows.lane()
    return image, round(x), round(width)


def test_the_timeline_shows_the_tracks_waveform_under_the_layers_clips(qtbot, tmp_path) -> None:
    show = voiced_walk(tmp_path)
    w = open_window(qtbot, show)
    rows, table = w.timeline.audio, w.timeline.layers
    assert rows.isVisible() and rows.height() == ROW + 2
    # the lane is the clips' column: a second is at the same x on both
    clips = table.cellWidget(0, TAKES)
    lane_x = rows.mapToGlobal(QPoint(round(rows.lane()[0]), 0)).x()
    assert abs(lane_x - clips.mapToGlobal(QPoint(0, 0)).x()) <= 1
    assert abs(rows.lane()[1] - clips.width()) <= 1
    image, x, width = lane_image(w)
    span = w.timeline.span()
    h = heights(image, SOUND)

    def at(t: float) -> int:
        return x + int(t / span * width)

    # the file starts half a second in: silence to 1.5 s, loud to 2.5 s, soft to 3.5 s
    assert h[at(0.2)] == 0  # before the track
    assert 1 <= h[at(1.0)] <= 2  # the silence at its start: a flat line
    assert h[at(2.0)] >= 15 and h[at(3.0)] < h[at(2.0)] / 3
    # armed to record, the rows span a tenth more: the waveform follows them
    w.timeline.record.click()
    w.frame()
    assert w.session.recording is not None and w.timeline.span() > span * 1.05
    image, x, width = lane_image(w)
    span = w.timeline.span()
    h2 = heights(image, SOUND)
    # (drawn on the old span, 1.4 s would be loud and 2.4 s soft)
    assert h2[at(1.4)] <= 2 and h2[at(2.4)] >= 15
    w.timeline.record.click()
    w.close()


def test_a_muted_track_is_drawn_grey_and_a_missing_file_says_so(qtbot, tmp_path) -> None:
    w = open_window(qtbot, voiced_walk(tmp_path, mute=True, offset=0.0))
    image, x, width = lane_image(w)
    loud = x + int(1.5 / w.timeline.span() * width)
    assert heights(image, SOUND)[loud] == 0 and heights(image, MUTED)[loud] >= 15
    w.close()
    (tmp_path / "voice.wav").unlink()
    gone = voiced_walk(tmp_path)
    (tmp_path / "voice.wav").unlink()
    w = open_window(qtbot, gone)
    assert w.timeline.audio.peaks(gone.audio[0]) == "not in the show's folder"
    image, x, width = lane_image(w)
    assert heights(image, SOUND).max() == 0
    w.close()


def test_a_show_without_audio_has_no_audio_rows(qtbot) -> None:
    w = open_window(qtbot, load_show("walk"))
    assert not w.timeline.audio.isVisible() and w.timeline.audio.height() == 0
    w.close()


def test_bench_measures_the_waveform_drawn() -> None:
    import json

    from conftest import run_cli

    result = run_cli("bench", "--only", "waveform", "--quick")
    assert result.returncode == 0, result.stderr
    assert json.loads(result.stdout)["waveform_draw_ms"] > 0
