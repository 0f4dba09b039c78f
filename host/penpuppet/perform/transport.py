"""The timeline's transport: play, pause, seek and scrub, a loop range and a speed.

A pure model of where the playhead is at a given wall-clock instant, so the GUI, ``play`` and the
tests share one behaviour and can drive it with any clock. What is shown at the playhead comes
from ``Composer.pose_at``, itself a pure function of time: evaluation is deterministic.
"""

from __future__ import annotations

from dataclasses import dataclass


@dataclass
class Transport:
    duration: float
    speed: float = 1.0
    loop: tuple[float, float] | None = None
    _position: float = 0.0
    _playing: bool = False
    _since: float = 0.0  # wall clock at the last play or seek while playing

    def __post_init__(self) -> None:
        if not self.speed > 0:
            raise ValueError("playback speed must be positive")
        if self.loop is not None:
            a, b = self.loop
            if not 0 <= a < b:
                raise ValueError(f"a loop runs from an earlier time to a later one, got {a}..{b}")

    @property
    def playing(self) -> bool:
        return self._playing

    def play(self, now: float) -> None:
        if not self._playing:
            self._playing, self._since = True, now

    def pause(self, now: float) -> None:
        if self._playing:
            self._position = self.position(now)
            self._playing = False

    def seek(self, t: float, now: float) -> None:
        """Move the playhead (scrubbing is seeking while paused); clamped to the timeline."""
        self._position = min(max(t, 0.0), self.end)
        self._since = now

    @property
    def end(self) -> float:
        return self.loop[1] if self.loop else self.duration

    def position(self, now: float) -> float:
        if not self._playing:
            return self._position
        t = self._position + (now - self._since) * self.speed
        if self.loop is not None:
            a, b = self.loop
            if t >= b:  # past the loop's end: wrap into it, however it started
                t = a + (t - a) % (b - a)
            return t
        return min(t, self.duration)

    def finished(self, now: float) -> bool:
        return self.loop is None and self._playing and self.position(now) >= self.duration
