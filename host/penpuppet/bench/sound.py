"""Sound figures: how fast a voice becomes a take, and how late the live jaw answers.

- ``lipsync_rtf``: seconds of voice lip-synced (aligned to its text) per second of work, the
  model already loaded (``lipsync_model_load_ms`` is that loading, once a process);
  ``lipsync_recognised_rtf`` the same without the text; ``jaw_rtf`` for the loudness jaw.
- ``jaw_live_latency_ms``: a voice captured in real time by the simulated capture device (5 ms
  periods from its own thread, as a driver hands them over) -> 10 ms frames -> the jaw follower
  -> the command handed on: the 99th percentile over the frames, from each frame's first sample
  (its length, 10 ms, included) to its command.
"""

from __future__ import annotations

import time

import numpy as np

from penpuppet.bench.timing import Figures
from penpuppet.rig import load_rig
from penpuppet.show.examples import HELLO_TEXT, HELLO_VOICE
from penpuppet.sound import lipsync
from penpuppet.sound.jaw import FRAME_SECONDS, JawFollower, jaw_settings, jaw_track
from penpuppet.sound.live import SimulatedCapture, follow
from penpuppet.sound.voice import RATE, read_voice


def bench_sound(quick: bool = False) -> Figures:
    voice = read_voice(HELLO_VOICE)
    seconds = voice.size / RATE
    runs = 2 if quick else 6
    lipsync._decoder.cache_clear()  # the first analysis in a process loads the model
    t0 = time.perf_counter()
    lipsync._decoder(True)
    load_ms = (time.perf_counter() - t0) * 1000
    figures: Figures = {"lipsync_model_load_ms": round(load_ms, 1)}
    for name, text in (("lipsync_rtf", HELLO_TEXT), ("lipsync_recognised_rtf", None)):
        lipsync.lip_sync(voice, text)  # warm: the recogniser's model loaded
        t0 = time.perf_counter()
        for _ in range(runs):
            lipsync.lip_sync(voice, text)
        figures[name] = round(runs * seconds / (time.perf_counter() - t0), 1)
    settings = jaw_settings(load_rig("skull"))
    t0 = time.perf_counter()
    for _ in range(runs):
        jaw_track(voice, settings)
    figures["jaw_rtf"] = round(runs * seconds / (time.perf_counter() - t0), 1)
    sent: list[float] = []
    played = voice[: int(1.5 * RATE)] if quick else voice
    with SimulatedCapture(played) as capture:
        latencies = follow(capture.frames(), JawFollower(settings), sent.append)
    p99 = float(np.percentile(latencies, 99)) + FRAME_SECONDS
    figures["jaw_live_latency_ms"] = round(p99 * 1000, 2)
    return figures
