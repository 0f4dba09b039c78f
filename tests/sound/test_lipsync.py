"""Lip sync on the bundled espeak-ng line: shut (X) in its silences, open shapes on its vowels,
the words aligned to a given text, Rhubarb's rules, and the shapes as a take (issue 17)."""

from __future__ import annotations

import itertools
import math

import numpy as np
import pytest
from voices import HELLO_TEXT, hello

from penpuppet.rig import load_rig, rig_from_dict
from penpuppet.sound.jaw import jaw_settings
from penpuppet.sound.lipsync import (
    OPENING,
    Cue,
    LipSyncError,
    Phone,
    lip_sync,
    mouth_take,
    phones_of,
    shapes,
    words_of,
)

VOWELS = {"AA", "AE", "AH", "AO", "AW", "AY", "EH", "ER", "EY", "IH", "IY", "OW", "OY", "UH", "UW"}
OPEN = set("CDEF")  # the shapes with the jaw clearly open
SKULL = load_rig("skull")


def shape_at(cues: list[Cue], t: float) -> str:
    return [c.shape for c in cues if c.t <= t][-1]


def silences(samples: np.ndarray, least: float = 0.2) -> list[tuple[float, float]]:
    """Stretches of at least ``least`` seconds where every 10 ms is below -50 dBFS."""
    frames = samples[: samples.size // 160 * 160].reshape(-1, 160).astype(float) / 32768
    quiet = 10 * np.log10((frames**2).mean(axis=1) + 1e-12) < -50
    out, start = [], None
    for k, q in enumerate([*quiet, False]):
        if q and start is None:
            start = k
        elif not q and start is not None:
            if (k - start) / 100 >= least:
                out.append((start / 100, k / 100))
            start = None
    return out


@pytest.mark.parametrize("text", [None, HELLO_TEXT])
def test_silences_are_shut_and_vowels_open(text: str | None) -> None:
    voice = hello()
    cues = lip_sync(voice, text)
    assert cues[0] == Cue(0.0, "X") and cues[-1].shape == "X"
    assert all(a.t < b.t and a.shape != b.shape for a, b in itertools.pairwise(cues))
    gaps = silences(voice)
    assert len(gaps) >= 3  # before, between the two sentences, after
    for a, b in gaps:
        middle = (a + b) / 2
        assert shape_at(cues, middle) == "X", f"the mouth moves in the silence at {middle:.2f} s"
    # on the vowels (where the aligner puts them) the mouth is open
    vowels = [
        p for p in phones_of(voice, HELLO_TEXT) if p.name in VOWELS and p.end - p.start >= 0.05
    ]
    assert len(vowels) >= 8
    opened = [shape_at(cues, (p.start + p.end) / 2) in OPEN for p in vowels]
    if text is None:  # recognised, not aligned: it hears less, but most vowels still open
        assert sum(opened) >= 0.6 * len(opened), list(zip(vowels, opened, strict=False))
    else:
        assert sum(opened) >= 0.75 * len(opened), list(zip(vowels, opened, strict=False))
        assert not any(shape_at(cues, (p.start + p.end) / 2) in "XA" for p in vowels)


def test_the_text_is_aligned_word_by_word() -> None:
    voice = hello()
    phones = phones_of(voice, HELLO_TEXT)
    names = [p.name for p in phones if p.name != "SIL"]
    assert names[:4] == ["HH", "AH", "L", "OW"]  # hello
    assert names[-3:] == ["HH", "AW", "S"]  # house
    assert all(a.end <= b.start + 1e-9 for a, b in itertools.pairwise(phones))
    speech = [p for p in phones if p.name != "SIL"]
    assert speech[0].start >= 0.2 and speech[-1].end <= voice.size / 16000 - 0.2
    # the pause between the sentences is found as one
    between = [p for p in phones if p.name == "SIL" and 0.8 < p.start < 1.6]
    assert between and between[0].end - between[0].start >= 0.2


def test_words_outside_the_dictionary_and_a_text_that_does_not_fit_are_refused() -> None:
    voice = hello()
    with pytest.raises(LipSyncError, match="not in the English dictionary: flibbertyx"):
        lip_sync(voice, "Hello flibbertyx")
    with pytest.raises(LipSyncError, match="no words"):
        lip_sync(voice, "  ... !")
    with pytest.raises(LipSyncError, match="does not fit the sound"):
        lip_sync(voice, "completely different words spoken here today")
    assert words_of("Hello, there! Don't") == ["hello", "there", "don't"]


def test_rhubarbs_rules() -> None:
    p = [
        Phone("SIL", 0.0, 0.2),
        Phone("M", 0.2, 0.3),  # shut lips
        Phone("AA", 0.3, 0.5),  # wide open
        Phone("OW", 0.5, 1.0),  # rounded, then puckered at 60 %
        Phone("B", 1.0, 1.1),  # closed just before its burst
        Phone("F", 1.1, 1.2),  # teeth on the lip
        Phone("SIL", 1.2, 1.5),
    ]
    cues = shapes(p)
    assert [(c.t, c.shape) for c in cues] == [
        (0.0, "X"),
        (0.2, "A"),
        (0.3, "D"),
        (0.5, "E"),
        (0.8, "F"),
        (0.88, "A"),  # half the OW before it, at most 120 ms
        (1.1, "G"),
        (1.2, "X"),
    ]
    # a phone that allows several shapes takes the one nearest the shape before it
    assert [c.shape for c in shapes([Phone("AA", 0, 0.3), Phone("N", 0.3, 0.4)])] == ["D", "C", "X"]
    assert [c.shape for c in shapes([Phone("UW", 0, 0.3), Phone("N", 0.3, 0.4)])] == ["F", "X"]


def test_the_shapes_drive_the_jaw_as_a_take() -> None:
    settings = jaw_settings(SKULL, attack=0.0, release=0.0)
    cues = [Cue(0.0, "X"), Cue(0.5, "D"), Cue(1.0, "B"), Cue(1.5, "X")]
    take = mouth_take(cues, 2.0, SKULL, settings)
    assert take.channels == ("jaw",)
    t, jaw = take.samples.t, take.samples.values[:, 0]
    assert t[-1] == pytest.approx(2.0) and np.allclose(np.diff(t), 0.01)
    for at, shape in ((0.25, "X"), (0.75, "D"), (1.25, "B"), (1.75, "X")):
        k = round(at * 100)
        want = settings.closed + OPENING[shape] * (settings.opened - settings.closed)
        assert jaw[k] == pytest.approx(want, abs=1e-6)
    smooth = mouth_take(cues, 2.0, SKULL, jaw_settings(SKULL))
    steps = np.abs(np.diff(smooth.samples.values[:, 0]))
    assert steps.max() < np.abs(np.diff(jaw)).max()  # attack and release ease each change


def test_a_rig_with_lips_gets_them_rounded() -> None:
    rig = rig_from_dict(
        {
            "format": "penpuppet-rig",
            "version": 1,
            "name": "mouth",
            "root": "head",
            "joints": [
                {"name": "head", "x": 0.0, "y": 0.0},
                {"name": "jaw", "x": 10.0, "y": -5.0, "limits": [-60.0, -26.0]},
                {"name": "lips", "x": 12.0, "y": 0.0, "limits": [-10.0, 30.0]},
            ],
            "links": [["head", "jaw"], ["head", "lips"]],
        }
    )
    settings = jaw_settings(rig, attack=0.0, release=0.0)
    take = mouth_take([Cue(0.0, "X"), Cue(0.5, "F")], 1.0, rig, settings)
    assert take.channels == ("jaw", "lips")
    lips = take.samples.values[:, 1]
    shut = rig.rest_angles[rig.index["lips"]]
    assert lips[20] == pytest.approx(shut)
    assert lips[80] == pytest.approx(shut + math.radians(20.0), abs=1e-6)  # F: fully rounded
