"""Lip sync: a voice's phones become mouth shapes, and the shapes a take of the mouth's channels.

Phones come from pocketsphinx, offline, with the English model its wheel ships: recognised
phone by phone (its phonetic language model), or, given the line's text, aligned to the words
of that text (``set_align_text``, then ``set_alignment`` for each phone's place), which is
closer. Each phone becomes one of the nine mouth shapes Rhubarb Lip Sync names (after Preston
Blair's): A shut (M, B, P), B slightly open with the teeth together (most consonants, EE), C open
(EH, AE), D wide open (AA), E rounded (AO, ER), F puckered (UW, OO, W), G the teeth on the lower
lip (F, V), H the tongue raised (a long L) and X at rest, which every silence gets. The rules
are Rhubarb's (``animationRules.cpp``): a diphthong turns from one shape to another at 60 % of
its length, a plosive's closure comes just before its burst, and where a phone allows several
shapes the one nearest the shape before it is taken (Rhubarb's own ranking by effort). Rhubarb's
later passes (tweens, timing optimisation) are not done.

Each shape opens the jaw by a share of its range (``OPENING``) and, if the rig has a ``lips``
joint, rounds the lips by another (``ROUNDING``); the channels move toward each shape with the
jaw's attack and release times, sampled every 10 ms, as an ordinary channel take.
"""

from __future__ import annotations

import math
import re
import threading
from collections.abc import Sequence
from dataclasses import dataclass
from functools import lru_cache
from typing import Any

import numpy as np

from penpuppet.perform.takes import ChannelSamples, ChannelTake
from penpuppet.rig import Rig
from penpuppet.sound.jaw import FRAME_SECONDS, JawSettings
from penpuppet.sound.voice import RATE, sound_module

SHAPES = "ABCDEFGHX"
SILENCE = "X"
OPENING = {
    "A": 0.0,
    "B": 0.15,
    "C": 0.5,
    "D": 1.0,
    "E": 0.6,
    "F": 0.3,
    "G": 0.1,
    "H": 0.4,
    "X": 0.0,
}
ROUNDING = {
    "A": 0.0,
    "B": 0.0,
    "C": 0.0,
    "D": 0.1,
    "E": 0.6,
    "F": 1.0,
    "G": 0.0,
    "H": 0.0,
    "X": 0.0,
}
LIPS = "lips"  # a rig joint of this name is the lips' rounding, shut at its drawn angle
LIPS_RANGE = math.radians(20.0)  # how far it turns fully rounded, toward its further limit

# For each shape, every shape in ascending order of the effort of moving to it (Rhubarb's).
EFFORT = {
    "A": "AXGBCHEDF",
    "B": "BGAXCHEDF",
    "C": "CHBGDAXEF",
    "D": "DCHBGAXEF",
    "E": "ECHBGAXDF",
    "F": "FBGAXCHED",
    "G": "GABCHXEDF",
    "H": "HCBGDAXEF",
    "X": "XAGBCHEDF",
}
ANY, ANY_OPEN = "ABCDEFGHX", "BCDEFGH"


class LipSyncError(ValueError):
    """A voice or a text that lip sync cannot use; the message says why in one line."""


@dataclass(frozen=True)
class Phone:
    name: str  # ARPAbet without stress (AA, B, ...), SIL, or a filler such as +NSN+
    start: float  # seconds
    end: float


@dataclass(frozen=True)
class Cue:
    """The mouth takes ``shape`` from ``t`` seconds until the next cue."""

    t: float
    shape: str


