"""MIDI timecode sent for a playing show (``control/timecode.py``'s ``MtcOut``, ``play
--mtc-out``, issue 18): the bytes it sends decoded by mido's own parser and chased by our own
``Chase``, on a test's clock (nothing timed): quarter frames that follow the show, a full frame
where it starts and wherever it jumps, none while it stands; then ``play`` as a user runs it,
chased by ``penpuppet timecode watch`` over tcp:."""

from __future__ import annotations

import itertools
import json
import subprocess
from typing import Any

import mido
import pytest

from conftest import CLI, ManualClock, free_port
from penpuppet.control.mtc import FPS, Chase
from penpuppet.control.timecode import MtcOut

START = 3600.0


class Wire:
    """A port that keeps the bytes sent and when (a MIDI cable's view)."""

    def __init__(self, clock: ManualClock) -> None:
        self.clock = clock
        self.sent: list[tuple[float, bytes]] = []

    def send(self, message: Any) -> None:
        self.sent.append((self.clock.now, bytes(message.bytes())))

    def close(self) -> None:
        pass


def decoded(wire: Wire) -> list[tuple[float, mido.Message]]:
    """What a receiver reads: the bytes through mido's parser."""
    parser = mido.Parser()
    out = []
    for at, data in wire.sent:
        parser.feed(data)
        out += [(at, m) for m in parser]
    return out


def run(out: MtcOut, clock: ManualClock, show_at, until: float, frames: list) -> None:
    """The play loop's frames (every 20 ms, the show at ``show_at(wall)``) with the sender's
    own thread's pumps between them (every 2.5 ms)."""
    tick = round(clock.now * 400)
    while tick < round(until * 400):
        clock.now = tick / 400
        if tick % 8 == 0:
            t = show_at(clock.now)
            frames.append((clock.now, t))
            out.frame(t, clock.now)
        else:
            out.pump(clock.now)
        tick += 1
    clock.now = tick / 400


def test_the_timecode_sent_is_the_show_s_time_and_a_seek_is_a_full_frame() -> None:
    clock = ManualClock(10.0)
    wire = Wire(clock)
    out = MtcOut("test", rate=1, start=START, port=wire, clock=clock)
    frames: list[tuple[float, float]] = []
    run(out, clock, lambda w: w - 10.0, 12.0, frames)  # 2 s from the show's zero
    run(out, clock, lambda w: w - 12.0 + 5.0, 14.0, frames)  # sought to 5 s
    run(out, clock, lambda w: 7.0, 15.0, frames)  # paused where it was
    messages = decoded(wire)
    assert messages[0][1].type == "sysex" and messages[0][0] == 10.0  # where it starts
    full = [(at, m) for at, m in messages if m.type == "sysex"]
    assert [at for at, _ in full] == [10.0, 12.0]  # where it started, where it was sought to
    quarters = [(at, m) for at, m in messages if m.type == "quarter_frame"]
    # none once a frame stood (the one between was the show's last before it stood)
    assert not [at for at, _ in quarters if at > 14.02]
    # in order, a piece after another, from a whole position's first at each (re)start
    pieces = [m.frame_type for _, m in quarters]
    assert pieces[0] == 0 and all(b == (a + 1) % 8 or b == 0 for a, b in itertools.pairwise(pieces))
    # 100 quarter frames a second at 25 fps, each sent at most a pump after it was due
    assert len([q for q in quarters if q[0] < 12.0]) == pytest.approx(200, abs=10)
    # our chase, fed what came off the wire, gives the show's time at every frame
    chase = Chase(start=START)
    seen = iter(messages)
    pending = next(seen, None)
    errors: list[float] = []
    for wall, t in frames:
        while pending is not None and pending[0] <= wall:
            chase.feed(pending[1], pending[0])
            pending = next(seen, None)
        shown = chase.time(wall)
        if chase.state == "locked" and shown is not None and wall < 14.0:
            errors.append(abs(shown - t))
    assert errors and max(errors) < 0.005  # within a pump and a half of the sender
    assert chase.jumps == 0 and chase.locks == 2  # the seek: located, then locked again
    assert chase.time(15.0) == pytest.approx(7.0, abs=1 / FPS[1])  # located at the pause


def test_a_loop_is_located_as_it_wraps() -> None:
    clock = ManualClock(0.0)
    wire = Wire(clock)
    out = MtcOut("test", rate=3, start=0.0, port=wire, clock=clock)
    run(out, clock, lambda w: w % 1.0, 2.5, [])
    full = [at for at, m in decoded(wire) if m.type == "sysex"]
    assert full == [0.0, 1.0, 2.0]


def test_play_sends_timecode_that_timecode_watch_chases_over_tcp() -> None:
    spec = f"tcp:127.0.0.1:{free_port()}"
    play = subprocess.Popen(
        [*CLI, "play", "walk", "--mtc-out", spec, "--offset", "01:00:00:00"],
        stderr=subprocess.PIPE,
        text=True,
    )
    try:
        watch = subprocess.run(
            [
                *CLI,
                "timecode",
                "watch",
                spec,
                "--offset",
                "01:00:00:00",
                "--for",
                "2.5",
                "--every",
                "0.25",
            ],
            capture_output=True,
            check=False,
            text=True,
            timeout=60,
        )
    finally:
        _, err = play.communicate(timeout=60)
    assert play.returncode == 0, err
    assert watch.returncode == 0, watch.stderr
    lines = [json.loads(line) for line in watch.stdout.splitlines()]
    locked = [line for line in lines if line["state"] == "locked"]
    assert locked, lines
    times = [line["show_time"] for line in locked]
    assert all(0.0 <= t <= 4.0 for t in times) and times == sorted(times)
    assert all(line["timecode"].startswith("01:00:0") for line in locked)
