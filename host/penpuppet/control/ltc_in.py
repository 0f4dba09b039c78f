"""LTC chased from sound, for ``play --chase ltc:...`` and ``serve --chase ltc:...``: what
``stage/showclock.py`` reads of a timecode (``read``), as MIDI timecode's ``ChaseInput`` gives
it, from one of two sources:

- ``ltc:DEVICE``: a capture device (``default``, or a device by (part of) its name) through
  miniaudio, 48000 mono samples a second, a block each 10 ms;
- ``ltc:FILE`` (a path: it has a ``/`` or ends in ``.wav``, ``.flac`` or ``.ogg``): a recorded
  track played in real time as if it were captured, for rehearsing without a deck.

Each block goes to ``ltc.LtcChase`` with the time its last sample came in, on this machine's
monotonic clock (the show's loop's).
"""

from __future__ import annotations

import contextlib
import threading
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

from penpuppet.control.ltc import LtcChase, LtcError
from penpuppet.control.timecode import ChasedSource
from penpuppet.sound.device import quiet_stderr
from penpuppet.sound.voice import sound_module

SAMPLE_RATE = 48000
BLOCK_S = 0.01  # a capture period
FILE_SUFFIXES = (".wav", ".flac", ".ogg")


def is_file(source: str) -> bool:
    return "/" in source or source.lower().endswith(FILE_SUFFIXES)


class LtcInput(ChasedSource):
    """LTC from ``source`` (see the module) chased: ``start`` the timecode at the show's zero,
    ``max_drift`` and ``freewheel`` in seconds. LtcError, one line, for a source that cannot
    be opened (no libltc, no such device, a file that is not sound)."""

    kind = "LTC"

    def __init__(
        self,
        source: str,
        start: float = 0.0,
        max_drift: float = 0.1,
        freewheel: float = 0.5,
        say: Callable[[str], None] | None = None,
    ) -> None:
        super().__init__(start, max_drift, freewheel)
        self.source = source
        self.say = say or (lambda line: None)
        self._halt = threading.Event()
        self._device: Any = None
        self._thread: threading.Thread | None = None
        if is_file(source):
            samples, rate = _read(source)
            self.follow = LtcChase(self.chase, rate)
            self._thread = threading.Thread(
                target=self._play, args=(samples, rate), name="ltc-file", daemon=True
            )
            self._thread.start()
        else:
            self.follow = LtcChase(self.chase, SAMPLE_RATE)
            self._device = _capture(source, self._block)

    def _block(self, samples: np.ndarray, captured: float) -> None:
        with self._lock:
            self.follow.block(samples, captured)

    def _play(self, samples: np.ndarray, rate: int) -> None:
        """The file, a block at a time, each when its last sample has been 'heard'."""
        block = max(1, round(rate * BLOCK_S))
        start = time.monotonic()
        for k in range(0, samples.size, block):
            piece = samples[k : k + block]
            due = start + (k + piece.size) / rate
            if self._halt.wait(max(0.0, due - time.monotonic())):
                return
            self._block(piece, time.monotonic())
        self.say(f"ltc:{self.source}: the track ended")

    def close(self) -> None:
        self._halt.set()
        if self._thread is not None:
            self._thread.join(timeout=2.0)
        if self._device is not None:
            with contextlib.suppress(Exception):
                self._device.close()
        self.follow.close()


def _read(path: str) -> tuple[np.ndarray, int]:
    """A sound file's first channel as floats, and its rate; LtcError for one that is not."""
    soundfile = sound_module("soundfile")
    if not Path(path).exists():
        raise LtcError(f"ltc:{path}: no such file")
    if not Path(path).is_file():
        raise LtcError(f"ltc:{path}: not a file")
    try:
        data, rate = soundfile.read(path, dtype="float32", always_2d=True)
    except Exception as e:  # libsndfile's own, for a file it cannot read
        raise LtcError(f"ltc:{path}: not a sound file it can read ({e})") from None
    return np.ascontiguousarray(data[:, 0]), int(rate)


def _capture(name: str, block: Callable[[np.ndarray, float], None]) -> Any:
    """A started capture device (miniaudio) handing each block to ``block``."""
    ma = sound_module("miniaudio")
    device_id = None
    if name != "default":
        try:
            with quiet_stderr():
                found = ma.Devices().get_captures()
        except ma.MiniaudioError as e:
            raise LtcError(f"ltc:{name}: no capture devices to choose from ({e})") from None
        near = [d for d in found if d["name"] == name] or [
            d for d in found if name.lower() in str(d["name"]).lower()
        ]
        names = ", ".join(repr(str(d["name"])) for d in found) or "none"
        if len(near) != 1:
            which = "no such capture device" if not near else "names more than one device"
            raise LtcError(f"ltc:{name}: {which} (there are: {names})")
        device_id = near[0]["id"]
    try:
        with quiet_stderr():
            device = ma.CaptureDevice(
                input_format=ma.SampleFormat.FLOAT32,
                nchannels=1,
                sample_rate=SAMPLE_RATE,
                buffersize_msec=round(1000 * BLOCK_S),
                device_id=device_id,
            )
    except ma.MiniaudioError as e:
        raise LtcError(f"ltc:{name}: the capture device cannot be opened ({e})") from None

    def blocks() -> Any:
        while True:
            data = yield
            block(np.frombuffer(bytes(data), dtype="<f4"), time.monotonic())

    generator = blocks()
    next(generator)  # a started generator, as miniaudio takes it
    device.start(generator)
    return device
