"""``play`` and ``serve`` chasing MIDI timecode (issue 18): the real chase (``mtc.Chase``) fed a
generated timecode stream on a test's clock, so the play loop's frames can be checked against the
sender's show time with nothing timed: nothing sent before the lock, the timecode followed, run
on through a dropout for the freewheel, then held (said in one line), a jump followed as a seek.
"""

from __future__ import annotations

import io
import threading
from typing import Any

import mido
import pytest

from conftest import ManualClock, free_port, run_cli, wait_for
from penpuppet.control.mtc import Chase, Sender
from penpuppet.control.osc import Command
from penpuppet.control.serve import Controller
from penpuppet.puppet.sim.output import SimOutput
from penpuppet.show.files import load_show
from penpuppet.stage.play import play
from penpuppet.stage.status import StatusLine

START = 3600.0  # 01:00:00:00 at the show's zero
FPS = 25.0


def timecode(show_from: float, show_to: float, wall_at: float) -> list[tuple[float, Any]]:
    """(arrival, message) of a sender's quarter frames from show time ``show_from`` to
    ``show_to``, show time ``show_from`` at wall time ``wall_at`` (a sender started there)."""
    sender = Sender(1, start=START)
    due = [*sender.messages(show_from), *sender.messages(show_to)]
    return [(wall_at + d - show_from, mido.Message.from_bytes([0xF1, b])) for d, b in due]


class Fed:
    """A chase fed the stream's messages as the test's clock reaches their arrival: what a
    MIDI port's thread does in real time (``control.timecode.ChaseInput``)."""

    def __init__(self, stream: list[tuple[float, Any]], freewheel: float = 0.5) -> None:
        self.chase = Chase(START, freewheel=freewheel)
        self.freewheel = freewheel
        self.kind = "MTC"
        self.stream = sorted(stream, key=lambda e: e[0])

    def read(self, now: float) -> tuple[str, float | None, str | None]:
        while self.stream and self.stream[0][0] <= now:
            at, message = self.stream.pop(0)
            self.chase.feed(message, at)
        p = self.chase.position
        return self.chase.state, self.chase.time(now), None if p is None else str(p)

    def describe(self, now: float) -> dict[str, Any]:
        state, t, label = self.read(now)
        return {"state": state, "timecode": label, "time": t}


def test_play_waits_for_the_lock_follows_freewheels_holds_and_seeks_on_a_jump() -> None:
    show = load_show("walk")
    # the timecode runs show 0.5 to 2.0 s from wall 1.0 s, stops (a cable pulled), and comes
    # back at wall 5.0 s at show 3.0 s (the desk jumped on)
    first = timecode(0.5, 2.0, 1.0)
    back = timecode(3.0, 3.9, 5.0)
    fed = Fed(first + back)
    clock = ManualClock(0.0)
    out = SimOutput(show.rig)
    frames: list[tuple[float, float]] = []
    log = io.StringIO()
    result = play(
        show,
        out,
        clock=clock,
        sleep=clock.sleep,
        max_seconds=5.8,
        timecode=fed,
        status=StatusLine(log, clock=clock),
        on_frame=lambda t, _: frames.append((clock.now, t)),
    )
    assert not result.interrupted and out.stopped
    locked_at = fed.chase.locked_at
    # a whole position read: 8 quarter frames (the stream starts at one's first)
    assert locked_at is not None and locked_at == pytest.approx(first[0][0] + 7 / (4 * FPS))
    # nothing before the lock: the outputs stayed where they were
    assert frames and frames[0][0] >= locked_at and result.frames == len(frames)
    last_heard = first[-1][0]
    for wall, t in frames:
        if wall < last_heard + 1.5 / FPS + 0.5:  # locked, then freewheeling on
            assert t == pytest.approx(0.5 + (wall - 1.0), abs=1e-3)
        elif wall < 5.0:  # stopped: held where the timecode was last heard
            assert t == pytest.approx(0.5 + (last_heard - 1.0), abs=1e-3)
        elif fed.chase.state == "locked" and wall > 5.1:  # locked again: the jump followed
            assert t == pytest.approx(3.0 + (wall - 5.0), abs=1e-3)
    assert any(wall > 5.1 and t > 3.0 for wall, t in frames)  # it did lock again
    assert any(last_heard + 0.6 < wall < 5.0 for wall, _ in frames)  # poses held while stopped
    said = log.getvalue()
    assert said.count("penpuppet: timecode locked at 01:00:0") == 2
    assert said.count("penpuppet: timecode lost after 01:00:0") == 1
    assert "holding at 2.0" in said or "holding at 1.9" in said
    assert "walk waiting for timecode" in said and "MTC 01:00:0" in said


