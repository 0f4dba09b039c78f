"""The loudness jaw: it follows a voice's loudness, keeps shut for noise and music, runs the same
live (frame by frame) as over a file, and gives an ordinary take (issue 17)."""

from __future__ import annotations

import math

import numpy as np
import pytest
from voices import chords, envelope_voice, hello, melody, rumble, white_noise

from penpuppet.perform.layers import Composer, Layer, channel_index
from penpuppet.rig import load_rig
from penpuppet.sound.jaw import (
    FRAME,
    FRAME_SECONDS,
    JawFollower,
    JawSettings,
    frames,
    jaw_settings,
    jaw_take,
    jaw_track,
)

SKULL = load_rig("skull")
SETTINGS = jaw_settings(SKULL)


def opening(angles: np.ndarray, s: JawSettings = SETTINGS) -> np.ndarray:
    """0 shut to 1 fully open."""
    return (angles - s.closed) / (s.opened - s.closed)


def test_the_skull_jaw_is_shut_as_drawn_and_opens_to_its_far_limit() -> None:
    i = SKULL.index["jaw"]
    assert SETTINGS.closed == pytest.approx(SKULL.rest_angles[i])
    lo, _hi = SKULL.limits[i]
    assert SETTINGS.opened == pytest.approx(lo)  # the jaw drops: its lower limit is open
    assert 25 <= math.degrees(SETTINGS.closed - SETTINGS.opened) <= 35
    with pytest.raises(ValueError, match="outside jaw's limits"):
        jaw_settings(SKULL, open_deg=-90.0)
    with pytest.raises(ValueError, match="no joint 'mouth'"):
        jaw_settings(SKULL, "mouth")
    with pytest.raises(ValueError, match="loudness range"):
        jaw_settings(SKULL, floor_db=-10.0, full_db=-20.0)


def test_the_jaw_follows_the_loudness_of_each_syllable_and_shuts_between() -> None:
    voice, spans = envelope_voice()
    t, angles = jaw_track(voice, SETTINGS)
    assert t.size == -(-voice.size // FRAME) and t[1] - t[0] == pytest.approx(FRAME_SECONDS)
    o = opening(angles)
    assert o.min() >= -1e-9 and o.max() <= 1 + 1e-9  # never beyond its range
    peaks = []
    for start, end, _amp in spans:
        inside = (t >= start + 0.05) & (t <= end - 0.05)
        peaks.append(o[inside].max())
        gap = (t >= end + 0.25) & (t <= end + 0.35)  # after the release, before the next
        assert o[gap].max() < 0.02, f"the jaw stays open after the syllable at {start} s"
    assert min(peaks) > 0.05, "each syllable opens the jaw"
    amps = [amp for _, _, amp in spans]
    # louder syllables open it further: the order of the peaks is the order of the loudness
    assert peaks[1] < peaks[2] < peaks[0] and peaks[1] < peaks[2] < peaks[3]
    assert peaks[0] == pytest.approx(peaks[3], abs=0.1)  # the same loudness, the same opening
    assert np.argsort(peaks).tolist() in (np.argsort(amps).tolist(), [1, 2, 3, 0])
    before = t < spans[0][0] - 0.1
    assert o[before].max() == 0.0  # silence: shut


@pytest.mark.parametrize("sound", [white_noise, rumble, chords, melody])
def test_noise_and_music_leave_the_jaw_shut(sound) -> None:
    samples = sound()
    _, angles = jaw_track(samples, SETTINGS)
    assert np.abs(opening(angles)).max() < 1e-6, f"{sound.__name__} flapped the jaw"
    live = JawFollower(SETTINGS)
    fed = np.array([live.feed(f) for f in frames(samples)])
    assert np.abs(opening(fed)).max() < 1e-6, f"{sound.__name__} flapped the live jaw"


def test_the_same_noise_under_a_voice_still_lets_the_voice_through() -> None:
    voice = hello()
    noise = white_noise(voice.size / 16000, 0.01)[: voice.size]
    mixed = np.clip(voice.astype(np.int32) + noise, -32768, 32767).astype(np.int16)
    _, clean = jaw_track(voice, SETTINGS)
    _, noisy = jaw_track(mixed, SETTINGS)
    assert opening(clean).max() > 0.8 and opening(noisy).max() > 0.8


def test_live_frames_give_the_jaw_of_the_file_once_the_gate_is_open() -> None:
    voice = hello()
    _, offline = jaw_track(voice, SETTINGS)
    live = JawFollower(SETTINGS)
    fed = np.array([live.feed(f) for f in frames(voice)])
    assert opening(fed[:20]).max() == 0.0  # the line's leading silence
    assert opening(fed).max() > 0.8
    # live, the gate opens only where the file's is open (it decides later, never earlier),
    # and there the two jaws move together
    assert (opening(offline)[opening(fed) > 0.0] > 0.0).all()
    both = (opening(fed) > 0.05) & (opening(offline) > 0.05)
    assert both.sum() > 100
    assert np.median(np.abs(opening(fed)[both] - opening(offline)[both])) < 0.05
    first_live = np.argmax(opening(fed) > 0.05)
    first_file = np.argmax(opening(offline) > 0.05)
    assert first_file <= first_live


def test_attack_and_release_set_how_fast_it_opens_and_shuts() -> None:
    voice, spans = envelope_voice()
    slow = jaw_settings(SKULL, attack=0.2, release=0.4)
    _, fast_angles = jaw_track(voice, SETTINGS)
    t, slow_angles = jaw_track(voice, slow)
    end = spans[0][1]
    after = (t > end + 0.05) & (t < end + 0.15)
    assert opening(slow_angles, slow)[after].min() > opening(fast_angles)[after].max()
    k = int(np.argmax(opening(fast_angles) > 0.3))  # the fast jaw opening
    assert 0.0 <= opening(slow_angles, slow)[k] < 0.5 * opening(fast_angles)[k]


def test_a_frame_of_the_wrong_length_is_refused() -> None:
    with pytest.raises(ValueError, match="160 samples"):
        JawFollower(SETTINGS).feed(np.zeros(100, np.int16))


def test_the_jaw_is_an_ordinary_take_that_layers_and_mutes() -> None:
    take = jaw_take(hello(), SETTINGS, start=1.0)
    assert take.channels == ("jaw",) and take.start == 1.0
    layer = Layer("jaw", (take,), frozenset({"jaw"}))
    composer = Composer(SKULL, (), (layer,))
    jaw = channel_index(SKULL, "jaw")
    k = int(np.argmax(take.samples.values[:, 0] < SETTINGS.closed - 0.3))  # wide open here
    at = take.start + float(take.samples.t[k])
    assert composer.values_at(at)[jaw] == pytest.approx(float(take.samples.values[k, 0]), abs=1e-6)
    others = [i for i in range(SKULL.rest.values.size) if i != jaw]
    assert np.allclose(composer.values_at(at)[others], SKULL.rest.values[others])
    muted = Composer(SKULL, (), (Layer("jaw", (take,), frozenset({"jaw"}), mute=True),))
    assert muted.values_at(at)[jaw] == pytest.approx(SKULL.rest.values[jaw])
