"""The transport: play, pause, seek, scrub, loop and speed against any clock."""

from __future__ import annotations

import pytest

from penpuppet.perform.transport import Transport


def test_play_pause_seek() -> None:
    tr = Transport(10.0)
    assert tr.position(5.0) == 0.0
    tr.play(100.0)
    assert tr.position(102.5) == pytest.approx(2.5)
    tr.pause(103.0)
    assert tr.position(200.0) == pytest.approx(3.0)
    tr.seek(7.0, 200.0)  # a scrub while paused
    assert tr.position(300.0) == 7.0
    tr.play(300.0)
    assert tr.position(310.0) == 10.0 and tr.finished(310.0)
    tr.seek(-4, 310.0)
    assert tr.position(310.0) == 0.0


def test_speed_and_loop() -> None:
    tr = Transport(10.0, speed=2.0, loop=(2.0, 4.0))
    tr.play(0.0)
    assert tr.position(0.5) == pytest.approx(1.0)
    assert tr.position(2.5) == pytest.approx(3.0)  # 5 s of timeline: wrapped once
    assert 2.0 <= tr.position(1234.567) < 4.0
    assert not tr.finished(1e6)
    with pytest.raises(ValueError):
        Transport(1.0, speed=0)
    with pytest.raises(ValueError):
        Transport(1.0, loop=(3.0, 2.0))
