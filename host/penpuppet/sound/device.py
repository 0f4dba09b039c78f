"""Where a show's sound goes: a playback device through miniaudio, which pulls the program from
an ``AudioClock``. ``--audio-device`` names it: ``default`` (the system's), ``null`` (miniaudio's
null device: it takes the frames at the real rate and discards them, so a show plays to the
audio clock with no sound card, as tests and CI do) or a device by (part of) its name, as
``playback_devices`` lists them."""

from __future__ import annotations

import contextlib
import os
from collections.abc import Iterator
from typing import Any

from penpuppet.sound.clock import AudioClock
from penpuppet.sound.mix import CHANNELS

PERIOD_MS = 10  # a pull every 10 ms: the clock's steps between two reads of it are this short
NULL = "null"
DEFAULT = "default"


class AudioDeviceError(ValueError):
    """A playback device that cannot be opened or used, in one line."""


def _miniaudio() -> Any:
    try:
        import miniaudio  # the sound extra: cffi, loaded only when a show plays sound
    except ImportError:
        raise AudioDeviceError(
            "playing a show's audio needs penpuppet's sound extra (pip install 'penpuppet[sound]')"
        ) from None
    return miniaudio


def playback_devices() -> list[str]:
    """The names of the playback devices the system's audio offers (none where it has none)."""
    ma = _miniaudio()
    try:
        with quiet_stderr():
            return [str(d["name"]) for d in ma.Devices().get_playbacks()]
    except ma.MiniaudioError:
        return []


@contextlib.contextmanager
def quiet_stderr() -> Iterator[None]:
    """Standard error's file descriptor sent to /dev/null for a moment: the C libraries
    under miniaudio (ALSA, JACK) write their searches for a device there, and a command's
    error is one line of ours."""
    try:
        saved = os.dup(2)
    except OSError:
        yield
        return
    try:
        with open(os.devnull, "wb") as null:
            os.dup2(null.fileno(), 2)
        yield
    finally:
        os.dup2(saved, 2)
        os.close(saved)


class AudioDevice:
    """A playback device opened for a program's rate, stereo float32."""

    def __init__(self, spec: str, rate: int) -> None:
        ma = _miniaudio()
        self.spec = spec
        backends = [ma.Backend.NULL] if spec == NULL else None
        device_id = None
        if spec not in (NULL, DEFAULT):
            device_id = _device_id(ma, spec)
        try:
            with quiet_stderr():  # ALSA prints its search for a card on its own
                self._device = ma.PlaybackDevice(
                    output_format=ma.SampleFormat.FLOAT32,
                    nchannels=CHANNELS,
                    sample_rate=rate,
                    buffersize_msec=PERIOD_MS,
                    device_id=device_id,
                    backends=backends,
                    app_name="penpuppet",
                )
        except ma.MiniaudioError as e:
            if spec != DEFAULT:
                raise AudioDeviceError(f"--audio-device {spec}: cannot be opened ({e})") from None
            # no sound card (a server, CI): the show still plays, to the audio clock, silent
            self._device = ma.PlaybackDevice(
                output_format=ma.SampleFormat.FLOAT32,
                nchannels=CHANNELS,
                sample_rate=rate,
                buffersize_msec=PERIOD_MS,
                backends=[ma.Backend.NULL],
                app_name="penpuppet",
            )
        self.backend = str(self._device.backend)
        self._started = False

    @property
    def is_null(self) -> bool:
        """Whether the sound goes nowhere (the null device, or the system had no other)."""
        return self.backend.lower() == "null"

    def start(self, clock: AudioClock) -> None:
        feed = clock.feed()
        next(feed)
        ma = _miniaudio()
        try:
            self._device.start(feed)
        except ma.MiniaudioError as e:
            raise AudioDeviceError(f"--audio-device {self.spec}: cannot start ({e})") from None
        self._started = True

    def close(self) -> None:
        if self._started:
            self._device.stop()
            self._started = False
        self._device.close()

    def __enter__(self) -> AudioDevice:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


def _device_id(ma: Any, spec: str) -> Any:
    try:
        with quiet_stderr():
            found = ma.Devices().get_playbacks()
    except ma.MiniaudioError as e:
        raise AudioDeviceError(
            f"--audio-device {spec}: no audio devices to choose from ({e})"
        ) from None
    exact = [d for d in found if d["name"] == spec]
    near = exact or [d for d in found if spec.lower() in str(d["name"]).lower()]
    if len(near) == 1:
        return near[0]["id"]
    names = ", ".join(repr(str(d["name"])) for d in found) or "none"
    if not near:
        raise AudioDeviceError(
            f"--audio-device {spec}: no such playback device (there are: {names})"
        )
    raise AudioDeviceError(f"--audio-device {spec}: names more than one device ({names})")
