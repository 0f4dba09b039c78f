"""``play``: a show to an output, at a steady rate, from a time to a time, looped or not; with
its audio, the audio device's playback position is the show's time (``sound.clock``)."""

from __future__ import annotations

import contextlib
import time
from collections.abc import Callable
from dataclasses import dataclass

from penpuppet.perform.transport import Transport
from penpuppet.puppet.backend import Output
from penpuppet.puppet.output import realtime_priority
from penpuppet.show.model import Show
from penpuppet.sound.clock import AudioClock
from penpuppet.sound.device import AudioDevice
from penpuppet.sound.mix import Program
from penpuppet.stage.status import Clock, Sleep, StatusLine, final_lines, live_line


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


def play(
    show: Show,
    output: Output,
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
) -> PlayResult:
    """Play ``show`` to ``output``. With ``audio`` the device plays the show's sound and its
    playback position is the show's time (the poses follow the audio, not a clock of their
    own); ``on_frame`` is told each frame's show time (and the audio clock) as it is sent."""
    try:
        end = show.duration if t_to is None else min(t_to, show.duration)
        if t_from >= end and not (t_from == end == 0.0):
            raise ValueError(f"--from {t_from:g} is not before the end ({end:g} s)")
        looped = (t_from, end) if loop and end > t_from else None
        transport = Transport(end, speed, looped)
        start = clock()
        transport.seek(t_from, start)
        audio_clock = None
        if audio is not None:
            audio_clock = AudioClock(audio.program, start=t_from, speed=speed, loop=looped)
            audio.device.start(audio_clock)
            start = clock()
        transport.play(start)
        return _run(show, output, transport, audio_clock, start, end, speed, rate, status,
                    clock, sleep, max_seconds, on_frame)  # fmt: skip
    finally:
        if audio is not None:
            audio.device.close()


def _run(
    show: Show,
    output: Output,
    transport: Transport,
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
    t_from = transport.position(start)
    composer = show.composer
    frames, t, interrupted = 0, t_from, False
    period = 1.0 / rate
    next_frame = start
    # real time: the feeding thread at real-time priority too, where permitted (see
    # realtime_priority); a test's clock: as it is
    priority = realtime_priority() if sleep is time.sleep else contextlib.nullcontext(False)
    with priority:
        try:
            while True:
                now = clock()
                t = transport.position(now) if audio is None else _heard(audio, end)
                output.send(composer.pose_at(t), now)
                if on_frame is not None:
                    on_frame(t, audio)
                frames += 1
                if status and status.due():
                    at = f"{t:{len(f'{end:.2f}')}.2f}/{end:.2f} s"  # as wide all along
                    head = f"{show.name} {at}" + (f" x{speed:g}" if speed != 1.0 else "")
                    status.update(live_line(head, output.figures(), status.width))
                # with audio, ended by the time this frame was made for (read again, the clock
                # may have passed the end since: the end's own pose would never be sent)
                done = transport.finished(now) if audio is None else audio.loop is None and t >= end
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
            output.stop()
    if status:  # the output's frames only: they are what reached the puppet
        head = f"{show.name}: {'stopped at' if interrupted else 'played to'} {t:.2f} s"
        status.done(final_lines(head, output.figures(), status.end_width))
    return PlayResult(frames, t, interrupted, output.lost)


def _heard(audio: AudioClock, end: float) -> float:
    """The audio clock's time, held at the end as the transport's is (looped, it wraps)."""
    t = audio.position()
    return t if audio.loop is not None else min(t, end)
