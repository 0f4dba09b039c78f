"""MIDI timecode on ports, for ``play`` and ``serve``: a chase fed from an input
(``ChaseInput``, what ``stage/showclock.py``'s ``ChasedTime`` reads), and timecode sent for a
playing show's time (``MtcOut``), so that other tools follow penpuppet. ``mtc.py`` does the
arithmetic; ``midi.py`` opens the ports.
"""

from __future__ import annotations

import threading
import time
from collections.abc import Callable
from typing import Any, Protocol

import mido

from penpuppet.control.midi import Input, Output
from penpuppet.control.mtc import FPS, Chase, Sender


class TimecodeInput(Protocol):
    """A chased timecode as play and serve take it: MIDI timecode's ``ChaseInput``, or LTC's
    ``ltc_in.LtcInput``."""

    freewheel: float
    kind: str  # MTC, LTC

    def read(self, now: float) -> tuple[str, float | None, str | None]: ...
    def describe(self, now: float) -> dict[str, Any]: ...
    def close(self) -> None: ...


class ChasedSource:
    """What every chased timecode shares: its ``Chase``, fed on its source's thread and read by
    the show's loop, one lock between them (``read``, ``describe``). ``kind`` names it."""

    kind = "MTC"

    def __init__(self, start: float, max_drift: float, freewheel: float) -> None:
        self.chase = Chase(start, max_drift, freewheel)
        self.freewheel = freewheel
        self._lock = threading.Lock()

    def read(self, now: float) -> tuple[str, float | None, str | None]:
        with self._lock:
            t = self.chase.time(now)
            p = self.chase.position
            return self.chase.state, t, None if p is None else str(p)

    def describe(self, now: float) -> dict[str, Any]:
        """For a status reply: the state, the last timecode, the show time it gives, the
        jumps followed and the messages ignored."""
        state, t, label = self.read(now)
        return {
            "state": state,
            "timecode": label,
            "time": None if t is None else round(t, 4),
            "jumps": self.chase.jumps,
            "ignored": self.chase.ignored + self._skipped(),
        }

    def _skipped(self) -> int:
        return 0  # what the source passed over before the chase saw it


class ChaseInput(ChasedSource):
    """A MIDI input's timecode chased (``mtc.Chase``: ``start`` the timecode at the show's
    zero, in seconds; ``max_drift`` and ``freewheel`` in seconds)."""

    def __init__(
        self,
        spec: str,
        start: float = 0.0,
        max_drift: float = 0.1,
        freewheel: float = 0.5,
        say: Callable[[str], None] | None = None,
    ) -> None:
        super().__init__(start, max_drift, freewheel)
        self.port = Input(spec, self._take, say=say, kinds=("quarter_frame", "sysex"))

    def _take(self, message: Any, at: float) -> None:
        with self._lock:
            self.chase.feed(message, at)

    def _skipped(self) -> int:
        return self.port.skipped

    def close(self) -> None:
        self.port.close()


class MtcOut:
    """MIDI timecode for the show's time, told it each frame (``frame``): quarter frames at
    their own times, between the frames too (``pump``, from a thread of its own after
    ``start``; a test calls it itself), a full frame where the show starts and wherever its
    time jumps (a seek, a loop), none while it stands (paused, held, ended: a receiver
    freewheels and stops). ``start`` is the timecode at the show's zero, ``rate`` the rate
    bits (``mtc.RATE_CODES``), ``speed`` the show seconds a second while it runs. A ``tcp:``
    port's new clients are told first where the timecode is."""

    def __init__(
        self,
        spec: str,
        rate: int = 1,
        start: float = 0.0,
        speed: float = 1.0,
        port: Any = None,
        clock: Callable[[], float] = time.monotonic,
    ) -> None:
        self.sender = Sender(rate, start)
        self.spec, self.speed, self.clock = spec, speed, clock
        self.fps = FPS[rate]
        self.sent = 0  # quarter frames
        self.located = 0  # full frames
        self._lock = threading.RLock()  # (a tcp: port greets a new client from inside send)
        self._anchor: tuple[float, float] | None = None  # (show time, when) of the last frame
        self._moving = False
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None
        self.port = port if port is not None else Output(spec, greeting=self._where)

    def _where(self) -> list[Any]:
        with self._lock:
            t = self._anchor[0] if self._anchor else 0.0
        return [mido.Message("sysex", data=self.sender.position_now(t))]

    def frame(self, t: float, now: float) -> None:
        """The show was at ``t`` at ``now``."""
        with self._lock:
            if self._anchor is None:
                self._locate(t)
            else:
                was, at = self._anchor
                expected = was + (now - at) * self.speed if self._moving else was
                if abs(t - expected) > 1.5 / self.fps:
                    self._locate(t)  # a seek, a loop: running again from the next frame on
                else:
                    self._moving = t != was
            self._anchor = (t, now)
        self.pump(now)

    def _locate(self, t: float) -> None:
        self.port.send(mido.Message("sysex", data=self.sender.locate(t)))
        self.located += 1
        self._moving = False

    def pump(self, now: float) -> None:
        """The quarter frames due by ``now`` (the show's time run on from the last frame, at
        most two frames past it: a frame late does not run the timecode away)."""
        with self._lock:
            if self._anchor is None or not self._moving:
                return
            t, at = self._anchor
            ahead = min(max(now - at, 0.0), 2.0 / self.fps) * self.speed
            for _, data in self.sender.messages(t + ahead):
                self.port.send(mido.Message.from_bytes([0xF1, data]))
                self.sent += 1

    def start(self) -> MtcOut:
        """Quarter frames from a thread of its own, each at its time."""
        period = 1.0 / (4 * self.fps * self.speed)

        def run() -> None:
            while not self._stop.wait(period / 2):
                self.pump(self.clock())

        self._thread = threading.Thread(target=run, name="mtc-out", daemon=True)
        self._thread.start()
        return self

    def close(self) -> None:
        self._stop.set()
        if self._thread is not None:
            self._thread.join(timeout=2.0)
        self.port.close()
