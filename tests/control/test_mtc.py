"""MIDI timecode (``control/mtc.py``): positions through quarter frames and full frames as bytes
on a wire (mido parses them), the chase's lock, nudges, jumps, freewheel and stop, on given
arrival times (no clock is read: nothing here is timed)."""

from __future__ import annotations

import itertools
import random

import mido
import pytest
from hypothesis import given
from hypothesis import strategies as st

from penpuppet.control.mtc import (
    FPS,
    Chase,
    Position,
    Sender,
    frames_a_day,
    full_frame,
    parse_position,
    position_of,
    quarter_frames,
)


def wire(data: int) -> mido.Message:
    """A quarter frame as it comes off a MIDI cable: two bytes, parsed by mido."""
    return mido.Message.from_bytes([0xF1, data])


def stream(sender: Sender, seconds: float, jitter: float = 0.0, seed: int = 1):
    """(arrival, message) of a sender's quarter frames over ``seconds`` of show time, each
    arriving up to ``jitter`` late (a MIDI interface's USB frames)."""
    rng = random.Random(seed)
    for due, data in [*sender.messages(0.0), *sender.messages(seconds)]:
        yield due + rng.uniform(0, jitter), wire(data)


@given(st.sampled_from(sorted(FPS)), st.integers(0, 24 * 3600 * 24))
def test_a_position_survives_its_quarter_frames_and_its_full_frame(rate, frame) -> None:
    p = position_of(frame % (24 * 3600 * 24), rate)
    assert position_of(p.frame_number, rate) == p
    chase = Chase()
    for k, data in enumerate(quarter_frames(p)):
        chase.feed(wire(data), k * 0.01)
    assert chase.position == p and chase.state == "locked"
    located = Chase()
    located.feed(mido.Message("sysex", data=full_frame(p)), 5.0)
    assert located.position == p and located.state == "located"
    # held (a located sender is parked), its show time within half a day of the start (a
    # drop-frame day is 86.4 ms short of 86400 s)
    day = frames_a_day(rate) / FPS[rate]
    assert located.time(9.0) == pytest.approx((p.time + day / 2) % day - day / 2)


def test_drop_frame_labels_skip_frames_0_and_1_but_every_tenth_minute() -> None:
    assert str(position_of(1800, 2)) == "00:01:00;02"
    assert position_of(17982, 2) == Position(0, 10, 0, 0, 2)
    assert parse_position("01:00:00:00", 1).time == 3600.0
    with pytest.raises(ValueError, match="dropped"):
        parse_position("00:01:00;01", 2)
    with pytest.raises(ValueError, match="out of range"):
        parse_position("00:00:00:25", 1)
    with pytest.raises(ValueError, match="HH:MM:SS:FF"):
        parse_position("1:2:3", 1)
    with pytest.raises(ValueError, match="drop-frame"):
        parse_position("01:00:00;00", 1)


@pytest.mark.parametrize("rate", sorted(FPS))
def test_a_show_crossing_midnight_runs_on(rate) -> None:
    start = parse_position("23:59:00;02" if rate == 2 else "23:59:00:00", rate).time
    sender = Sender(rate, start=start)
    chase = Chase(start=start)
    seen = []
    for due, data in [*sender.messages(57.0), *sender.messages(63.0)]:
        chase.feed(wire(data), due)
        if chase.state == "locked":
            seen.append((due, chase.time(due)))
    assert chase.jumps == 0 and seen and seen[-1][1] == pytest.approx(63.0, abs=0.01)
    assert all(abs(t - due) < 0.005 for due, t in seen)
    midnight = Chase()  # a show from 00:00:00:00: 23:59:59 is a second before it
    before = Sender(rate, start=0.0)
    for due, data in [*before.messages(-2.0), *before.messages(1.0)]:
        midnight.feed(wire(data), due)
    assert midnight.jumps == 0 and midnight.time(1.0) == pytest.approx(1.0, abs=0.01)


@pytest.mark.parametrize("rate", sorted(FPS))
@pytest.mark.parametrize("phase", range(8))
def test_it_locks_within_two_positions_from_any_phase(rate, phase) -> None:
    fps = FPS[rate]
    sender = Sender(rate, start=3600.0)  # the show's zero at 01:00:00:00
    messages = list(stream(sender, 1.0))[phase:]
    chase = Chase(start=3600.0)
    for at, m in messages:
        chase.feed(m, at)
        if chase.state == "locked":
            break
    assert chase.locked_at is not None and chase.first_at is not None
    assert chase.locked_at - chase.first_at <= 15 / (4 * fps) + 1e-9  # 15 quarter frames
    assert chase.time(chase.locked_at) == pytest.approx(chase.locked_at, abs=1e-9)


def test_a_jittery_stream_is_chased_within_half_a_millisecond() -> None:
    sender = Sender(1)
    chase = Chase()
    worst = 0.0
    for at, m in stream(sender, 60.0, jitter=0.002):
        chase.feed(m, at)
        if chase.state == "locked" and at > 1.0:
            # the true show time is the arrival less the mean lateness (1 ms)
            worst = max(worst, abs(chase.time(at) - (at - 0.001)))
    assert chase.state == "locked" and chase.jumps == 0
    assert worst < 0.0005, worst  # the jitter itself is 2 ms wide


