"""The live jaw: blocks from a capture device cut into frames, each frame's jaw out through the
same follower a file goes through (issue 17). No timing is asserted: the bench measures it."""

from __future__ import annotations

import itertools

import numpy as np
from voices import hello

from penpuppet.rig import load_rig
from penpuppet.sound.jaw import FRAME, JawFollower, frames, jaw_settings
from penpuppet.sound.live import FrameCutter, Microphone, SimulatedCapture, follow

SETTINGS = jaw_settings(load_rig("skull"))


def test_blocks_of_any_length_become_the_frames_of_the_file() -> None:
    voice = hello()[:5000]
    cutter = FrameCutter()
    got = []
    sizes = itertools.cycle([1, 79, 80, 161, 7, 320])
    at = 0
    while at < voice.size:
        n = next(sizes)
        got += [f.samples for f in cutter.cut(voice[at : at + n], 0.0)]
        at += n
    whole = voice.size // FRAME
    assert len(got) == whole
    assert np.array_equal(np.stack(got), frames(voice)[:whole])


def test_a_voice_captured_in_real_time_moves_the_jaw_as_the_file_does_frame_by_frame() -> None:
    voice = hello()[: 16000 * 2]
    sent: list[float] = []
    with SimulatedCapture(voice) as capture:
        latencies = follow(capture.frames(), JawFollower(SETTINGS), sent.append)
    live = JawFollower(SETTINGS)
    expected = [live.feed(f) for f in frames(voice)[: voice.size // FRAME]]
    assert sent == expected  # the same commands, in the same order, none lost
    assert len(latencies) == len(sent) and all(x >= 0 for x in latencies)
    assert min(sent) < SETTINGS.closed - 0.3  # the jaw opened while it spoke


def test_the_microphone_path_runs_on_miniaudios_null_device() -> None:
    sent: list[float] = []
    with Microphone(null=True) as mic:
        follow(itertools.islice(mic.frames(), 30), JawFollower(SETTINGS), sent.append)
    assert len(sent) == 30 and all(a == SETTINGS.closed for a in sent)  # silence: shut
