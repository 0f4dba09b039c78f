"""The MIDI byte-stream parser (``control/wire.py``) against the rules of MIDI 1.0, on bytes
built by hand: real-time bytes inside other messages, running status, SysEx cut short,
stray data, and only the kinds asked for made into messages."""

from __future__ import annotations

import random

import mido
from hypothesis import given
from hypothesis import strategies as st

from penpuppet.control.wire import WireParser


def parse(data: bytes, kinds=None) -> list[str]:
    return [str(m) for m in WireParser(kinds).feed(data)]


def test_real_time_bytes_inside_a_message_leave_it_whole() -> None:
    # a quarter frame with a clock between its bytes; a note with active sensing in it
    got = parse(bytes([0xF1, 0xF8, 0x73, 0x90, 0x3C, 0xFE, 0x40]))
    assert got == [
        "clock time=0",
        "quarter_frame frame_type=7 frame_value=3 time=0",
        "active_sensing time=0",
        "note_on channel=0 note=60 velocity=64 time=0",
    ]


def test_running_status_repeats_a_channel_status_until_another_status() -> None:
    got = WireParser().feed(bytes([0x91, 60, 100, 62, 100, 64, 0, 0xF1, 0x10, 65, 1]))
    messages = list(got)
    assert [m.type for m in messages] == ["note_on", "note_on", "note_on", "quarter_frame"]
    assert [m.note for m in messages[:3]] == [60, 62, 64]
    assert all(m.channel == 1 for m in messages[:3])


def test_sysex_whole_cut_short_or_with_real_time_inside() -> None:
    p = WireParser()
    full = [0xF0, 0x7F, 0x7F, 0x01, 0xF8, 0x01, 0x21, 0, 0, 0, 0xF7]
    messages = list(p.feed(bytes(full)))
    assert [m.type for m in messages] == ["clock", "sysex"]
    assert list(messages[1].data) == [0x7F, 0x7F, 0x01, 0x01, 0x21, 0, 0, 0]
    cut = list(p.feed(bytes([0xF0, 0x7F, 0x7F, 0xF1, 0x22])))  # a status byte ends it
    assert [m.type for m in cut] == ["quarter_frame"] and p.dropped == 3


def test_only_the_kinds_asked_for_are_built_and_the_rest_counted() -> None:
    p = WireParser(kinds=("quarter_frame",))
    flood = bytes([0x90, 60, 100] * 1000 + [0xF8] * 1000 + [0xF1, 0x00])
    got = list(p.feed(flood))
    assert [m.type for m in got] == ["quarter_frame"] and p.skipped == 2000


@given(st.binary(max_size=400), st.integers(1, 16))
def test_any_bytes_split_anywhere_parse_the_same_and_never_fail(data: bytes, cut: int) -> None:
    whole = parse(data)
    p = WireParser()
    pieces = [str(m) for k in range(0, len(data), cut) for m in p.feed(data[k : k + cut])]
    assert pieces == whole


def test_what_mido_serialises_comes_back() -> None:
    rng = random.Random(3)
    messages = [
        mido.Message("note_on", channel=rng.randrange(16), note=rng.randrange(128))
        for _ in range(20)
    ] + [mido.Message("control_change", control=7, value=99), mido.Message("pitchwheel")]
    messages += [mido.Message("sysex", data=[1, 2, 3]), mido.Message("songpos", pos=300)]
    data = b"".join(bytes(m.bytes()) for m in messages)
    assert parse(data) == [str(m) for m in messages]
