"""Where a playing show's time comes from (``stage/showclock.py``): a chased timecode's time
within the show, what is said once, and the show's audio following the timecode (silent until
the lock, resynced past ``RESYNC``, paused while the timecode does not run), on a test's clock."""

from __future__ import annotations

import pytest

from conftest import ManualClock
from penpuppet.sound.clock import AudioClock
from penpuppet.sound.mix import Program
from penpuppet.stage.showclock import RESYNC, ChasedTime

RATE = 48_000


class Scripted:
    """A timecode that reads what the test last set."""

    freewheel = 0.5
    kind = "MTC"

    def __init__(self) -> None:
        self.reading: tuple[str, float | None, str | None] = ("waiting", None, None)

    def read(self, now: float) -> tuple[str, float | None, str | None]:
        return self.reading


def test_the_chased_time_is_held_inside_the_show_and_each_change_is_said_once() -> None:
    tc = Scripted()
    chased = ChasedTime(tc, end=4.0)
    assert chased.time(0.0) is None and chased.words() == "waiting for timecode"
    assert chased.news() == []
    tc.reading = ("locked", -2.0, "00:59:58:00")  # before the show's zero: its first pose
    assert chased.time(1.0) == 0.0
    assert chased.news() == ["timecode locked at 00:59:58:00: the show at 0.00 s"]
    tc.reading = ("freewheel", 9.0, "01:00:09:00")  # past its end: the last pose
    assert chased.time(2.0) == 4.0 and chased.news() == []
    assert chased.words() == "MTC 01:00:09:00 freewheel"
    tc.reading = ("stopped", 3.5, "01:00:03:12")
    assert chased.time(3.0) == 3.5 and not chased.finished(3.0, 3.5)
    assert chased.news() == [
        "timecode lost after 01:00:03:12 (freewheeled 0.5 s, or it ran backwards): holding "
        "at 3.50 s until it runs again"
    ]
    assert chased.words() == "MTC 01:00:03:12 stopped, holding"
    tc.reading = ("located", 1.0, "01:00:01:00")
    assert chased.time(4.0) == 1.0
    assert chased.news() == ["timecode located at 01:00:01:00: holding at 1.00 s"]


def test_the_audio_waits_for_the_lock_then_follows_the_timecode() -> None:
    clock = ManualClock(0.0)
    audio = AudioClock(Program([], rate=RATE), clock=clock)
    tc = Scripted()
    chased = ChasedTime(tc, end=60.0, audio=audio)
    assert not audio.playing  # silent before the lock
    assert chased.time(0.0) is None and not audio.playing
    tc.reading = ("locked", 2.0, "01:00:02:00")
    chased.time(0.0)
    assert audio.playing and audio.position() == 2.0  # played from the chased time
    period = 480
    for _ in range(10):  # the device pulls at its pace; the timecode runs at the same
        audio.callback(period)
        clock.sleep(period / RATE)
        tc.reading = ("locked", 2.0 + clock.now, "01:00:02:00")
        chased.time(clock.now)
    assert chased.resyncs == 0
    assert audio.position() == pytest.approx(2.0 + clock.now, abs=RESYNC)
    tc.reading = ("locked", 12.0, "01:00:12:00")  # the timecode jumped: the sound goes there
    chased.time(clock.now)
    assert chased.resyncs == 1 and audio.position() == 12.0
    tc.reading = ("stopped", 12.1, "01:00:12:02")
    chased.time(clock.now)
    assert not audio.playing  # paused while the timecode does not run
    tc.reading = ("locked", 20.0, "01:00:20:00")
    chased.time(clock.now)
    assert audio.playing and audio.position() == 20.0 and chased.resyncs == 1
