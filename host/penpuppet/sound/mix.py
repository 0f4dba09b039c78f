"""A show's tracks mixed into one stereo program: each track placed at its offset on the show's
timeline, scaled by its gain, muted tracks left out. The program is read at any show times
(``render``), which is how the playback clock plays it at any speed, loops it and seeks in it,
and how an export writes it whole: one mixing for both.

A track whose rate differs from the program's is resampled once, linearly, when the program is
made (the program runs at the highest rate among its tracks, 48 kHz at most)."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from penpuppet.sound.read import PLAY_RATE, Sound, sound_extra_missing

CHANNELS = 2  # the program is stereo: a mono track goes to both sides
DEFAULT_RATE = 48_000


@dataclass(frozen=True)
class Track:
    """A sound on the show's timeline: its first frame at ``offset`` seconds (negative: it
    starts that far into the sound), ``gain_db`` louder."""

    sound: Sound
    offset: float = 0.0
    gain_db: float = 0.0
    mute: bool = False

    @property
    def gain(self) -> float:
        return float(10.0 ** (self.gain_db / 20.0))

    @property
    def end(self) -> float:
        return self.offset + self.sound.duration


def _two_at_most(samples: np.ndarray) -> np.ndarray:
    return samples[:, :CHANNELS]  # more channels: the front pair, as most players do


def _resampled(samples: np.ndarray, rate: int, to: int) -> np.ndarray:
    if rate == to:
        return samples
    n = max(1, math.floor(samples.shape[0] * to / rate))
    src = np.arange(n) * (rate / to)
    at = np.arange(samples.shape[0])
    return np.stack([np.interp(src, at, samples[:, c]) for c in range(samples.shape[1])], axis=1)


class Program:
    """The mix of ``tracks`` at ``rate`` frames a second, stereo float32."""

    def __init__(self, tracks: tuple[Track, ...] | list[Track], rate: int | None = None) -> None:
        self.tracks = tuple(tracks)
        heard = [t for t in self.tracks if not t.mute]
        self.rate = rate or min(PLAY_RATE, max((t.sound.rate for t in heard), default=DEFAULT_RATE))
        self._parts = [
            (
                t.offset,
                # mono stays one column (half the memory of a long voice), spread at render
                (
                    _two_at_most(_resampled(t.sound.samples, t.sound.rate, self.rate)) * t.gain
                ).astype(np.float32),
            )
            for t in heard
        ]

    @property
    def end(self) -> float:
        """Where the last heard track ends on the show's timeline (0 for none)."""
        return max((t.end for t in self.tracks if not t.mute), default=0.0)

    @property
    def silent(self) -> bool:
        return not self._parts

    def render(self, times: np.ndarray) -> np.ndarray:
        """The program at each of ``times`` (show seconds), one stereo frame each: a track's
        nearest frame before the time and the one after, interpolated (whole frames at speed
        1 on the program's own grid, where they meet it exactly)."""
        out = np.zeros((len(times), CHANNELS), dtype=np.float32)
        for offset, samples in self._parts:
            pos = (np.asarray(times, dtype=np.float64) - offset) * self.rate
            inside = (pos >= 0) & (pos <= samples.shape[0] - 1)
            if not inside.any():
                continue
            p = pos[inside]
            i = np.floor(p).astype(np.int64)
            frac = (p - i).astype(np.float32)[:, None]
            j = np.minimum(i + 1, samples.shape[0] - 1)
            out[inside] += samples[i] * (1 - frac) + samples[j] * frac
        return np.clip(out, -1.0, 1.0, out=out)  # several loud tracks: clipped, not wrapped

    def frames(self, start: float, count: int) -> np.ndarray:
        """``count`` frames from ``start`` at speed 1: what an export writes."""
        return self.render(start + np.arange(count) / self.rate)


def write_program(program: Program, path: str, seconds: float, block: float = 10.0) -> int:
    """The first ``seconds`` of ``program`` into a 16-bit stereo WAV file at ``path`` (what an
    export hands to ffmpeg), ``block`` seconds at a time; the frames written."""
    try:
        import soundfile  # the sound extra: libsndfile, loaded only to write audio
    except ImportError:
        raise sound_extra_missing(path) from None
    total = max(0, round(seconds * program.rate))
    step = max(1, round(block * program.rate))
    with soundfile.SoundFile(
        path, "w", samplerate=program.rate, channels=CHANNELS, subtype="PCM_16", format="WAV"
    ) as f:
        for at in range(0, total, step):
            f.write(program.frames(at / program.rate, min(step, total - at)))
    return total
