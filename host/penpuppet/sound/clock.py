"""The show's clock while its audio plays: the audio device's own playback position.

The device pulls the program a period at a time (``callback``, called from its thread); the
show time is where the frames handed to it so far have brought the program. Between two pulls
it moves on at the program's rate, but at most ``AHEAD`` periods past the last frame handed
over (a pull may come that late: miniaudio's null device's do, and a device holds three
periods, so it is still playing what it holds): a device that runs slow or fast, or stops,
carries the show with it instead of leaving it behind (no second clock to drift from the
first).

When a pull happened is filtered: a pull can come late (its thread woken late; miniaudio's
null device wakes later and later, up to a period, then pulls two at once) but never early, so
the device's own pace is the earliest of its recent pulls, each taken back to the moment the
device would have started from at its rate (over the last second: a sound card's crystal, a
few hundred parts per million off the host's clock, moves that by a fraction of a millisecond).
So a late wake-up does not make the show late with it.

Seek, loop and speed act on what the next pull hands over. Speed resamples the program (as a
tape played faster: the pitch goes up with the speed, it is not kept). Paused, the device is
fed silence and the time stands; scrubbing (seeking while paused) plays a short snippet from
each place the playhead is dragged to.
"""

from __future__ import annotations

import threading
import time
from collections import deque
from collections.abc import Callable, Generator

import numpy as np

from penpuppet.sound.mix import CHANNELS, Program

WINDOW = 1.0  # seconds of pulls whose earliest sets the device's pace
AHEAD = 2  # periods the time may run past the last frame handed over, while a pull is late
SNIPPET = 0.08  # seconds of sound a scrub plays


