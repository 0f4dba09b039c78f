"""Trimming a take: the part kept plays as it did, from where it was on the timeline."""

from __future__ import annotations

import numpy as np
import pytest

from penpuppet.perform.takes import ChannelSamples, ChannelTake, PenTake, Samples, trim


def test_a_trimmed_pen_take_plays_its_part_as_it_did() -> None:
    t = np.linspace(0.0, 2.0, 21)
    samples = Samples.of(t, t / 2, 1 - t / 2, np.full(21, 0.5), np.ones(21), t * 10, -t)
    take = PenTake("keys", 3.0, samples)
    cut = trim(take, 0.55, 1.23)
    assert cut.start == pytest.approx(3.55) and cut.end == pytest.approx(4.23)
    assert cut.samples.t[0] == 0.0 and cut.key_set == "keys"
    for u in (0.0, 0.1, 0.4, 0.68):
        assert cut.samples.at(u) == pytest.approx(take.samples.at(u + 0.55))
        assert cut.samples.tilt_at(u) == pytest.approx(take.samples.tilt_at(u + 0.55))
    assert trim(take, -1.0, 99.0).samples.duration == pytest.approx(2.0)  # clamped to it
    with pytest.raises(ValueError, match="earlier"):
        trim(take, 1.5, 1.0)


def test_a_trimmed_channel_take_keeps_its_channels() -> None:
    t = np.linspace(0.0, 1.0, 11)
    take = ChannelTake(("root_x", "knee"), 0.0, ChannelSamples.of(t, np.c_[t, 2 * t]))
    cut = trim(take, 0.25, 0.75)
    assert cut.channels == take.channels and cut.start == 0.25
    assert cut.samples.at(0.0) == pytest.approx([0.25, 0.5])
    assert cut.samples.at(0.5) == pytest.approx([0.75, 1.5])
