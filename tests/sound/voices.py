"""Sounds for the sound tests, made here: a synthetic voice with a known loudness envelope, noise
and music-like tones, and the bundled espeak-ng line."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from conftest import ROOT
from penpuppet.sound.voice import RATE, read_voice

HELLO = ROOT / "host" / "penpuppet" / "show" / "library" / "hello.wav"
HELLO_TEXT = "Hello there. Welcome to my haunted house."
VOWELS = [
    (730, 1090, 2440),
    (270, 2290, 3010),
    (570, 840, 2410),
    (300, 870, 2240),
    (530, 1840, 2480),
]


def pcm(x: np.ndarray) -> np.ndarray:
    return np.round(np.clip(x, -1.0, 1.0) * 32767).astype(np.int16)


def syllable(seconds: float, first: int, pitch: float = 120.0) -> np.ndarray:
    """A voiced stretch of speech: harmonics of a moving pitch shaped by formants that go to a
    new vowel's every 70 ms, as phones follow one another (additive synthesis), peak 0.5."""
    n = int(seconds * RATE)
    t = np.arange(n) / RATE
    f0 = pitch * (1.0 + 0.08 * np.sin(2 * math.pi * 3.0 * t) + 0.1 * t / seconds)
    phase = 2 * math.pi * np.cumsum(f0) / RATE
    step = 0.07
    k = (t // step).astype(int)
    u = np.minimum(1.0, (t - k * step) / 0.02)  # 20 ms from one vowel's formants to the next
    targets = np.array([VOWELS[(first + 2 * j) % len(VOWELS)] for j in range(k.max() + 2)])
    formants = (1 - u)[:, None] * targets[np.maximum(k - 1, 0)] + u[:, None] * targets[k]
    out = np.zeros(n)
    for h in range(1, 40):
        fh = h * f0
        gain = sum(1.0 / (1.0 + ((fh - formants[:, i]) / (60.0 + 20 * i)) ** 2) for i in range(3))
        out += np.where(fh < 4000, gain / h**0.5, 0.0) * np.sin(h * phase)
    return 0.5 * out / np.max(np.abs(out))


def envelope_voice() -> tuple[np.ndarray, list[tuple[float, float, float]]]:
    """Syllables at different loudness with silences between: the samples, and each syllable's
    (start s, end s, amplitude)."""
    parts, spans, at = [np.zeros(int(0.4 * RATE))], [], 0.4
    for k, amp in enumerate((1.0, 0.2, 0.55, 1.0)):
        s = syllable(0.35, k)
        ramp = np.minimum(1.0, np.minimum(np.arange(s.size), np.arange(s.size)[::-1]) / 160)
        parts.append(amp * s * ramp)
        spans.append((at, at + 0.35, amp))
        parts.append(np.zeros(int(0.4 * RATE)))
        at += 0.75
    return pcm(np.concatenate(parts)), spans


def white_noise(seconds: float = 3.0, level: float = 0.2) -> np.ndarray:
    return pcm(np.random.default_rng(7).normal(0.0, level, int(seconds * RATE)))


def rumble(seconds: float = 3.0) -> np.ndarray:
    """Noise with most of its energy low (pink-ish), as wind or traffic."""
    x = np.cumsum(np.random.default_rng(8).normal(0.0, 0.02, int(seconds * RATE)))
    x -= np.convolve(x, np.ones(200) / 200, "same")
    return pcm(3 * x)


def chords(seconds: float = 3.0) -> np.ndarray:
    """Held chords of three notes with their overtones, a new one every half second."""
    progression = [(261.6, 329.6, 392.0), (220.0, 261.6, 329.6), (174.6, 220.0, 261.6)]
    n = RATE // 2
    t = np.arange(n) / RATE
    env = np.minimum(1.0, t / 0.0125) * np.exp(-3 * t)
    out = [
        env
        * sum(
            a * np.sin(2 * math.pi * h * f * t)
            for f in chord
            for h, a in ((1, 0.12), (2, 0.05), (3, 0.03))
        )
        for k in range(int(seconds * 2))
        for chord in [progression[k % 3]]
    ]
    return pcm(np.concatenate(out))


def melody(seconds: float = 3.0) -> np.ndarray:
    """A plucked tune, a note every quarter second, each with seven harmonics."""
    notes = [262, 294, 330, 349, 392, 440, 494, 523]
    n = RATE // 4
    t = np.arange(n) / RATE
    env = np.minimum(1.0, t / 0.01) * np.exp(-4 * t)
    out = [
        env * sum(0.3 / h * np.sin(2 * math.pi * h * notes[k % 8] * t) for h in range(1, 8))
        for k in range(int(seconds * 4))
    ]
    return pcm(np.concatenate(out))


def hello() -> np.ndarray:
    return read_voice(HELLO)


def write_wav(path: Path, samples: np.ndarray, rate: int = RATE, channels: int = 1) -> Path:
    import soundfile

    data = np.repeat(samples[:, None], channels, axis=1) if channels > 1 else samples
    soundfile.write(path, data, rate, subtype="PCM_16")
    return path