def _pieces(phone: str, duration: float) -> list[tuple[float, str]]:
    """A phone's shape sets: (share of the phone where each begins, the shapes allowed); a
    negative share is a plosive's closure before the phone (see ``shapes``)."""
    single = {
        "AO": "E", "AA": "D", "IY": "B", "UW": "F", "EH": "C", "IH": "B", "UH": "F", "AE": "C",
        "CH": "BF", "JH": "BF", "F": "G", "V": "G", "TH": "BF", "DH": "BF", "S": "BF", "Z": "BF",
        "SH": "BF", "ZH": "BF", "HH": ANY, "M": "A", "N": "BCFH", "NG": "BCEF", "R": "BEF",
        "Y": "BCF", "W": "F", "SIL": SILENCE, "+NSN+": "B", "+BREATH+": "C", "+SMACK+": "C",
        "+COUGH+": "C",
    }  # fmt: skip
    if phone in single:
        return [(0.0, single[phone])]
    if phone == "AH":
        return [(0.0, "C" if duration < 0.2 else "D")]
    if phone == "ER":
        return [(0.0, "BC" if duration < 0.07 else "E")]
    if phone == "L":
        return [(0.0, "BEFH" if duration < 0.2 else "H")]
    diphthongs = {
        "EY": ("C", "B"),
        "AY": ("C" if duration < 0.2 else "D", "B"),
        "OW": ("E", "F"),
        "AW": ("C" if duration < 0.3 else "D", "E"),
        "OY": ("E", "B"),
    }
    if phone in diphthongs:
        first, second = diphthongs[phone]
        return [(0.0, first), (0.6, second)]
    plosives = {"P": ("A", ANY), "B": ("A", ANY), "T": ("BF", ANY_OPEN), "D": ("BF", ANY_OPEN)}
    plosives |= {"K": ("BCEFH", ANY_OPEN), "G": ("BCEFH", ANY_OPEN)}
    if phone in plosives:
        closure, burst = plosives[phone]
        return [(-1.0, closure), (0.0, burst)]
    return [(0.0, ANY)]  # a filler pocketsphinx heard as speech (+SPN+): the mouth goes on


def shapes(phones: Sequence[Phone]) -> list[Cue]:
    """Mouth shapes for phones in time order; X before the first and wherever there is silence.
    A plosive's closure takes half the phone before it, 40 to 120 ms (as Rhubarb does)."""
    raw: list[tuple[float, str]] = []  # (start, allowed shapes)
    previous = 0.0
    for p in phones:
        duration = p.end - p.start
        for share, allowed in _pieces(p.name, duration):
            if share < 0:
                closure = min(0.12, max(0.04, previous / 2))
                at = max(p.start - closure, raw[-1][0] if raw else 0.0)
                raw.append((at, allowed))
            else:
                raw.append((p.start + share * duration, allowed))
        previous = duration
    cues: list[Cue] = [Cue(0.0, SILENCE)]
    for at, allowed in raw:
        shape = next(s for s in EFFORT[cues[-1].shape] if s in allowed)
        if at <= cues[-1].t + 1e-9:
            cues[-1] = Cue(cues[-1].t, shape)
        elif shape != cues[-1].shape:
            cues.append(Cue(round(at, 6), shape))
    if phones and cues[-1].shape != SILENCE:
        cues.append(Cue(round(phones[-1].end, 6), SILENCE))
    merged = [cues[0]]
    for c in cues[1:]:
        if c.shape != merged[-1].shape:
            merged.append(c)
    return merged


# -- phones from pocketsphinx ----------------------------------------------------------------------

_LOCK = threading.Lock()  # a decoder is one utterance at a time


@lru_cache(maxsize=2)
def _decoder(aligning: bool) -> Any:
    # the sound extra's recogniser, loaded on first use (its model takes most of a second)
    pocketsphinx = sound_module("pocketsphinx")
    get_model_path = pocketsphinx.get_model_path
    options: dict[str, Any] = {
        "hmm": get_model_path("en-us/en-us"),
        "loglevel": "FATAL",
        "samprate": RATE,
    }
    if aligning:
        options["dict"] = get_model_path("en-us/cmudict-en-us.dict")
    else:
        options |= {"allphone": get_model_path("en-us/en-us-phone.lm.bin"), "lw": 2.0}
        options |= {"beam": 1e-10, "pbeam": 1e-10}
    return pocketsphinx.Decoder(**options)


def words_of(text: str) -> list[str]:
    """The text's words as the dictionary spells them: lower case, punctuation dropped."""
    return re.findall(r"[a-z0-9]+(?:'[a-z]+)*", text.lower())


