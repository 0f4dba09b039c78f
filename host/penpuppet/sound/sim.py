"""A playback device in simulated time, the twin of miniaudio's null device: it pulls the program
from an ``AudioClock`` as that device does (a few periods at the start to fill its buffer, then
a period each time one has played), at its own crystal's pace (``ppm`` off the host's clock, as
a sound card's is). Its thread sleeps a period at a time and wakes a little late (``late``:
the null device here wakes 0.3 to 0.7 ms late, see ``audio_null_pull_late_p99_ms``), then pulls
every period that has played meanwhile: so its pulls drift later and later, then catch up with
two at once, as the real one's do.

It is the host's clock too (call it), so minutes of playback run in a moment: the tests and the
``audio_drift_ms`` figure read the show clock against where the device really is."""

from __future__ import annotations

from collections.abc import Callable

from penpuppet.sound.clock import AudioClock

PERIOD = 480  # frames a pull at 48 kHz: miniaudio's null device with a 10 ms period
BUFFERED = 3  # periods the device holds (what miniaudio's null device pulls at the start)


class SimulatedDevice:
    def __init__(
        self,
        rate: int,
        *,
        period: int = PERIOD,
        buffered: int = BUFFERED,
        ppm: float = 0.0,
        late: Callable[[], float] = lambda: 0.0,
    ) -> None:
        self.rate, self.period, self.buffered = rate, period, buffered
        self.hz = rate * (1.0 + ppm * 1e-6)  # frames a second of the host's clock
        self.late = late
        self.now = 0.0
        self._audio: AudioClock | None = None
        self._started = 0.0
        self._pulled = 0  # pulls made
        self._wake = 0.0  # when its thread next wakes

    def __call__(self) -> float:
        return self.now

    def start(self, audio: AudioClock) -> None:
        """Fill the buffer now; the device plays from this moment."""
        self._audio, self._started = audio, self.now
        for _ in range(self.buffered):
            self._pull()
        self._wake = self.now + self.period / self.hz + max(0.0, self.late())

    def played(self) -> float:
        """Frames the device has played by now (its own pace, continuous)."""
        return (self.now - self._started) * self.hz

    def consumed(self) -> float:
        """Frames the device has taken from the clock by now, counted continuously at its pace:
        what it has played and what it holds (its buffer, less the period playing)."""
        return self.played() + (self.buffered - 1) * self.period

    def advance(self, to: float) -> None:
        """The host's clock moves on to ``to``; every pull due on the way happens at its time."""
        while self._audio is not None and self._wake <= to:
            self.now = self._wake
            while self._due() <= self.now:  # every period that has played meanwhile
                self._pull()
            self._wake = self.now + self.period / self.hz + max(0.0, self.late())
        self.now = to

    def _pull(self) -> None:
        assert self._audio is not None
        self._audio.callback(self.period)
        self._pulled += 1

    def _due(self) -> float:
        """When the next pull is due: pull k when the device has played k - buffered + 1
        periods."""
        frames = (self._pulled - self.buffered + 1) * self.period
        return self._started + frames / self.hz
