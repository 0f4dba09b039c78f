"""Two hosts on one timecode (issue 18): two ``penpuppet serve`` processes chasing one
``penpuppet timecode send`` over tcp: on loopback take one OSC cue and start it at the same show
time, within one output frame; their chased clocks, read between two of the first host's, agree
as closely. Show times are compared, never wall-clock speed (the harness is the bench's,
``bench/hosts.py``: ``hosts_aligned_ms``)."""

from __future__ import annotations

from penpuppet.bench.hosts import FRAME_S, align_hosts


def test_two_serve_processes_chasing_one_timecode_start_a_cue_on_the_same_frame() -> None:
    a = align_hosts(2)
    assert a.states == ["locked", "locked"]
    first, second = a.starts
    assert first > 0 and second > 0  # after the show's zero: the timecode's time, not a clock
    assert abs(first - second) <= FRAME_S, a
    before, other, after = a.bracket  # the second's clock read between two of the first's
    assert before - FRAME_S <= other <= after + FRAME_S, a