def phones_of(samples: np.ndarray, text: str | None = None) -> list[Phone]:
    """The phones of a voice (int16 at RATE): recognised, or aligned to ``text`` when given."""
    raw = np.ascontiguousarray(samples, dtype="<i2").tobytes()
    if text is None:
        with _LOCK:
            d = _decoder(False)
            d.start_utt()
            d.process_raw(raw, full_utt=True)
            d.end_utt()
            return [_phone(s.word, s.start_frame, s.end_frame + 1) for s in d.seg()]
    words = words_of(text)
    if not words:
        raise LipSyncError(f"the text {text!r} has no words to align")
    with _LOCK:
        d = _decoder(True)
        unknown = sorted({w for w in words if d.lookup_word(w) is None})
        if unknown:
            raise LipSyncError(f"not in the English dictionary: {', '.join(unknown)}")
        try:
            d.set_align_text(" ".join(words))
            d.start_utt()
            d.process_raw(raw, full_utt=True)
            d.end_utt()
            d.set_alignment()
            d.start_utt()
            d.process_raw(raw, full_utt=True)
            d.end_utt()
            alignment = d.get_alignment()
        except RuntimeError:
            raise LipSyncError(
                "the text does not fit the sound: pocketsphinx could not align its words"
            ) from None
        return [_phone(p.name, p.start, p.start + p.duration) for w in alignment for p in w]


def _phone(name: str, start_frame: int, end_frame: int) -> Phone:
    # pocketsphinx counts 100 frames a second
    return Phone(name.upper() if name != "<sil>" else "SIL", start_frame / 100, end_frame / 100)


def lip_sync(samples: np.ndarray, text: str | None = None) -> list[Cue]:
    """Mouth shapes for a voice (int16 at RATE), aligned to ``text`` when given."""
    return shapes(phones_of(samples, text))


# -- shapes to channels ----------------------------------------------------------------------------


def mouth_channels(rig: Rig, jaw: str = "jaw") -> tuple[str, ...]:
    """The channels the mouth shapes drive on ``rig``: the jaw, and the lips if it has them."""
    return (jaw, LIPS) if LIPS in rig.index and jaw != LIPS else (jaw,)


def _lips_range(rig: Rig) -> tuple[float, float]:
    i = rig.index[LIPS]
    shut = rig.rest_angles[i]
    limits = rig.limits[i]
    if limits is None:
        return shut, shut + LIPS_RANGE
    far = max(limits, key=lambda end: abs(end - shut))
    return shut, shut + math.copysign(min(LIPS_RANGE, abs(far - shut)), far - shut)


def mouth_take(
    cues: Sequence[Cue],
    duration: float,
    rig: Rig,
    settings: JawSettings,
    jaw: str = "jaw",
    start: float = 0.0,
) -> ChannelTake:
    """The cues as a channel take, a sample every 10 ms over ``duration`` seconds: the jaw opened
    by each shape's share of ``settings``' range, the lips (if any) rounded by theirs, each
    moving with the settings' attack and release."""
    if not cues:
        raise LipSyncError("no mouth shapes to make a take of")
    channels = mouth_channels(rig, jaw)
    ranges = [(settings.closed, settings.opened)]
    tables = [OPENING]
    if len(channels) > 1:
        ranges.append(_lips_range(rig))
        tables.append(ROUNDING)
    count = max(2, math.ceil(duration / FRAME_SECONDS) + 1)
    t = np.arange(count) * FRAME_SECONDS
    times = np.array([c.t for c in cues])
    which = np.maximum(0, np.searchsorted(times, t, side="right") - 1)
    rise = 1.0 - math.exp(-FRAME_SECONDS / settings.attack) if settings.attack > 0 else 1.0
    fall = 1.0 - math.exp(-FRAME_SECONDS / settings.release) if settings.release > 0 else 1.0
    values = np.empty((count, len(channels)), np.float64)
    for c, ((lo, hi), table) in enumerate(zip(ranges, tables, strict=True)):
        share = 0.0
        for k in range(count):
            target = table[cues[which[k]].shape]
            share += (rise if target > share else fall) * (target - share)
            values[k, c] = lo + share * (hi - lo)
    return ChannelTake(channels, start, ChannelSamples.of(t, values))
