"""``live``: a performance from a pen source into a layer, the other layers playing along,
recorded as a take if asked."""

from __future__ import annotations

import contextlib
import sys
import time
from collections import deque
from collections.abc import Iterable
from dataclasses import dataclass
from pathlib import Path

from penpuppet.pen.trace import PanelSample
from penpuppet.perform.layers import Layer, LiveInput
from penpuppet.puppet.backend import Output
from penpuppet.puppet.pacing import realtime_priority
from penpuppet.show.journal import MAX_VALUE, JournalError, Lock
from penpuppet.show.model import Show
from penpuppet.show.recording import Recorder
from penpuppet.sound.clock import AudioClock
from penpuppet.stage.play import Audio
from penpuppet.stage.status import Clock, Sleep, StatusLine, final_lines, live_line
from penpuppet.stage.troupe import Troupe


@dataclass(frozen=True)
class LiveResult:
    samples: int
    recorded: int
    interrupted: bool
    error: str | None = None  # why the recording stopped early (its take is saved, or kept)
    lost: str | None = None  # the output was lost and had not come back when live ended


def live(
    show: Show,
    samples: Iterable[PanelSample],
    output: Output,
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
    lock: Lock | None = None,
    audio: Audio | None = None,
    along: Troupe | None = None,
) -> LiveResult:
    """Perform ``samples`` into ``layer`` through ``key_set``, the other layers playing along.

    The take starts at ``start`` on the timeline; with ``record_to`` it is recorded (journaled as
    it goes) and saved there with the show (``lock``: its journal's lock, taken by the caller
    before it loaded the show). ``stamped`` says the samples carry this clock's times (a live
    tablet), so the status can show the latency from report to pose. With ``audio`` (real
    time only) the show's sound plays from ``start``, and each sample waits for the audio to
    reach its time, so the take lines up with the sound the performer heard. ``along``: the
    show's other characters, each sent its pose for the same show time as every sample's.
    """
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
    priority = contextlib.ExitStack()
    heard: AudioClock | None = None
    if audio is not None:
        priority.callback(audio.device.close)
        if realtime:
            heard = AudioClock(audio.program, start=start)
            audio.device.start(heard)
    if realtime and sleep is time.sleep:  # the feeding thread too (see realtime_priority)
        priority.enter_context(realtime_priority())
    try:
        for s in samples:
            if t0 is None:
                t0 = s.t
            rel = s.t - t0
            if heard is not None:
                _wait_for(heard, start + rel, sleep)
            elif realtime:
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
            output.send(pose, s.t if stamped else None)  # stamped: when its report came
            if along is not None:
                along.send(start + rel, s.t if stamped else None)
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
                span = arrivals[-1] - arrivals[0] if len(arrivals) > 1 else 0.0
                rate = (len(arrivals) - 1) / span if span > 0 else 0.0
                pen = [f"pen {rate:.0f} Hz"]
                wire = output.latency_p99_ms()  # report to the bytes written, where there are
                if stamped and wire is not None:
                    pen.append(f"to wire p99 {wire:.1f} ms")
                elif latencies:
                    pen.append(f"latency {1000 * max(latencies):.1f} ms")
                rec = f" rec {len(recorder)}" if recorder is not None else ""
                head = f"live {start + rel:.2f} s{rec}"
                status.update(live_line(head, output.figures(), status.width, pen))
    except KeyboardInterrupt:
        interrupted = True
    finally:
        try:
            output.stop()
        finally:
            if along is not None:
                along.stop()
        priority.close()
        recorded = len(recorder) if recorder is not None else 0
        if recorder is not None:
            recorder.finish()
            if recorder.warning:
                print(f"penpuppet: {record_to}: {recorder.warning}", file=sys.stderr)
    if status:
        what = f", recorded {recorded} samples to {record_to}" if recorder is not None else ""
        end = final_lines(f"live: {done} samples{what}", output.figures(), status.end_width)
        for part in along.parts if along is not None else ():
            end += final_lines(f"{part.name} along", part.output.figures(), status.end_width)
        status.done(end)
    lost = output.lost
    for part in along.parts if along is not None else ():
        lost = lost or (part.output.lost and f"{part.name}: {part.output.lost}")
    return LiveResult(done, recorded, interrupted, error, lost)


def _wait_for(audio: AudioClock, t: float, sleep: Sleep) -> None:
    """Until the audio reaches show time ``t`` (at once if it is there: a tablet's sample
    that came late is not held back), or half a second longer than it should take (a device
    that stopped pulling does not stop the performance)."""
    behind = t - audio.position()
    budget = behind / audio.speed + 0.5
    while behind > 0 and budget > 0:
        step = min(behind / audio.speed, 0.005)
        sleep(step)
        budget -= step
        behind = t - audio.position()