class AudioClock:
    """``program`` played from ``start`` at ``speed`` (show seconds a second), in the range
    ``loop`` over and over when given; ``clock`` is the wall clock the pulls are stamped with
    (a test's or a simulation's, else the monotonic one)."""

    def __init__(
        self,
        program: Program,
        *,
        start: float = 0.0,
        speed: float = 1.0,
        loop: tuple[float, float] | None = None,
        clock: Callable[[], float] = time.monotonic,
    ) -> None:
        if not speed > 0:
            raise ValueError("playback speed must be positive")
        if loop is not None and not 0 <= loop[0] < loop[1]:
            raise ValueError(f"a loop runs from an earlier time to a later one, got {loop}")
        self.program = program
        self.rate = program.rate
        self.clock = clock
        self._lock = threading.Lock()
        self._speed = float(speed)
        self._loop = loop
        self._next = self._wrap(max(0.0, start))  # the show time of the next frame handed over
        # the last pull: its wall time, the frames taken before it, the show time of its first
        # frame, its frames, the speed it was handed at
        self._anchor: tuple[float, int, float, int, float] | None = None
        self._reached = 0.0  # the furthest frame the device was read to be at: never back
        self._scrub_at, self._scrub_left = 0.0, 0  # a scrub's snippet: from where, frames left
        self._playing = True
        self.consumed = 0  # frames the device has taken, silence included
        self.pulls = 0
        # recent pulls as (when, when less the frames taken before it at the rate): the
        # earliest of the second values first, each later pull's larger (a monotonic queue)
        self._starts: deque[tuple[float, float]] = deque()

    # -- the device's side (its thread) ----------------------------------------------------------

    def callback(self, frames: int) -> np.ndarray:
        """The next ``frames`` frames of the program, as the device pulls them (stereo
        float32); the show time moves with them."""
        now = self.clock()
        with self._lock:
            when = self._paced(now)
            taken = self.consumed
            self.consumed += frames
            self.pulls += 1
            if not self._playing:
                self._anchor = (when, taken, self._next, frames, 0.0)
                return self._snippet(frames)
            step = self._speed / self.rate
            times = self._wrap_all(self._next + np.arange(frames) * step)
            self._anchor = (when, taken, self._next, frames, self._speed)
            self._next = self._wrap(self._next + frames * step)
        return self.program.render(times)

    def _snippet(self, frames: int) -> np.ndarray:
        """Paused: silence, or what is left of a scrub's snippet (at speed 1, from where it
        was scrubbed to), then silence."""
        out = np.zeros((frames, CHANNELS), dtype=np.float32)
        n = min(frames, self._scrub_left)
        if n > 0:
            at = self._scrub_at + np.arange(n) / self.rate
            out[:n] = self.program.render(self._wrap_all(at))
            self._scrub_at += n / self.rate
            self._scrub_left -= n
        return out

    def _paced(self, now: float) -> float:
        """When this pull was due, by the device's pace (see the module's note)."""
        start = now - self.consumed / self.rate
        while self._starts and self._starts[-1][1] >= start:
            self._starts.pop()
        self._starts.append((now, start))
        while self._starts[0][0] < now - WINDOW:
            self._starts.popleft()
        return self._starts[0][1] + self.consumed / self.rate

    def feed(self) -> Generator[np.ndarray, int, None]:
        """The generator miniaudio's playback device is started with: sent a frame count, it
        yields that many frames."""
        frames = yield np.zeros((0, CHANNELS), dtype=np.float32)
        while True:
            frames = yield self.callback(frames)

    # -- the show's side ---------------------------------------------------------------------------

    def position(self) -> float:
        """The show time now: the last pull's first frame, moved on by the time since it at
        the playing speed, at most ``AHEAD`` periods past the end of what it handed over."""
        now = self.clock()
        with self._lock:
            if self._anchor is None or not self._playing:
                return self._next
            return self._at(now)

    def _at(self, now: float) -> float:
        """Where the device is (in frames taken, never back: a pull that came late, and so
        bent the line of pulls, does not step the time back), as a show time."""
        assert self._anchor is not None
        wall, taken, first, frames, speed = self._anchor
        at = taken + min(max(now - wall, 0.0) * self.rate, (1 + AHEAD) * frames)
        self._reached = at = max(at, self._reached)
        return self._wrap(first + (at - taken) * speed / self.rate)

    @property
    def speed(self) -> float:
        return self._speed

    @property
    def loop(self) -> tuple[float, float] | None:
        return self._loop

    @property
    def playing(self) -> bool:
        return self._playing

    def seek(self, t: float) -> None:
        """The next pull starts at ``t`` (the device plays out what it holds, a period or two);
        until it comes the time reads ``t``."""
        with self._lock:
            self._next = self._wrap(max(0.0, t))
            self._anchor = None

    def set_speed(self, speed: float) -> None:
        """From the next pull on (what the device holds plays out at the speed it was handed)."""
        if not speed > 0:
            raise ValueError("playback speed must be positive")
        with self._lock:
            self._speed = float(speed)

    def set_loop(self, loop: tuple[float, float] | None) -> None:
        """The range played over and over from the next pull on (None: none)."""
        if loop is not None and not 0 <= loop[0] < loop[1]:
            raise ValueError(f"a loop runs from an earlier time to a later one, got {loop}")
        with self._lock:
            self._loop = loop

    def pause(self) -> None:
        with self._lock:
            self._settle()
            self._playing = False

    def play(self) -> None:
        with self._lock:
            self._playing = True
            self._scrub_left = 0

    def scrub(self, t: float, seconds: float = SNIPPET) -> None:
        """Paused, the playhead dragged to ``t``: the time reads ``t`` and the device plays
        ``seconds`` of the sound from there (a snippet, as a tape rocked under the head), then
        silence until the next scrub or play."""
        with self._lock:
            self._settle()
            self._playing = False
            self._next = self._wrap(max(0.0, t))
            self._anchor = None
            self._scrub_at = self._next
            self._scrub_left = max(0, round(seconds * self.rate))

    def _settle(self) -> None:
        """Make the time read now the start of the next pull (a pause takes effect from here,
        and the time does not jump; what the device held is played again on resuming)."""
        if self._anchor is not None and self._playing:
            self._next = self._at(self.clock())
            self._anchor = None

    def _wrap(self, t: float) -> float:
        if self._loop is not None:
            a, b = self._loop
            if t >= b:
                return a + (t - a) % (b - a)
        return t

    def _wrap_all(self, times: np.ndarray) -> np.ndarray:
        if self._loop is not None:
            a, b = self._loop
            past = times >= b
            times[past] = a + (times[past] - a) % (b - a)
        return times
