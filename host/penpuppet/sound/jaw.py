"""The loudness jaw: a voice's loudness opens a jaw channel, and only a voice does.

Sound is taken 10 ms at a time (a frame of 160 samples at 16 kHz). Each frame's loudness (RMS,
in dB of full scale) maps linearly onto the jaw's range: at ``floor_db`` or below it is shut, at
``full_db`` or above fully open. A gate keeps the jaw shut unless the sound is a voice, so that
music and noise do not flap it (the complaint against waveform tools that "move the servos to
every noise in the file"). A frame counts as a voice when all three say so:

- webrtcvad (``vad_mode`` 0 to 3, 3 the strictest) calls it speech;
- its spectrum is not flat (spectral flatness over 250 Hz to 4 kHz below ``MAX_FLATNESS``): hiss
  and white noise are flat, a voice has formants;
- its spectrum keeps changing: over the last ``CHANGE_FRAMES`` frames the shape of the spectrum
  (log energy in 8 bands from 300 Hz to 4 kHz, its mean taken off) moves by a median of at least
  ``MIN_CHANGE`` bels a band between frames ``CHANGE_LAG`` apart. Speech changes its formants
  every few tens of ms; a held note, a hum or a rumble does not. (So a voice singing one long
  vowel without vibrato is taken for a held note too.)

The gate stays open ``hangover`` seconds after the last voiced frame, and opens ``GATE_DELAY``
frames early where the whole sound is known (a file), so words are not clipped at their start.
Live, that decision costs up to GATE_DELAY frames at the start of each phrase; within one, each
frame's command follows from that frame alone (``JawFollower.feed``). The opening then moves
toward its target with the ``attack`` time constant and back with the ``release`` one.

Everything runs through ``JawFollower``: a file (``jaw_take``) and a microphone frame by frame.
The result is an ordinary channel take (``perform.takes.ChannelTake``) on the jaw channel, in
radians of that joint's angle, one sample a frame, so it layers, masks and mutes like any take.
"""

from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass
from typing import Any

import numpy as np

from penpuppet.perform.takes import ChannelSamples, ChannelTake
from penpuppet.rig import Rig
from penpuppet.sound.voice import RATE, sound_module

FRAME = RATE // 100  # samples in a 10 ms frame, one of webrtcvad's frame lengths
FRAME_SECONDS = FRAME / RATE
WINDOW = 512  # samples the spectrum of a frame is taken over (32 ms, the frame at its end)
MAX_FLATNESS = 0.35  # white noise is about 0.56 here, voiced speech about 0.02
MIN_CHANGE = 0.28  # bels a band: held notes, hum and rumble stay below 0.2, speech is near 1
CHANGE_LAG = 3  # frames between the spectra compared
CHANGE_FRAMES = 15  # frames whose changes the median is taken over
MIN_CHANGES = 7  # sounding frames needed among them before anything counts as a voice
# frames the gate decides late live (and opens early in a file): the first voiced frame comes
# once MIN_CHANGES changes CHANGE_LAG frames apart are known
GATE_DELAY = CHANGE_LAG + MIN_CHANGES
DEFAULT_OPENING = math.radians(30.0)  # a jaw without limits opens this far (typical skull)

_FREQS = np.fft.rfftfreq(WINDOW, 1.0 / RATE)
_FLAT_BAND = (_FREQS >= 250.0) & (_FREQS <= 4000.0)
# 8 bands, each wide enough (4 or more bins) for the noise in it to stay small
_EDGES = np.searchsorted(_FREQS, np.geomspace(300.0, 4000.0, 9))
_HANN = np.hanning(WINDOW).astype(np.float64)


@dataclass(frozen=True)
class JawSettings:
    """How loudness moves the jaw: its range (radians of the jaw joint's angle), the loudness
    range in dB of full scale, the time constants in seconds and the gate's strictness."""

    closed: float
    opened: float
    attack: float = 0.015
    release: float = 0.06
    floor_db: float = -45.0
    full_db: float = -15.0
    vad_mode: int = 3
    hangover: float = 0.12

    def __post_init__(self) -> None:
        problems = []
        if not (math.isfinite(self.closed) and math.isfinite(self.opened)):
            problems.append("the jaw's angles must be finite")
        if not (self.attack >= 0 and self.release >= 0 and self.hangover >= 0):
            problems.append("attack, release and hangover are 0 s or more")
        if not self.floor_db < self.full_db <= 0:
            problems.append(
                f"the loudness range runs from a lower level to a higher one at most 0 dB, "
                f"got {self.floor_db} to {self.full_db}"
            )
        if self.vad_mode not in (0, 1, 2, 3):
            problems.append(f"the voice detector's mode is 0 to 3, got {self.vad_mode}")
        if problems:
            raise ValueError("; ".join(problems))


def jaw_settings(
    rig: Rig,
    channel: str = "jaw",
    closed_deg: float | None = None,
    open_deg: float | None = None,
    **options: Any,
) -> JawSettings:
    """Settings for ``channel`` of ``rig``: shut at ``closed_deg`` (by default the angle the rig
    is drawn at), fully open at ``open_deg`` (by default the end of its limits furthest from the
    shut angle, or 30 degrees below it without limits). Both must lie inside its limits.
    ``options`` are JawSettings' other fields."""
    if channel not in rig.index:
        raise ValueError(f"the rig {rig.name!r} has no joint {channel!r} to drive as a jaw")
    i = rig.index[channel]
    limits = rig.limits[i]
    closed = rig.rest_angles[i] if closed_deg is None else math.radians(closed_deg)
    if open_deg is not None:
        opened = math.radians(open_deg)
    elif limits is not None:
        opened = max(limits, key=lambda end: abs(end - closed))
    else:
        opened = closed - DEFAULT_OPENING
    if limits is not None:
        lo, hi = limits
        for what, a in (("shut", closed), ("open", opened)):
            if not lo - 1e-9 <= a <= hi + 1e-9:
                raise ValueError(
                    f"the jaw's {what} angle {math.degrees(a):.1f} lies outside {channel}'s "
                    f"limits {math.degrees(lo):.1f} to {math.degrees(hi):.1f} degrees"
                )
    return JawSettings(closed, opened, **options)


