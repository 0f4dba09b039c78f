"""The show's sound in the app (no Qt here): its tracks mixed and played on a playback device,
and a transport whose playhead, while it plays, is that device's playback position, as
``play``'s is (``sound.clock``): the canvas, the puppet and a take being recorded follow the
sound the performer hears, not a second clock that drifts from it.

Paused, the device is fed silence and the playhead stands where it was put; a scrub (the slider
dragged while paused) plays a short snippet from each place it reaches. The program is made
again when the tracks change (added, removed, muted, moved), and a show without sound, or
whose sound cannot be played (a file missing, no device), keeps the transport's own clock and
says why once (``problem``)."""

from __future__ import annotations

import time
from collections.abc import Callable

from penpuppet.perform.transport import Transport
from penpuppet.show.audio import program
from penpuppet.show.model import AudioTrack, Show
from penpuppet.sound.clock import AudioClock
from penpuppet.sound.device import AudioDevice, AudioDeviceError
from penpuppet.sound.read import AudioError

Clock = Callable[[], float]


class AudioTransport(Transport):
    """A transport that plays ``audio`` (an ``AudioClock`` a device pulls) with it: play,
    pause, seek, speed and loop act on the sound too, and while playing its position is the
    audio clock's (``wall`` is the clock ``now`` is read on: a time asked for a moment ago, a
    pen sample's stamp, is the audio's then)."""

    def __init__(
        self,
        duration: float,
        speed: float,
        loop: tuple[float, float] | None,
        audio: AudioClock,
        wall: Clock,
    ) -> None:
        super().__init__(duration, speed, loop)
        self.audio, self.wall = audio, wall
        audio.set_speed(speed)
        audio.set_loop(loop)

    def play(self, now: float) -> None:
        if not self._playing:
            super().play(now)
            self.audio.seek(self._position)
            self.audio.play()

    def pause(self, now: float) -> None:
        if self._playing:
            self._position = self.position(now)
            self._playing = False
            self.audio.pause()
            self.audio.seek(self._position)

    def seek(self, t: float, now: float) -> None:
        super().seek(t, now)
        self.audio.seek(self._position)

    def snippet(self) -> None:
        """Paused: a short snippet of the sound from the playhead (a scrub)."""
        if not self._playing:
            self.audio.scrub(self._position)

    def position(self, now: float) -> float:
        if not self._playing:
            return self._position
        t = max(0.0, self.audio.position() - max(0.0, self.wall() - now) * self.speed)
        return t if self.loop is not None else min(t, self.duration)  # (the audio wraps)


class ShowSound:
    """The app's sound: ``device(spec, rate)`` opens where it plays (``AudioDevice``; the
    ``--audio-device`` of ``penpuppet gui``), kept open while the tracks stay the same."""

    def __init__(
        self,
        spec: str = "default",
        wall: Clock | None = None,
        device: Callable[[str, int], AudioDevice] = AudioDevice,
    ) -> None:
        self.spec = spec
        self.wall = wall or time.monotonic
        self.open_device = device
        self.problem: str | None = None  # why the show plays without sound, until said
        self._tracks: tuple[tuple[AudioTrack, ...], str | None] | None = None
        self.clock: AudioClock | None = None
        self.device: AudioDevice | None = None

    def transport(
        self,
        show: Show | None,
        duration: float,
        speed: float = 1.0,
        loop: tuple[float, float] | None = None,
    ) -> Transport:
        """A transport for the document: one that plays the show's sound and follows it, or
        (no sound to play) a plain one."""
        tracks = (show.audio, show.folder) if show is not None else ((), None)
        if tracks != self._tracks:
            self._tracks = tracks
            self._open(show)
        if self.clock is None:
            return Transport(duration, speed, loop)
        return AudioTransport(duration, speed, loop, self.clock, self.wall)

    def _open(self, show: Show | None) -> None:
        self.close()
        if show is None or not show.audio:
            return
        try:
            mix = program(show)
        except AudioError as e:
            self.problem = f"the show plays without its sound: {e}"
            return
        if mix is None:  # every track muted
            return
        clock = AudioClock(mix, clock=self.wall)
        clock.pause()  # silence until the transport plays
        try:
            device = self.open_device(self.spec, mix.rate)
        except AudioDeviceError as e:
            self.problem = f"the show plays without its sound: {e}"
            return
        try:
            device.start(clock)
        except AudioDeviceError as e:
            device.close()
            self.problem = f"the show plays without its sound: {e}"
            return
        self.clock, self.device = clock, device

    def close(self) -> None:
        """Lets the device go (a window closing, the tracks changed)."""
        if self.device is not None:
            self.device.close()
        self.clock = self.device = None
