"""The waveform's peak pyramid: any span at any zoom gives each column a (min, max) that covers
the sound in that column, and at most a bin more on either side; outside the sound, nothing."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
import soundfile
from hypothesis import given
from hypothesis import strategies as st

from penpuppet.sound.peaks import BASE, FACTOR, Peaks, file_peaks
from penpuppet.sound.read import AudioError, Sound

RATE = 8000


def noise(frames: int, seed: int, channels: int = 2) -> Sound:
    rng = np.random.default_rng(seed)
    walk = np.cumsum(rng.normal(0, 0.02, (frames, channels)), axis=0)
    return Sound(np.clip(walk, -1, 1).astype(np.float32), RATE)


def bin_at(peaks: Peaks, width: float) -> int:
    """The bin the span reads for columns ``width`` frames wide (1: the frames themselves)."""
    size = 1
    for k in range(len(peaks.levels)):
        if BASE * FACTOR**k > width:
            break
        size = BASE * FACTOR**k
    return size


@given(
    frames=st.integers(1, 60_000),
    seed=st.integers(0, 1000),
    start=st.floats(-2.0, 8.0),
    length=st.floats(1e-3, 10.0),
    columns=st.integers(1, 700),
)
def test_each_column_covers_its_sound_and_at_most_a_bin_more(
    frames: int, seed: int, start: float, length: float, columns: int
) -> None:
    sound = noise(frames, seed)
    peaks = Peaks.of(sound)
    lo, hi = peaks.span(start, start + length, columns)
    low, high = sound.samples.min(axis=1), sound.samples.max(axis=1)
    edges = (start + length * np.arange(columns + 1) / columns) * RATE
    size = bin_at(peaks, edges[1] - edges[0])
    for i in range(columns):
        a, b = math.floor(edges[i]), max(math.ceil(edges[i + 1]), math.floor(edges[i]) + 1)
        if b <= 0 or a >= frames:
            assert math.isnan(lo[i]) and math.isnan(hi[i])  # no sound there to draw
            continue
        exact = slice(max(a, 0), min(b, frames))
        assert lo[i] <= low[exact].min() and hi[i] >= high[exact].max()
        wide = slice(max(a // size * size - size, 0), min((b // size + 2) * size, frames))
        assert lo[i] >= low[wide].min() and hi[i] <= high[wide].max()


def test_ten_minutes_drawn_whole_or_a_second_of_it_reads_few_values() -> None:
    sound = noise(10 * 60 * RATE, 3, channels=1)
    peaks = Peaks.of(sound)
    assert len(peaks.levels[-1][0]) == 1  # the top of the pyramid: the whole sound's peak
    lo, hi = peaks.span(0.0, 600.0, 1920)
    assert lo.min() == sound.samples.min() and hi.max() == sound.samples.max()
    lo, hi = peaks.span(300.0, 300.001, 100)  # 8 frames over 100 columns: the frames
    assert np.isin(lo, sound.samples[2400_000:2400_010, 0]).all()


def test_a_file_pyramid_is_kept_until_the_file_changes(tmp_path: Path) -> None:
    path = tmp_path / "voice.wav"
    soundfile.write(path, noise(RATE, 1).samples, RATE, subtype="FLOAT")
    first = file_peaks(path)
    assert file_peaks(path) is first
    soundfile.write(path, noise(2 * RATE, 2).samples, RATE, subtype="FLOAT")
    again = file_peaks(path)
    assert again is not first and again.frames == 2 * RATE
    path.write_text("no longer a sound")
    with pytest.raises(AudioError, match="not a WAV file"):
        file_peaks(path)
