"""The real-time loops: ``play`` a show to an output, and perform ``live`` from a pen source.

Both send the composed pose to the output at a steady rate and keep a one-line status on
stderr (rewritten in place on a terminal, once a second otherwise). Ctrl-C stops cleanly: the
output goes to its safe state and a take being recorded is saved.
"""

from __future__ import annotations

import shutil
import sys
import time
from collections import deque
from collections.abc import Callable, Iterable
from dataclasses import dataclass
from pathlib import Path

from penpuppet.pen.trace import PenSample
from penpuppet.perform.layers import Layer, LiveInput
from penpuppet.perform.timeline import Transport
from penpuppet.puppet.sim import SimOutput
from penpuppet.show.model import Show

Clock = Callable[[], float]
Sleep = Callable[[float], None]


class StatusLine:
    def __init__(self, stream=None, clock: Clock = time.monotonic) -> None:
        self.stream = stream or sys.stderr
        self.live = self.stream.isatty()
        self._clock = clock
        self._last = -1e9

    def due(self) -> bool:
        """Whether a line would be shown now (so callers build it only then)."""
        return self._clock() - self._last >= (0.05 if self.live else 1.0)

    def update(self, text: str, force: bool = False) -> None:
        if not (force or self.due()):
            return
        if self.live:  # one line that fits the terminal: a wrapped line is not rewritten
            width = max(20, shutil.get_terminal_size((100, 24)).columns - 1)
            self._write("\r" + text[:width].ljust(width))
        else:
            self._write(text + "\n")
        self._last = self._clock()

    def done(self, text: str) -> None:
        if self.live:
            width = max(20, shutil.get_terminal_size((100, 24)).columns - 1)
            self._write("\r" + " " * width + "\r" + text + "\n")
        else:
            self._write(text + "\n")

    def _write(self, text: str) -> None:
        """A status that cannot be shown (stderr full or gone) is given up, never the take."""
        if self.stream is None:
            return
        try:
            self.stream.write(text)
            self.stream.flush()
        except (OSError, ValueError):
            self.stream = None


@dataclass(frozen=True)
class PlayResult:
    frames: int
    end_time: float
    interrupted: bool
    lost: str | None = None  # the output was lost and had not come back when play ended


def play(
    show: Show,
    output: SimOutput,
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
    try:
        while True:
            now = clock()
            t = transport.position(now)
            output.send(composer.pose_at(t), now)
            frames += 1
            if status and status.due():
                status.update(f"{show.name} {t:7.2f}/{end:.2f} s  x{speed:g}  {output.status()}")
            if transport.finished(now) or (max_seconds is not None and now - start >= max_seconds):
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
    if status:
        status.done(
            f"{show.name}: {f'stopped at {t:.2f} s' if interrupted else f'played to {t:.2f} s'}, "
            f"{frames} frames; {output.status()}"
        )
    return PlayResult(frames, t, interrupted, getattr(output, "lost", None))


@dataclass(frozen=True)
class LiveResult:
    samples: int
    recorded: int
    interrupted: bool
    error: str | None = None  # why the recording stopped early (its take is saved, or kept)
    lost: str | None = None  # the output was lost and had not come back when live ended


def live(
    show: Show,
    samples: Iterable[PenSample],
    output: SimOutput,
    *,
    layer: Layer,
    key_set: str,
    start: float,
    record_to: Path | None = None,
    realtime: bool = True,
    status: StatusLine | None = None,
    clock: Clock = time.monotonic,
    sleep: Sleep = time.sleep,
    stamped: bool = False,
    lock=None,
) -> LiveResult:
    """Perform ``samples`` into ``layer`` through ``key_set``, the other layers playing along.

    The take starts at ``start`` on the timeline; with ``record_to`` it is recorded (journaled as
    it goes) and saved there with the show (``lock``: its journal's lock, taken by the caller
    before it loaded the show). ``stamped`` says the samples carry this clock's times (a live
    tablet), so the status can show the latency from report to pose.
    """
    from penpuppet.show.journal import MAX_VALUE, JournalError
    from penpuppet.show.recording import Recorder

    recorder = (
        Recorder(show, record_to, layer, start=start, key_set=key_set, clock=clock, lock=lock)
        if record_to is not None
        else None
    )
    stage_show = recorder.show if recorder is not None else show.with_layer(layer)
    composer = stage_show.composer
    t0: float | None = None
    wall0 = clock()
    done, interrupted = 0, False
    error: str | None = None
    arrivals: deque[float] = deque(maxlen=200)
    latencies: deque[float] = deque(maxlen=200)
    try:
        for s in samples:
            if t0 is None:
                t0 = s.t
            rel = s.t - t0
            if realtime:
                delay = wall0 + rel - clock()
                if delay > 0:
                    sleep(delay)
            x, y = min(max(s.x, -MAX_VALUE), MAX_VALUE), min(max(s.y, -MAX_VALUE), MAX_VALUE)
            pose = composer.pose_at(
                start + rel,
                LiveInput(
                    layer.name,
                    x,
                    y,
                    s.pressure,
                    key_set=key_set,
                    tilt_x=s.tilt_x,
                    tilt_y=s.tilt_y,
                ),
            )
            output.send(pose)
            if recorder is not None:
                try:
                    recorder.add(rel, s.x, s.y, s.pressure, s.buttons, s.tilt_x, s.tilt_y)
                except JournalError as e:  # a full disk: stop now, loudly, keep what we have
                    error = e.message
                    break
            done += 1
            arrivals.append(clock())
            if stamped:
                latencies.append(clock() - s.t)
            if status and status.due():
                rec = f" recording {len(recorder)}" if recorder is not None else ""
                span = arrivals[-1] - arrivals[0] if len(arrivals) > 1 else 0.0
                rate = (len(arrivals) - 1) / span if span > 0 else 0.0
                lat = f" latency {1000 * max(latencies):.1f} ms" if latencies else ""
                status.update(
                    f"live {start + rel:7.2f} s  pen ({s.x:.3f},{s.y:.3f}) "
                    f"p={s.pressure:.2f} {rate:.0f} Hz{lat}{rec}  {output.status()}"
                )
    except KeyboardInterrupt:
        interrupted = True
    finally:
        output.stop()
        recorded = len(recorder) if recorder is not None else 0
        if recorder is not None:
            recorder.finish()
            if recorder.warning:
                print(f"penpuppet: {record_to}: {recorder.warning}", file=sys.stderr)
    if status:
        what = f", recorded {recorded} samples to {record_to}" if recorder is not None else ""
        status.done(f"live: {done} samples{what}; {output.status()}")
    return LiveResult(done, recorded, interrupted, error, getattr(output, "lost", None))
