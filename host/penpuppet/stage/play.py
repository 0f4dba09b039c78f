"""``play``: a show to an output, at a steady rate, from a time to a time, looped or not."""

from __future__ import annotations

import contextlib
import time
from dataclasses import dataclass

from penpuppet.perform.transport import Transport
from penpuppet.puppet.backend import Output
from penpuppet.puppet.output import realtime_priority
from penpuppet.show.model import Show
from penpuppet.stage.status import Clock, Sleep, StatusLine, final_lines, live_line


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
) -> PlayResult:
    end = show.duration if t_to is None else min(t_to, show.duration)
    if t_from >= end and not (t_from == end == 0.0):
        raise ValueError(f"--from {t_from:g} is not before the end ({end:g} s)")
    transport = Transport(end, speed, (t_from, end) if loop and end > t_from else None)
    start = clock()
    transport.seek(t_from, start)
    transport.play(start)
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
                t = transport.position(now)
                output.send(composer.pose_at(t), now)
                frames += 1
                if status and status.due():
                    at = f"{t:{len(f'{end:.2f}')}.2f}/{end:.2f} s"  # as wide all along
                    head = f"{show.name} {at}" + (f" x{speed:g}" if speed != 1.0 else "")
                    status.update(live_line(head, output.figures(), status.width))
                if transport.finished(now) or (
                    max_seconds is not None and now - start >= max_seconds
                ):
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