class JawFollower:
    """Frames (FRAME int16 samples at RATE) in, the jaw's angle out: ``feed`` does both, live;
    ``analyse`` and ``move`` are its two halves, which ``jaw_track`` runs over a whole file."""

    def __init__(self, settings: JawSettings) -> None:
        self.settings = settings
        self._vad = sound_module("webrtcvad").Vad(settings.vad_mode)
        self._window = np.zeros(WINDOW, np.float64)
        self._shapes: deque[np.ndarray | None] = deque(maxlen=CHANGE_LAG + 1)
        self._changes: deque[float | None] = deque(maxlen=CHANGE_FRAMES)
        self._since_voice = math.inf  # frames since the last voiced one
        self._opening = 0.0
        s = settings
        self._rise = 1.0 - math.exp(-FRAME_SECONDS / s.attack) if s.attack > 0 else 1.0
        self._fall = 1.0 - math.exp(-FRAME_SECONDS / s.release) if s.release > 0 else 1.0
        self._hang = round(s.hangover / FRAME_SECONDS)

    def feed(self, frame: np.ndarray) -> float:
        """One frame in, the jaw angle to send now out (the gate decided on what came so far)."""
        level, voiced = self.analyse(frame)
        self._since_voice = 0 if voiced else self._since_voice + 1
        return self.move(level, self._since_voice <= self._hang)

    def analyse(self, frame: np.ndarray) -> tuple[float, bool]:
        """A frame's loudness (dB of full scale) and whether it sounds like a voice."""
        pcm = np.asarray(frame, dtype=np.int16)
        if pcm.shape != (FRAME,):
            raise ValueError(f"a frame is {FRAME} samples, got {pcm.shape}")
        x = pcm.astype(np.float64) / 32768.0
        self._window = np.concatenate((self._window[FRAME:], x))
        db = 10.0 * math.log10(float(np.mean(x * x)) + 1e-12)
        sounding = db > self.settings.floor_db
        power = np.abs(np.fft.rfft(self._window * _HANN)) ** 2 + 1e-18
        shape: np.ndarray | None = None
        if sounding:
            bands = np.log10(np.add.reduceat(power, _EDGES)[:-1] + 1e-18)
            shape = bands - bands.mean()
        self._shapes.append(shape)
        past = self._shapes[0] if len(self._shapes) > CHANGE_LAG else None
        change = None
        if shape is not None and past is not None:
            change = float(np.mean(np.abs(shape - past)))
        self._changes.append(change)
        if not sounding:
            return db, False
        flat = power[_FLAT_BAND]
        flatness = float(np.exp(np.mean(np.log(flat))) / np.mean(flat))
        known = [c for c in self._changes if c is not None]
        changing = len(known) >= MIN_CHANGES and float(np.median(known)) >= MIN_CHANGE
        voiced = changing and flatness < MAX_FLATNESS and self._vad.is_speech(pcm.tobytes(), RATE)
        return db, voiced

    def move(self, level_db: float, open_gate: bool) -> float:
        """The jaw's angle after one more frame at ``level_db``, the gate open or shut."""
        s = self.settings
        target = 0.0
        if open_gate:
            target = min(1.0, max(0.0, (level_db - s.floor_db) / (s.full_db - s.floor_db)))
        k = self._rise if target > self._opening else self._fall
        self._opening += k * (target - self._opening)
        return s.closed + self._opening * (s.opened - s.closed)


def frames(samples: np.ndarray) -> np.ndarray:
    """Samples cut into whole frames (the last one padded with silence), one a row."""
    pcm = np.asarray(samples, dtype=np.int16)
    count = max(1, -(-pcm.size // FRAME))
    padded = np.zeros(count * FRAME, np.int16)
    padded[: pcm.size] = pcm
    return padded.reshape(count, FRAME)


def jaw_track(samples: np.ndarray, settings: JawSettings) -> tuple[np.ndarray, np.ndarray]:
    """Times (s, a frame apart from 0) and jaw angles (radians) for a whole voice: each frame
    analysed as live, the gate open from GATE_DELAY frames before a voiced frame (the file is
    known ahead) to ``hangover`` after it."""
    follower = JawFollower(settings)
    rows = frames(samples)
    levels = np.empty(len(rows))
    voiced = np.zeros(len(rows), bool)
    for k, frame in enumerate(rows):
        levels[k], voiced[k] = follower.analyse(frame)
    gate = np.zeros(len(rows), bool)
    hang = round(settings.hangover / FRAME_SECONDS)
    for v in np.flatnonzero(voiced):
        gate[max(0, int(v) - GATE_DELAY) : int(v) + hang + 1] = True
    angles = np.array([follower.move(lv, g) for lv, g in zip(levels, gate, strict=True)])
    return np.arange(len(rows)) * FRAME_SECONDS, angles


def jaw_take(
    samples: np.ndarray, settings: JawSettings, channel: str = "jaw", start: float = 0.0
) -> ChannelTake:
    """The loudness jaw of a voice (int16 at RATE) as a channel take on ``channel``."""
    t, angles = jaw_track(samples, settings)
    return ChannelTake((channel,), start, ChannelSamples.of(t, angles.reshape(-1, 1)))
