"""``play``: a show to an output, at a steady rate, from a time to a time, looped or not; with
its audio, the audio device's playback position is the show's time (``sound.clock``); chasing a
timecode, the timecode's (``stage/showclock.py`` has the three)."""

from __future__ import annotations

import contextlib
import time
from collections.abc import Callable
from dataclasses import dataclass
from typing import TypedDict, Unpack

from penpuppet.perform.transport import Transport
from penpuppet.puppet.backend import Output
from penpuppet.puppet.pacing import realtime_priority
from penpuppet.show.model import Show
from penpuppet.sound.clock import AudioClock
from penpuppet.sound.device import AudioDevice
from penpuppet.sound.mix import Program
from penpuppet.stage.showclock import AudioTime, ChasedTime, ShowClock, Timecode, TransportTime
from penpuppet.stage.status import Clock, Sleep, StatusLine
from penpuppet.stage.troupe import Troupe


@dataclass(frozen=True)
class Audio:
    """A show's sound and the device it plays on: the loop closes the device when it ends."""

    program: Program
    device: AudioDevice


@dataclass(frozen=True)
class PlayResult:
    frames: int
    end_time: float
    interrupted: bool
    lost: str | None = None  # the output was lost and had not come back when play ended


class PlayOptions(TypedDict, total=False):
    """``play_troupe``'s options, which ``play`` takes as they are."""

    t_from: float
    t_to: float | None
    loop: bool
    speed: float
    rate: float
    status: StatusLine | None
    clock: Clock
    sleep: Sleep
    max_seconds: float | None
    audio: Audio | None
    on_frame: Callable[[float, AudioClock | None], None] | None
    timecode: Timecode | None


def play(show: Show, output: Output, **options: Unpack[PlayOptions]) -> PlayResult:
    """Play a one-character ``show`` to ``output`` (as ``play_troupe``, with its options)."""
    return play_troupe(Troupe.solo(show, output), show.duration, **options)


def play_troupe(
    troupe: Troupe,
    duration: float,
    *,
    t_from: float = 0.0,
    t_to: float | None = None,
    loop: bool = False,
    speed: float = 1.0,
    rate: float = 50.0,
    status: StatusLine | None = None,
    clock: Clock = time.monotonic,
    sleep: Sleep = time.sleep,
    max_seconds: float | None = None,
    audio: Audio | None = None,
    on_frame: Callable[[float, AudioClock | None], None] | None = None,
    timecode: Timecode | None = None,
) -> PlayResult:
    """Play every character of ``troupe`` to its output, each frame all of them for the same
    show time (``duration``: the show's). With ``audio`` the device plays the show's sound
    and its playback position is the show's time (the poses follow the audio, not a clock of
    their own); with ``timecode`` the show chases it (the whole show, the audio following; it ends
    at Ctrl-C or ``max_seconds``). ``on_frame`` is told each frame's show time (and the audio
    clock) as it is sent."""
    try:
        end = duration if t_to is None else min(t_to, duration)
        if t_from >= end and not (t_from == end == 0.0):
            raise ValueError(f"--from {t_from:g} is not before the end ({end:g} s)")
        if timecode is not None and (t_from, t_to, loop, speed) != (0.0, None, False, 1.0):
            raise ValueError("chasing timecode, the timecode says where and how fast")
        looped = (t_from, end) if loop and end > t_from else None
        transport = Transport(end, speed, looped)
        start = clock()
        transport.seek(t_from, start)
        audio_clock = None
        if audio is not None:
            audio_clock = AudioClock(audio.program, start=t_from, speed=speed, loop=looped)
        source: ShowClock = (  # (a chase pauses the audio before the device starts)
            ChasedTime(timecode, end, audio_clock) if timecode is not None
            else TransportTime(transport) if audio_clock is None
            else AudioTime(audio_clock, end)
        )  # fmt: skip
        if audio is not None and audio_clock is not None:
            audio.device.start(audio_clock)
            start = clock()
        transport.play(start)
        return _run(troupe, source, audio_clock, start, end, speed, rate, status,
                    clock, sleep, max_seconds, on_frame)  # fmt: skip
    finally:
        if audio is not None:
            audio.device.close()


def _run(
    troupe: Troupe,
    source: ShowClock,
    audio: AudioClock | None,
    start: float,
    end: float,
    speed: float,
    rate: float,
    status: StatusLine | None,
    clock: Clock,
    sleep: Sleep,
    max_seconds: float | None,
    on_frame: Callable[[float, AudioClock | None], None] | None,
) -> PlayResult:
    frames, t, interrupted = 0, source.time(start) or 0.0, False
    period = 1.0 / rate
    next_frame = start
    # real time: the feeding thread at real-time priority too, where permitted (see
    # realtime_priority); a test's clock: as it is
    priority = realtime_priority() if sleep is time.sleep else contextlib.nullcontext(False)
    with priority:
        try:
            while True:
                now = clock()
                shown = source.time(now)  # None: no time yet, the outputs stay as they are
                if shown is not None:
                    t = shown
                    troupe.send(t, now)
                    if on_frame is not None:
                        on_frame(t, audio)
                    frames += 1
                if status:
                    for line in source.news():
                        status.say(line)
                if status and status.due():
                    at = f"{t:{len(f'{end:.2f}')}.2f}/{end:.2f} s"  # as wide all along
                    head = f"{troupe.name} {at}" + (f" x{speed:g}" if speed != 1.0 else "")
                    words = source.words()
                    head = f"{troupe.name} {words}" if shown is None else f"{head} {words}".rstrip()
                    status.update(troupe.line(head, status.width))
                done = shown is not None and source.finished(now, t)
                if done or (max_seconds is not None and now - start >= max_seconds):
                    break
                next_frame += period
                delay = next_frame - clock()
                if delay > 0:
                    sleep(delay)
                else:
                    next_frame = clock()  # late: do not try to catch up in a burst
        except KeyboardInterrupt:
            interrupted = True
        finally:
            troupe.stop()
    if status:  # the outputs' frames only: they are what reached the puppets
        head = f"{troupe.name}: {'stopped at' if interrupted else 'played to'} {t:.2f} s"
        status.done(troupe.final(head, status.end_width))
    return PlayResult(frames, t, interrupted, troupe.lost)
