"""The show's sound in the app, on miniaudio's null device (as CI has no sound card): playing
the show plays its audio and the playhead is the audio device's position (a device that does
not pull holds the show still); pause, seek and a scrub's snippet act on the sound; a take
recorded over the sound lines up with it; a show whose sound cannot be played says so once and
plays on its own clock."""

from __future__ import annotations

import os
import time
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
import soundfile

os.environ.setdefault("QT_QPA_PLATFORM", "offscreen")

from conftest import run_cli, wait_for
from penpuppet.gui.playback import AudioTransport, ShowSound
from penpuppet.gui.session import Session
from penpuppet.show.files import load_show
from penpuppet.show.model import AudioTrack, Show
from penpuppet.sound.clock import AudioClock
from penpuppet.sound.device import AudioDevice

RATE = 16_000


class Heard(AudioDevice):
    """The null device, keeping the loudest sample of each pull (what a speaker would play)."""

    def start(self, clock: AudioClock) -> None:
        self.clock = clock
        self.loudest: list[float] = []
        pull = clock.callback

        def heard(frames: int) -> np.ndarray:
            out = pull(frames)
            self.loudest.append(float(np.abs(out).max()) if out.size else 0.0)
            return out

        clock.callback = heard  # type: ignore[method-assign]
        super().start(clock)


class Stalled(AudioDevice):
    """The null device opened and never started: its clock is never pulled."""

    def start(self, clock: AudioClock) -> None:
        self.clock = clock


def voiced_walk(folder: Path, file: str = "voice.wav") -> Show:
    """The walk with a track: half a second of silence, then a loud tone to 4 s."""
    t = np.arange(4 * RATE) / RATE
    wave = np.where(t >= 0.5, 0.5 * np.sin(2 * np.pi * 300 * t), 0.0)
    soundfile.write(folder / "voice.wav", wave, RATE)
    return replace(load_show("walk"), folder=str(folder), audio=(AudioTrack(file),))


def session_with_sound(show: Show, device=Heard) -> tuple[Session, ShowSound]:
    s = Session.of_show(show, time.monotonic)
    sound = ShowSound("null", time.monotonic, device)
    s.attach_sound(sound)
    s.mode = "perform"
    return s, sound


