"""Audio files read whole (WAV, FLAC, OGG, MP3), and every file that cannot be played refused in
one line saying what is wrong with it and where."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import soundfile

from penpuppet.sound.read import AudioError, read_sound

RATE = 16_000
SUBTYPES = {"wav": "PCM_16", "flac": "PCM_16", "ogg": "VORBIS", "mp3": "MPEG_LAYER_III"}


def tone(seconds: float = 1.0, rate: int = RATE, channels: int = 1) -> np.ndarray:
    t = np.arange(int(seconds * rate)) / rate
    wave = 0.4 * np.sin(2 * np.pi * 440 * t)
    return np.stack([wave] * channels, axis=1).astype(np.float32)


def write(path: Path, samples: np.ndarray, rate: int = RATE) -> Path:
    soundfile.write(path, samples, rate, subtype=SUBTYPES[path.suffix[1:]])
    return path


@pytest.mark.parametrize("kind", sorted(SUBTYPES))
def test_each_kind_reads_whole_at_its_rate_and_channels(tmp_path: Path, kind: str) -> None:
    source = tone(1.5, channels=2)
    sound = read_sound(write(tmp_path / f"a.{kind}", source))
    assert sound.rate == RATE and sound.channels == 2
    assert sound.samples.dtype == np.float32
    assert abs(sound.frames - source.shape[0]) <= 2 * 1152  # an MP3 encoder's padding at most
    if kind in ("wav", "flac"):  # lossless: the samples themselves, to 16 bits
        assert np.allclose(sound.samples, source, atol=1e-4)
    else:  # lossy: the tone's loudness survives
        rms = float(np.sqrt(np.mean(sound.samples[2000:-2000] ** 2)))
        assert rms == pytest.approx(0.4 / np.sqrt(2), rel=0.1)


@pytest.mark.parametrize("kind", sorted(SUBTYPES))
def test_a_file_cut_off_half_way_is_refused_as_cut_short_or_damaged(
    tmp_path: Path, kind: str
) -> None:
    whole = write(tmp_path / f"whole.{kind}", tone(2.0)).read_bytes()
    cut = tmp_path / f"cut.{kind}"
    cut.write_bytes(whole[: len(whole) // 2])
    with pytest.raises(AudioError) as e:
        read_sound(cut)
    assert str(e.value).startswith(f"{cut}: ")
    assert "cut short" in e.value.message or "damaged" in e.value.message
    assert "\n" not in str(e.value)


def test_what_is_not_audio_says_what_it_is(tmp_path: Path) -> None:
    (tmp_path / "words.wav").write_text("not a sound at all " * 50)
    (tmp_path / "words.mp3").write_bytes(b"\x00\x01garbage" * 100)
    (tmp_path / "empty.flac").write_bytes(b"")
    (tmp_path / "folder.ogg").mkdir()
    (tmp_path / "song.m4a").write_bytes(b"....")
    cases = {
        "words.wav": "not a WAV file",
        "words.mp3": "not an MP3 file",
        "empty.flac": "an empty file",
        "folder.ogg": "not a regular file",
        "missing.wav": "no such file",
        "song.m4a": "not an audio file penpuppet reads (.wav, .flac, .ogg, .mp3)",
    }
    for name, says in cases.items():
        with pytest.raises(AudioError) as e:
            read_sound(tmp_path / name)
        assert str(e.value) == f"{tmp_path / name}: {e.value.message}"
        assert says in e.value.message, (name, e.value.message)


def test_a_wav_whose_data_chunk_promises_more_than_the_file_holds_is_cut_short(
    tmp_path: Path,
) -> None:
    # libsndfile reads what is there and says nothing: the RIFF walk finds it
    data = write(tmp_path / "a.wav", tone(1.0)).read_bytes()
    cut = tmp_path / "cut.wav"
    cut.write_bytes(data[:-1000])
    with pytest.raises(AudioError, match="cut short: 31000 of the 32000 bytes"):
        read_sound(cut)