def test_serve_sends_nothing_before_the_lock_and_cues_go_at_the_timecode_s_time() -> None:
    show = load_show("shadow-play")
    fed = Fed(timecode(10.0, 12.0, 1.0))
    clock = ManualClock(0.0)
    out = SimOutput(show.rig)
    control = Controller(show, [out], clock, chase=fed)  # type: ignore[arg-type]
    assert control.frame() is None and out.frames == 0
    assert control.apply(Command("go", ("bow",), ("127.0.0.1", 1), False)) == (
        "error",
        "waiting for timecode (--chase): cues go once it locks",
    )
    assert control.apply(Command("pause", (), ("127.0.0.1", 1), False))[0] == "error"
    for held in (("channel", ("hand_f", 60.0)), ("release", ())):  # (an outsider found channel
        # taken and release refused: a channel held that nothing could give back till the lock)
        reply = control.apply(Command(held[0], held[1], ("127.0.0.1", 1), False))
        assert reply == ("error", "waiting for timecode (--chase): cues go once it locks")
    assert control.status()["clock"] is None and control.status()["timecode"]["state"] == "waiting"
    clock.now = 1.5
    assert control.frame() is not None and out.frames == 1
    assert [line[:28] for line in control.news()] == ["timecode locked at 01:00:10:"]
    assert control.apply(Command("go", ("bow",), ("127.0.0.1", 1), False)) == ("ok", None)
    status = control.status()
    assert status["clock"] == pytest.approx(10.5, abs=1e-3) and status["playing"]
    assert status["cue"] == "bow" and status["cue_time"] == pytest.approx(0.0, abs=1e-3)
    clock.now = 2.0
    control.frame()
    assert control.status()["cue_time"] == pytest.approx(0.5, abs=1e-3)
    assert control.news() == []  # told once


def test_chase_is_refused_with_a_range_or_a_speed_in_one_line() -> None:
    result = run_cli("play", "walk", "--chase", "tcp:127.0.0.1:9", "--loop")
    assert result.returncode == 1
    assert "--chase: the timecode says where and how fast, not --loop" in result.stderr
    assert "Traceback" not in result.stderr
    bad = run_cli("serve", "walk", "--chase", "tcp:127.0.0.1", "--seconds", "1")
    assert bad.returncode == 1 and "tcp:HOST:PORT" in bad.stderr


def test_a_chase_input_takes_timecode_from_a_tcp_port_as_a_cable_brings_it() -> None:
    from penpuppet.control.midi import Output
    from penpuppet.control.timecode import ChaseInput

    port = free_port()
    out = Output(f"tcp:127.0.0.1:{port}")
    chase = ChaseInput(f"tcp:127.0.0.1:{port}", start=START)
    try:
        sender = Sender(1, start=START)
        done = threading.Event()

        def send() -> None:  # a position every 80 ms of show time, as fast as it may go
            t = 0.0
            while not done.is_set() and t < 5.0:
                for _, data in sender.messages(t):
                    out.send(mido.Message.from_bytes([0xF1, data]))
                t += 0.01
                done.wait(0.01)

        thread = threading.Thread(target=send, daemon=True)
        thread.start()
        assert wait_for(lambda: chase.chase.locks > 0, 10.0)
        done.set()
        thread.join(5.0)
        state, t, label = chase.read(chase.chase._heard)
        assert state in ("locked", "freewheel", "stopped") and t is not None and label
        assert label.startswith("01:00:0")
        assert chase.describe(chase.chase._heard)["timecode"] == label
    finally:
        chase.close()
        out.close()


def test_serve_goes_back_to_idle_when_the_timecode_is_rewound() -> None:
    show = load_show("shadow-play")
    # the timecode runs from show 10 s, stops at 12 s, and comes back from 3 s (rewound)
    fed = Fed(timecode(10.0, 12.0, 1.0) + timecode(3.0, 6.0, 5.0))
    clock = ManualClock(1.5)
    out = SimOutput(show.rig)
    control = Controller(show, [out], clock, chase=fed)  # type: ignore[arg-type]
    control.frame()
    assert control.apply(Command("go", ("bow",), ("127.0.0.1", 1), False)) == ("ok", None)
    while clock.now < 7.0:
        clock.sleep(0.02)
        control.frame()
    status = control.status()
    assert status["clock"] == pytest.approx(3.0 + (clock.now - 5.0), abs=1e-3)
    # the idle cue, started where the timecode came back (not held from before the rewind
    # until the timecode reached 12 s again)
    assert status["cue"] == "stand" and status["clock"] - status["cue_time"] >= 3.0
    assert control.state.last_at == pytest.approx(status["clock"], abs=1e-3)