def test_playing_plays_the_sound_and_the_playhead_is_the_devices_position(tmp_path) -> None:
    s, sound = session_with_sound(voiced_walk(tmp_path))
    clock, device = sound.clock, sound.device
    assert isinstance(s.transport, AudioTransport) and clock is not None
    assert isinstance(device, Heard) and not clock.playing
    s.seek(1.0)
    s.play()
    assert clock.playing
    assert wait_for(lambda: clock.consumed > RATE // 5)  # a fifth of a second played
    for _ in range(20):
        before = clock.position()
        t = s.time()
        after = clock.position()
        assert before - 1e-3 <= t <= after + 1e-6  # (a read of the wall clock apart)
    assert s.time() > 1.0 and max(device.loudest) > 0.3  # the tone was played
    s.pause()
    assert not clock.playing
    stood = s.time()
    pulls = clock.pulls
    assert wait_for(lambda: clock.pulls > pulls + 3)
    assert s.time() == stood  # paused: the device takes silence, the playhead stands
    played = len(device.loudest)
    assert wait_for(lambda: len(device.loudest) > played + 3)
    assert max(device.loudest[played:]) == 0.0
    # dragged while paused: a snippet of the sound there, then silence again
    s.scrub(2.0)
    assert s.time() == 2.0
    assert wait_for(lambda: max(device.loudest[played:]) > 0.3)
    # played again from there: the sound goes on from where the playhead is
    s.play()
    assert wait_for(lambda: s.time() > 2.05)
    assert clock.position() >= 2.0
    s.pause()


def test_a_device_that_does_not_pull_holds_the_show_still(tmp_path) -> None:
    s, sound = session_with_sound(voiced_walk(tmp_path), Stalled)
    s.play()
    wall = time.monotonic()
    assert not wait_for(lambda: s.time() > 0.0, timeout=0.2)  # no second clock runs on
    assert time.monotonic() - wall >= 0.2 and s.transport.playing
    assert sound.clock is not None and sound.clock.pulls == 0
    s.pause()


def test_a_take_recorded_over_the_sound_lines_up_with_it(tmp_path) -> None:
    s, sound = session_with_sound(voiced_walk(tmp_path))
    clock = sound.clock
    assert clock is not None
    s.seek(0.3)
    s.start_recording("panel")
    assert isinstance(s.transport, AudioTransport)  # the take's clock is the sound's too
    checked = 0
    for k in range(12):
        before = clock.position() if k else 0.3  # (the first stroke starts the sound)
        s.perform(0.2 + 0.05 * k, 0.5, 1.0, 1)
        after = clock.position()
        rec = s.recording
        assert rec is not None
        if len(rec.rows) > checked:  # the sample's time on the show is where the sound was
            checked = len(rec.rows)
            assert before - 1e-3 <= rec.rows[-1][0] + rec.start <= after + 1e-6
        time.sleep(0.02)
    assert checked >= 10
    device = sound.device
    assert isinstance(device, Heard) and max(device.loudest) > 0.3  # the sound played
    take = s.stop_recording()
    assert take is not None and take.start == pytest.approx(0.3)
    assert not clock.playing  # the recording's end pauses the sound


def test_sound_that_cannot_be_played_is_said_and_the_show_plays_on(tmp_path) -> None:
    s, sound = session_with_sound(voiced_walk(tmp_path, "gone.wav"))
    assert sound.clock is None and not isinstance(s.transport, AudioTransport)
    assert sound.problem is not None and "gone.wav" in sound.problem
    s.play()
    assert wait_for(lambda: s.time() > 0.05)  # its own clock
    s.pause()


def test_the_window_plays_the_shows_sound_and_says_when_it_cannot(qtbot, tmp_path) -> None:
    pytest.importorskip("PySide6")
    pytest.importorskip("pytestqt")
    from penpuppet.gui.window import MainWindow, make_window

    show = voiced_walk(tmp_path)
    w = make_window(show, audio_device="null")
    qtbot.addWidget(w)
    w.show()
    qtbot.waitExposed(w)
    sound = w.session.sound
    assert sound is not None and sound.clock is not None and sound.device is not None
    assert sound.device.is_null
    w.timeline.play.click()
    assert sound.clock.playing
    qtbot.waitUntil(lambda: w.session.time() > 0.3, timeout=3000)
    w.timeline.pause.click()
    assert not sound.clock.playing
    MainWindow.ask = lambda self, title, text, buttons: "Discard"  # type: ignore[method-assign]
    w.load(replace(show, audio=(AudioTrack("gone.wav"),)), None)
    w.frame()
    assert "the show plays without its sound" in w.statusBar().currentMessage()
    w.close()
    assert sound.device is None  # let go with the window


def test_gui_lists_the_audio_devices() -> None:
    listed = run_cli("gui", "--audio-device", "list")
    assert listed.returncode == 0 and "null" in listed.stdout


# -- tracks added, muted, moved and removed in the app ---------------------------------------------


def test_audio_is_added_copied_beside_the_show_and_edited_each_an_undoable_edit(tmp_path) -> None:
    elsewhere = tmp_path / "elsewhere"
    elsewhere.mkdir()
    voiced_walk(elsewhere)  # (writes elsewhere/voice.wav)
    s, sound = session_with_sound(load_show("walk"))
    with pytest.raises(ValueError, match="save the show first"):
        s.add_audio(str(elsewhere / "voice.wav"))
    show_dir = tmp_path / "show"
    show_dir.mkdir()
    s.save(show_dir / "mine.json")
    (elsewhere / "notes.txt").write_text("not a sound")
    with pytest.raises(ValueError, match="not an audio file"):
        s.add_audio(str(elsewhere / "notes.txt"))
    track = s.add_audio(str(elsewhere / "voice.wav"))
    assert track == AudioTrack("mine-audio/voice.wav")
    assert (show_dir / "mine-audio" / "voice.wav").read_bytes() == (
        elsewhere / "voice.wav"
    ).read_bytes()
    assert isinstance(s.transport, AudioTransport) and sound.clock is not None  # it plays
    s.set_audio(0, offset=1.5, gain_db=-6.0)
    assert s.state.audio[0] == AudioTrack("mine-audio/voice.wav", 1.5, -6.0)
    assert sound.clock is not None and sound.clock.program.tracks[0].offset == 1.5
    with pytest.raises(ValueError, match="gain runs from -60 to 60"):
        s.set_audio(0, gain_db=80.0)
    s.set_audio(0, mute=True)  # every track muted: no sound, the transport's own clock
    assert sound.clock is None and not isinstance(s.transport, AudioTransport)
    s.undo()
    assert not s.state.audio[0].mute and sound.clock is not None
    s.remove_audio(0)
    assert s.state.audio == () and sound.clock is None
    s.undo()
    saved = s.save(show_dir / "mine.json")
    assert saved.audio == (AudioTrack("mine-audio/voice.wav", 1.5, -6.0),)
    checked = run_cli("check", str(show_dir / "mine.json"))
    assert checked.returncode == 0, checked.stderr


def test_the_audio_rows_menu_mutes_sets_the_gain_and_removes(qtbot, tmp_path, monkeypatch) -> None:
    pytest.importorskip("pytestqt")
    from penpuppet.gui import waveform
    from penpuppet.gui.window import MainWindow, make_window

    monkeypatch.setattr(MainWindow, "ask", lambda self, title, text, buttons: "Discard")
    monkeypatch.setenv("XDG_STATE_HOME", str(tmp_path / "state"))
    w = make_window(voiced_walk(tmp_path), audio_device="null")
    qtbot.addWidget(w)
    w.resize(1280, 800)
    w.show()
    qtbot.waitExposed(w)
    rows = w.timeline.audio

    def act(text: str) -> None:
        (action,) = [a for a in rows.menu_for(0).actions() if a.text() == text]
        action.trigger()

    act("Mute")
    assert w.session.state.audio[0].mute and "muted" in w.statusBar().currentMessage()
    image = rows.grab().toImage()
    x, width = rows.lane()
    loud = round(x + 2.0 / w.timeline.span() * width)
    grey = sum(image.pixel(loud, y) == waveform.MUTED.rgb() for y in range(image.height()))
    assert grey >= 10  # drawn as muted
    act("Unmute")
    monkeypatch.setattr(waveform, "ask_number", lambda *a: -12.0)
    act("Gain…")
    assert w.session.state.audio[0].gain_db == -12.0
    monkeypatch.setattr(waveform, "ask_number", lambda *a: None)  # cancelled: nothing
    act("Offset…")
    assert w.session.state.audio[0].offset == 0.0
    act("Remove")
    assert w.session.state.audio == ()
    w.frame()
    assert not rows.isVisible()
    # Edit > Add audio… once the show is saved
    from PySide6.QtWidgets import QFileDialog

    w.session.save(tmp_path / "walked.json")
    monkeypatch.setattr(
        QFileDialog, "getOpenFileName", lambda *a, **k: (str(tmp_path / "voice.wav"), "")
    )
    (entry,) = [
        a for m in w.menuBar().actions() for a in m.menu().actions() if a.text() == "Add audio…"
    ]
    entry.trigger()
    assert w.session.state.audio == (AudioTrack("voice.wav"),)  # already beside the show
    assert rows.isVisible()
    w.close()


def test_pen_pressure_opens_the_jaw_while_hello_says_its_line(tmp_path) -> None:
    """A layer on the jaw whose weight is the pen's pressure, performed while the voice plays:
    pressing harder opens the mouth, live and in the take recorded."""
    from penpuppet.rig.pose import ANGLES, Pose

    s, sound = session_with_sound(load_show("hello"))
    clock = sound.clock
    assert clock is not None  # hello's voice, found beside the bundled show
    rig = s.rig
    assert rig is not None
    jaw = ANGLES + rig.index["jaw"]
    lo, hi = rig.limits[rig.index["jaw"]]
    shut = float(rig.rest.values[jaw])
    wide = lo if abs(lo - shut) > abs(hi - shut) else hi  # the far end of its range
    s.set_layer("mouth", mute=True)  # (the lip-synced mouth left out, to see the pen alone)
    s.add_key_set()
    values = rig.rest.values.copy()
    values[jaw] = wide
    s.commit(replace(s.state, pose=Pose(values)))
    s.bind((0, 0))  # one key: the mouth wide open, wherever the pen is
    layer = s.add_layer(mask={"jaw"})
    s.set_layer(layer, weight_from="pressure")
    s.layer_name = layer
    s.start_recording("panel")
    pressed = []
    for k in range(12):
        pressure = 0.9 if k % 2 else 0.2
        s.perform(0.5, 0.5, pressure, 1)
        pose = s.shown_pose()
        assert pose is not None
        pressed.append((pressure, float(pose.values[jaw])))
        time.sleep(0.02)
    assert clock.playing and clock.consumed > 0  # the voice played meanwhile
    for pressure, angle in pressed:  # live: as far open as the pen presses
        assert angle == pytest.approx(shut + pressure * (wide - shut), abs=1e-6)
    take = s.stop_recording()
    assert take is not None and not clock.playing
    rec_layer = s.layer(layer)
    assert rec_layer.weight_from == "pressure" and rec_layer.takes == (take,)
    # played back: the jaw opens where the pen pressed hard, and less where it pressed lightly
    composer = s.show.composer
    times = (take.start + take.samples.t)[:-1]  # (the take's end: it plays no more)
    angles = [float(composer.pose_at(float(t)).values[jaw]) for t in times]
    pressures = take.samples.pressure[:-1]
    light = [a for a, p in zip(angles, pressures, strict=True) if p < 0.5]
    hard = [a for a, p in zip(angles, pressures, strict=True) if p > 0.5]
    assert light and hard
    assert min(abs(a - shut) for a in hard) > max(abs(a - shut) for a in light)
