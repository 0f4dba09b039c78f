"""A sound's waveform at any zoom: a pyramid of min/max peaks, built once, from which any span
of the sound is had as one (min, max) pair per pixel column in time that does not grow with the
sound's length.

Level 0 holds the min and max of every ``BASE`` frames (all channels together), each level above
it those of ``FACTOR`` bins of the one below. A span is read from the coarsest level whose bins
are no wider than a column, each column the bins its time range touches, so a column's pair
covers at least what the sound does there, and at most a bin more on either side. Closer in
than ``BASE`` frames a column, the samples themselves are read. ``file_peaks`` keeps each file's
pyramid while the file is unchanged, for the timeline to draw from as it zooms and scrolls.
"""

from __future__ import annotations

import functools
import os
from dataclasses import dataclass

import numpy as np

from penpuppet.sound.read import Sound, read_sound

BASE = 256  # frames a bin at level 0 (5 ms at 48 kHz)
FACTOR = 4


@dataclass(frozen=True)
class Peaks:
    """The pyramid of one sound: ``levels[k]`` is (mins, maxs), bins of ``BASE * FACTOR**k``
    frames; ``low`` and ``high`` the frames themselves (their least and greatest channel)."""

    rate: int
    frames: int
    low: np.ndarray  # per frame: the lowest channel
    high: np.ndarray  # per frame: the highest channel
    levels: tuple[tuple[np.ndarray, np.ndarray], ...]

    @classmethod
    def of(cls, sound: Sound) -> Peaks:
        if sound.channels == 1:  # the samples themselves, not copies of a long voice
            low = high = sound.samples[:, 0]
        else:
            low, high = sound.samples.min(axis=1), sound.samples.max(axis=1)
        levels: list[tuple[np.ndarray, np.ndarray]] = []
        mins, maxs = low, high
        while not levels or len(mins) > 1:
            mins, maxs = _reduced(mins, maxs, BASE if not levels else FACTOR)
            levels.append((mins, maxs))
        return cls(sound.rate, sound.frames, low, high, tuple(levels))

    def span(self, start: float, end: float, columns: int) -> tuple[np.ndarray, np.ndarray]:
        """The (mins, maxs) of ``columns`` equal columns from ``start`` to ``end`` seconds of the
        sound; NaN where a column holds none of it (before its start, after its end)."""
        if columns < 1 or not end > start:
            raise ValueError(f"a waveform of {columns} columns from {start} to {end} s")
        edges = (start + (end - start) * np.arange(columns + 1) / columns) * self.rate
        width = edges[1] - edges[0]  # frames a column
        mins, maxs, size = self.low, self.high, 1
        for k, level in enumerate(self.levels):
            bin_frames = BASE * FACTOR**k
            if bin_frames > width:
                break
            mins, maxs, size = level[0], level[1], bin_frames
        first = np.floor(edges[:-1] / size).astype(np.int64)
        last = np.maximum(np.ceil(edges[1:] / size).astype(np.int64), first + 1)  # exclusive
        inside = (edges[1:] > 0) & (edges[:-1] < self.frames)  # the padded bins hold no sound
        out_min = np.full(columns, np.nan, dtype=np.float32)
        out_max = np.full(columns, np.nan, dtype=np.float32)
        if inside.any():
            a = np.clip(first[inside], 0, len(mins) - 1)
            b = np.clip(last[inside], 1, len(mins))
            out_min[inside] = _range_reduce(np.minimum, mins, a, b)
            out_max[inside] = _range_reduce(np.maximum, maxs, a, b)
        return out_min, out_max


def _reduced(mins: np.ndarray, maxs: np.ndarray, by: int) -> tuple[np.ndarray, np.ndarray]:
    n = -(-len(mins) // by) * by  # padded to whole bins with the last value (no new extreme)
    pad = n - len(mins)
    if pad:
        mins = np.concatenate([mins, np.full(pad, mins[-1], mins.dtype)])
        maxs = np.concatenate([maxs, np.full(pad, maxs[-1], maxs.dtype)])
    return mins.reshape(-1, by).min(axis=1), maxs.reshape(-1, by).max(axis=1)


def _range_reduce(op: np.ufunc, values: np.ndarray, a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """``op`` over ``values[a[i]:b[i]]`` for each i: ranges non-empty, in order, each ending at
    or a bin past the next one's start (the columns of a span)."""
    lo = int(a[0])
    values, a, b = values[lo : int(b.max())], a - lo, b - lo  # the span alone, not to the end
    whole = op.reduceat(values, a)  # over a[i] up to the next start (one value where equal)
    following = np.append(a[1:], len(values))
    covered = np.where(following > a, following, a + 1)  # what reduceat's value took in
    one_more = b == covered + 1  # a column overlapping the next one's first bin
    whole[one_more] = op(whole[one_more], values[b[one_more] - 1])
    for i in np.flatnonzero((b != covered) & ~one_more):  # the last column cut short, say
        whole[i] = op.reduce(values[a[i] : b[i]])
    return whole


@functools.lru_cache(maxsize=16)
def _cached(path: str, stamp: tuple[int, int, int]) -> Peaks:
    return Peaks.of(read_sound(path))


def file_peaks(path: str | os.PathLike[str]) -> Peaks:
    """The pyramid of an audio file, built once while the file is unchanged (``AudioError``
    as ``read_sound`` says it, for a file that cannot be played)."""
    name = os.fspath(path)
    try:
        st = os.stat(name)
    except OSError:
        return Peaks.of(read_sound(name))  # says what is wrong, in its one line
    return _cached(name, (st.st_mtime_ns, st.st_size, st.st_ino))
