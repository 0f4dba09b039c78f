"""Where a playing show's time comes from, frame by frame: its transport (a clock of its own),
the audio device's playback position (``sound.clock``), or a timecode it chases (MIDI timecode:
``control/timecode.py`` reads the port; this module needs only what it reads).

Chasing, the timecode is the master: before it locks there is no time (nothing is sent, the
outputs stay where they are); locked, the show follows it, a jump in it is a seek (the safety
layer limits the slew, as always); when it stops (past its freewheel, or run backwards) the time
is held where it was last heard. The show's audio, if any, follows: silent until the lock, then
played from the chased time, moved to it again when it is more than ``RESYNC`` away (a sound
card's crystal is a few parts in ten thousand off the sender's clock: a resync every few
minutes), paused while the timecode is not running.
"""

from __future__ import annotations

from typing import Protocol

from penpuppet.perform.transport import Transport
from penpuppet.sound.clock import AudioClock

RESYNC = 0.04  # seconds between the sound and the timecode before the sound is moved (a frame)
RUNNING = ("locked", "freewheel")


class ShowClock(Protocol):
    """The show time of each frame the play loop makes."""

    def time(self, now: float) -> float | None:
        """The show time of a frame made at ``now``; None while there is none yet (nothing is
        sent)."""
        ...

    def finished(self, now: float, t: float) -> bool:
        """Whether the frame made for ``t`` at ``now`` was the last."""
        ...

    def words(self) -> str:
        """What the status line says of the clock ('' for nothing)."""
        ...

    def news(self) -> list[str]:
        """Lines to say once, each when it happened (a lock, a timecode lost)."""
        ...


class TransportTime:
    """The transport's own clock (a show without audio)."""

    def __init__(self, transport: Transport) -> None:
        self.transport = transport

    def time(self, now: float) -> float:
        return self.transport.position(now)

    def finished(self, now: float, t: float) -> bool:
        return self.transport.finished(now)

    def words(self) -> str:
        return ""

    def news(self) -> list[str]:
        return []


class AudioTime:
    """The audio device's playback position, held at ``end`` as the transport's is (looped,
    it wraps)."""

    def __init__(self, audio: AudioClock, end: float) -> None:
        self.audio, self.end = audio, end

    def time(self, now: float) -> float:
        t = self.audio.position()
        return t if self.audio.loop is not None else min(t, self.end)

    def finished(self, now: float, t: float) -> bool:
        # ended by the time this frame was made for (read again, the clock may have passed the
        # end since: the end's own pose would never be sent)
        return self.audio.loop is None and t >= self.end

    def words(self) -> str:
        return ""

    def news(self) -> list[str]:
        return []


class Timecode(Protocol):
    """A chased timecode (``control.timecode.ChaseInput``)."""

    freewheel: float  # seconds it runs on without timecode before it holds
    kind: str  # what the status line calls it: MTC, LTC

    def read(self, now: float) -> tuple[str, float | None, str | None]:
        """(state, show time, the last timecode read as ``HH:MM:SS:FF``) at ``now``: the
        state is ``waiting``, ``locked``, ``freewheel``, ``stopped`` or ``located``."""
        ...


class ChasedTime:
    """A timecode's time, within the show (0 to ``end``), with the show's audio following it
    (see the module's docstring)."""

    def __init__(self, timecode: Timecode, end: float, audio: AudioClock | None = None) -> None:
        self.timecode, self.end, self.audio = timecode, end, audio
        self.state = "waiting"
        self.label: str | None = None
        self.resyncs = 0  # times the sound was moved to the timecode
        self._news: list[str] = []
        self._t: float | None = None
        if audio is not None:
            audio.pause()  # silent until the timecode runs

    def time(self, now: float) -> float | None:
        state, t, self.label = self.timecode.read(now)
        if t is not None:
            t = min(max(t, 0.0), self.end)
        self._tell(state, t)
        self.state, self._t = state, t
        if self.audio is not None and t is not None:
            self._follow(state, t)
        return t

    def _tell(self, state: str, t: float | None) -> None:
        was, at = self.state, self.label or "?"
        if state == "locked" and was not in RUNNING:
            self._news.append(f"timecode locked at {at}: the show at {t:.2f} s")
        elif state == "stopped" and was in RUNNING and self._t is not None:
            self._news.append(
                f"timecode lost after {at} (freewheeled {self.timecode.freewheel:g} s, or it "
                f"ran backwards): holding at {t:.2f} s until it runs again"
            )
        elif state == "located" and was != "located":
            self._news.append(f"timecode located at {at}: holding at {t:.2f} s")

    def _follow(self, state: str, t: float) -> None:
        audio = self.audio
        assert audio is not None
        if state not in RUNNING:
            if audio.playing:
                audio.pause()
            return
        if not audio.playing:
            audio.seek(t)
            audio.play()
        elif abs(audio.position() - t) > RESYNC:
            audio.seek(t)
            self.resyncs += 1

    def finished(self, now: float, t: float) -> bool:
        return False  # the timecode may run again, or back: until Ctrl-C

    def words(self) -> str:
        if self.state == "waiting":
            return "waiting for timecode"
        shown = {"stopped": "stopped, holding", "located": "located, holding"}
        return f"{self.timecode.kind} {self.label or ''} {shown.get(self.state, self.state)}"

    def news(self) -> list[str]:
        news, self._news = self._news, []
        return news
