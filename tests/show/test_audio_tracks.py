"""A show's audio tracks (format version 3): saved relative to the show as skins are, read back
as saved, checked with JSON paths; version 2 files still load (as shows without audio); a track
whose file cannot be played is one line from ``check`` naming the track, and ``play`` refuses it
before the puppet moves."""

from __future__ import annotations

import json
from dataclasses import replace
from pathlib import Path
from typing import Any

import numpy as np
import pytest
import soundfile

from conftest import run_cli
from penpuppet.fileio import FormatError
from penpuppet.show.audio import audio_report, program
from penpuppet.show.codec import CHARACTER_VERSION, show_from_dict, show_to_dict
from penpuppet.show.files import load_show, save_show
from penpuppet.show.model import AudioTrack


def walk() -> dict[str, Any]:
    return show_to_dict(load_show("walk"))


def voice(path: Path, seconds: float = 1.0, rate: int = 22_050) -> Path:
    t = np.arange(int(seconds * rate)) / rate
    soundfile.write(path, (0.3 * np.sin(2 * np.pi * 220 * t)).astype(np.float32), rate)
    return path


def test_a_show_with_audio_saves_as_version_3_and_loads_again_as_saved(tmp_path: Path) -> None:
    voice(tmp_path / "voice.wav")
    tracks = (AudioTrack("voice.wav", 0.5, -3.0), AudioTrack("sounds/bell.ogg", 2.0, 6.0, True))
    show = replace(load_show("walk"), audio=tracks)
    save_show(show, tmp_path / "talk.json")
    data = json.loads((tmp_path / "talk.json").read_text())
    assert data["version"] == CHARACTER_VERSION == 3
    assert data["audio"] == [
        {"file": "voice.wav", "offset": 0.5, "gain_db": -3.0, "mute": False},
        {"file": "sounds/bell.ogg", "offset": 2.0, "gain_db": 6.0, "mute": True},
    ]
    again = load_show(tmp_path / "talk.json")
    assert again.audio == tracks and show_to_dict(again) == show_to_dict(show)
    mix = program(again)  # the muted track's missing file is not needed to play
    assert mix is not None and mix.end == pytest.approx(1.5)
    assert audio_report(again) == [
        "$.audio[1].file: 'sounds/bell.ogg': no such file in the show's folder"
    ]


def test_version_2_files_load_as_shows_without_audio_and_save_as_version_3(
    tmp_path: Path,
) -> None:
    data = walk()
    data["version"] = 2
    show = show_from_dict(data)
    assert show.audio == () and program(show) is None
    save_show(show, tmp_path / "old.json")
    assert json.loads((tmp_path / "old.json").read_text())["version"] == 3
    data["audio"] = [{"file": "voice.wav"}]
    with pytest.raises(FormatError, match=r"\$\.audio: a version 2 show has no audio"):
        show_from_dict(data)


@pytest.mark.parametrize(
    ("track", "where", "says"),
    [
        ({"file": "/tmp/voice.wav"}, "$.audio[0].file", "relative to the show's folder"),
        ({"file": "../voice.wav"}, "$.audio[0].file", "inside the show's folder (no '..')"),
        ({"file": "voice.m4a"}, "$.audio[0].file", "is a .wav, .flac, .ogg or .mp3 file"),
        ({"file": 3}, "$.audio[0].file", "expected a path"),
        ({"file": "a\x00.wav"}, "$.audio[0].file", "control characters"),
        ({"file": "v.wav", "offset": "1"}, "$.audio[0].offset", ""),
        ({"file": "v.wav", "gain_db": 90}, "$.audio[0].gain_db", "60"),
        ({"file": "v.wav", "mute": 1}, "$.audio[0].mute", ""),
        ({"file": "v.wav", "loud": True}, "$.audio[0].loud", "unknown key"),
        ({"offset": 1.0}, "$.audio[0].file", "expected a path"),
    ],
)
def test_each_bad_field_of_a_track_is_said_with_its_path(
    track: dict[str, Any], where: str, says: str
) -> None:
    data = walk()
    data["audio"] = [track]
    with pytest.raises(FormatError) as e:
        show_from_dict(data)
    assert any(p.where.startswith(where) and says in p.message for p in e.value.problems), [
        str(p) for p in e.value.problems
    ]


def test_check_and_play_say_in_one_line_which_track_cannot_be_played(tmp_path: Path) -> None:
    whole = voice(tmp_path / "voice.wav").read_bytes()
    (tmp_path / "cut.wav").write_bytes(whole[: len(whole) // 3])
    (tmp_path / "text.mp3").write_text("not a sound " * 100)
    data = walk()
    data["audio"] = [{"file": "voice.wav"}, {"file": "cut.wav"}, {"file": "text.mp3"}]
    path = tmp_path / "show.json"
    path.write_text(json.dumps(data))
    checked = run_cli("check", str(path))
    assert checked.returncode == 1 and "Traceback" not in checked.stderr
    assert checked.stdout.rstrip().endswith("4.00 s, 3 audio tracks")
    lines = checked.stderr.splitlines()
    assert lines == [
        f"penpuppet: {path}: $.audio[1].file: 'cut.wav': cut short: "
        f"{len(whole) // 3 - 44} of the {len(whole) - 44} bytes of sound it declares",
        f"penpuppet: {path}: $.audio[2].file: 'text.mp3': not an MP3 file, or damaged "
        "(it does not decode)",
    ]
    played = run_cli("play", str(path), "--audio-device", "null", "--output", "pca9685:sim")
    assert played.returncode == 1 and "Traceback" not in played.stderr
    assert played.stderr.splitlines() == [lines[0]]  # the first that cannot be played