def test_a_sender_that_jumps_is_followed_at_once() -> None:
    chase = Chase(max_drift=0.1)
    for at, m in stream(Sender(1), 2.0):
        chase.feed(m, at)
    later = Sender(1)
    for at, m in later_stream(later, 30.0, 2.0):
        chase.feed(m, at)
    assert chase.jumps == 1
    assert chase.time(4.0) == pytest.approx(32.0, abs=0.01)


def later_stream(sender: Sender, show_from: float, wall_from: float):
    """A sender's stream of show time from ``show_from`` on, arriving from ``wall_from``."""
    for due, data in [*sender.messages(show_from), *sender.messages(show_from + 2.0)]:
        yield wall_from + due - show_from, wire(data)


def test_silence_freewheels_then_stops_and_quarter_frames_lock_again() -> None:
    chase = Chase(freewheel=0.5)
    for at, m in stream(Sender(1), 2.0):
        chase.feed(m, at)
    last = chase._heard
    assert chase.time(last + 0.2) == pytest.approx(last + 0.2, abs=0.002)
    assert chase.state == "freewheel"
    held = chase.time(last + 2.0)  # where the timecode was last heard, not freewheeled to
    assert chase.state == "stopped" and held == pytest.approx(last, abs=0.002)
    assert chase.time(last + 5.0) == held  # held while stopped
    for at, m in later_stream(Sender(1), 10.0, 20.0):
        chase.feed(m, at)
    assert chase.state == "locked" and chase.locks == 2
    assert chase.time(21.0) == pytest.approx(11.0, abs=0.01)


def test_a_stopped_sender_resuming_where_it_stopped_is_not_stepped_back() -> None:
    chase = Chase(freewheel=0.5)
    sender = Sender(1)
    for due, data in [*sender.messages(0.0), *sender.messages(2.0)]:
        chase.feed(wire(data), due)
    stopped = chase.time(5.0)
    assert chase.state == "stopped" and stopped == pytest.approx(2.0, abs=0.01)
    again = Sender(1)  # the same position, ten seconds later by the wall
    for due, data in [*again.messages(2.0), *again.messages(3.0)]:
        chase.feed(wire(data), due + 10.0)
        t = chase.time(due + 10.0)
        assert t is not None and t >= stopped - 0.01  # never back past where it stopped
    assert chase.state == "locked" and chase.time(13.0) == pytest.approx(3.0, abs=0.01)


def test_running_backwards_stops_and_other_messages_are_ignored() -> None:
    chase = Chase()
    for at, m in stream(Sender(1), 1.0):
        chase.feed(m, at)
    assert chase.state == "locked"
    chase.feed(mido.Message("note_on", note=60), 1.0)
    chase.feed(mido.Message("sysex", data=[1, 2, 3]), 1.0)
    chase.feed(mido.Message("clock"), 1.0)
    assert chase.ignored == 3 and chase.state == "locked"
    piece = chase._last_piece
    assert piece is not None
    chase.feed(mido.Message("quarter_frame", frame_type=(piece - 1) % 8, frame_value=0), 1.01)
    assert chase.state == "stopped"


def test_nonsense_positions_are_never_read() -> None:
    chase = Chase()
    for k, nibble in enumerate([0xF, 0x1, 0xF, 0x3, 0xF, 0x3, 0xF, 0x7]):  # 31:63:63:31
        chase.feed(mido.Message("quarter_frame", frame_type=k, frame_value=nibble), k * 0.01)
    assert chase.state == "waiting" and chase.position is None and chase.ignored == 1
    chase.feed(mido.Message("sysex", data=[0x7F, 0x7F, 1, 1, 0x7F, 99, 99, 99]), 1.0)
    assert chase.state == "waiting" and chase.ignored == 2
    # a field past its range is not masked into one (seconds 70 is not 6; an outsider's find)
    chase.feed(mido.Message("sysex", data=[0x7F, 0x7F, 1, 1, 0x21, 0, 70, 0]), 1.1)
    assert chase.state == "waiting" and chase.ignored == 3
    for k, nibble in enumerate([0x8, 0x2, 0, 0, 0, 0, 1, 2]):  # frames 40 at 25 fps: 0x28
        chase.feed(mido.Message("quarter_frame", frame_type=k, frame_value=nibble), 1.2 + k / 100)
    assert chase.state == "waiting" and chase.ignored == 4


def test_a_lost_quarter_frame_spoils_only_its_own_position() -> None:
    chase = Chase()
    messages = list(stream(Sender(1), 1.0))
    del messages[3]  # piece 3 of the first position
    for at, m in messages[:16]:
        chase.feed(m, at)
    assert chase.locks == 1 and chase.locked_at == pytest.approx(messages[14][0])


def test_the_sender_begins_at_a_whole_position_and_locates_with_a_full_frame() -> None:
    sender = Sender(3, start=0.0)
    assert sender.locate(10.0) == full_frame(Position(0, 0, 10, 0, 3))
    first = [*sender.messages(10.0), *sender.messages(10.1)]
    assert len(first) == 13 and [d >> 4 for _, d in first[:9]] == [0, 1, 2, 3, 4, 5, 6, 7, 0]
    assert all(b - a == pytest.approx(1 / 120) for (a, _), (b, _) in itertools.pairwise(first))
    with pytest.raises(ValueError, match="rate bits"):
        Sender(4)
