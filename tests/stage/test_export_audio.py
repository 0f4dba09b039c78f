"""The MP4 export carries the show's audio: one AAC stream as long as the video, the tracks
mixed as they play (each at its offset, with its gain; a muted one not heard)."""

from __future__ import annotations

import subprocess
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
import soundfile

from conftest import run_cli
from penpuppet.export import ffmpeg_path
from penpuppet.show.codec import dumps_show
from penpuppet.show.files import load_show
from penpuppet.show.model import AudioTrack

RATE = 48_000


def tone(path: Path, seconds: float, level: float) -> None:
    t = np.arange(int(seconds * RATE)) / RATE
    soundfile.write(path, level * np.sin(2 * np.pi * 300 * t), RATE, subtype="PCM_16")


def rms(x: np.ndarray) -> float:
    return float(np.sqrt(np.mean(x.astype(np.float64) ** 2)))


def test_mp4_has_the_mixed_audio_as_long_as_the_video(tmp_path: Path) -> None:
    tone(tmp_path / "voice.wav", 1.0, 0.5)
    tone(tmp_path / "loud.wav", 4.0, 0.9)
    show = replace(
        load_show("walk"),
        audio=(AudioTrack("voice.wav", 1.0, -6.0), AudioTrack("loud.wav", 0.0, 0.0, True)),
    )
    path = tmp_path / "talk.json"
    path.write_text(dumps_show(show))
    out = tmp_path / "talk.mp4"
    result = run_cli("export", str(path), "--format", "mp4", "-o", str(out))
    assert result.returncode == 0, result.stderr
    assert "101 frames" in result.stdout  # 4 s at 25 fps: the video lasts 4.04 s
    ffmpeg = ffmpeg_path()
    info = subprocess.run([ffmpeg, "-i", str(out)], capture_output=True, text=True, check=False)
    streams = [line for line in info.stderr.splitlines() if "Stream #" in line]
    assert len(streams) == 2 and "Video: h264" in streams[0]
    assert "Audio: aac" in streams[1] and "48000 Hz" in streams[1] and "stereo" in streams[1]
    wav = tmp_path / "back.wav"
    subprocess.run(
        [ffmpeg, "-loglevel", "error", "-i", str(out), "-map", "0:a", str(wav)], check=True
    )
    heard, rate = soundfile.read(wav)
    assert rate == RATE
    assert heard.shape[0] == pytest.approx(4.04 * RATE, abs=1024)  # an AAC frame at most
    half = 0.5 * 10 ** (-6 / 20) / np.sqrt(2)  # the voice's level, 6 dB down
    assert rms(heard[int(0.1 * RATE) : int(0.9 * RATE)]) < 0.01  # the muted track: silence
    assert rms(heard[int(1.1 * RATE) : int(1.9 * RATE), 0]) == pytest.approx(half, rel=0.05)
    assert rms(heard[int(2.2 * RATE) : int(3.9 * RATE)]) < 0.01  # after the voice


def test_an_export_whose_audio_cannot_be_played_writes_nothing(tmp_path: Path) -> None:
    (tmp_path / "voice.wav").write_text("no sound here " * 40)
    show = replace(load_show("walk"), audio=(AudioTrack("voice.wav"),))
    path = tmp_path / "talk.json"
    path.write_text(dumps_show(show))
    out = tmp_path / "talk.mp4"
    result = run_cli("export", str(path), "--format", "mp4", "-o", str(out))
    assert result.returncode == 1 and "Traceback" not in result.stderr
    assert result.stderr.strip() == (
        f"penpuppet: {path}: $.audio[0].file: 'voice.wav': not a WAV file (not audio libsndfile "
        "knows)"
    )
    assert not out.exists() and sorted(p.name for p in tmp_path.iterdir()) == [
        "talk.json",
        "voice.wav",
    ]
