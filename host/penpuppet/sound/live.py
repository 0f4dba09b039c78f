"""The jaw live: sound captured a block at a time, cut into 10 ms frames, each frame's jaw angle
out as soon as the frame is whole, through the same ``JawFollower`` a file goes through.

A capture device hands over blocks of samples from its own thread, as a sound card's driver
does (a period of a few ms); ``FrameCutter`` keeps what does not yet fill a frame. Two devices
give blocks: ``Microphone`` (miniaudio's capture device, 16 kHz mono) and ``SimulatedCapture``,
which plays a recording into the same path in real time, block by block, for tests and the
bench without a sound card. Each frame carries the time its last sample was captured, so the
jaw's latency is measured from there to the command.
"""

from __future__ import annotations

import queue
import threading
import time
from collections.abc import Callable, Generator, Iterator
from dataclasses import dataclass
from typing import Any

import numpy as np

from penpuppet.sound.jaw import FRAME, JawFollower
from penpuppet.sound.voice import RATE, sound_module

BLOCK = 80  # samples a device period: 5 ms at 16 kHz, as a low-latency capture is set up


@dataclass(frozen=True)
class Frame:
    samples: np.ndarray  # FRAME int16
    captured: float  # time.perf_counter() when its last sample came in


class FrameCutter:
    """Blocks of any length in, whole frames out, in order."""

    def __init__(self) -> None:
        self._left = np.zeros(0, np.int16)

    def cut(self, block: np.ndarray, captured: float) -> list[Frame]:
        data = np.concatenate((self._left, np.asarray(block, dtype=np.int16)))
        whole = data.size // FRAME
        self._left = data[whole * FRAME :]
        return [Frame(data[k * FRAME : (k + 1) * FRAME], captured) for k in range(whole)]


class _Capture:
    """Frames from a device's thread, handed to whoever iterates ``frames()``."""

    def __init__(self) -> None:
        self._frames: queue.Queue[Frame | None] = queue.Queue()
        self._cutter = FrameCutter()

    def _block(self, block: np.ndarray) -> None:
        now = time.perf_counter()
        for frame in self._cutter.cut(block, now):
            self._frames.put(frame)

    def frames(self, timeout: float = 10.0) -> Iterator[Frame]:
        """Each frame as it is whole, until the device ends (or ``timeout`` s without one)."""
        while True:
            try:
                frame = self._frames.get(timeout=timeout)
            except queue.Empty:
                return
            if frame is None:
                return
            yield frame


class SimulatedCapture(_Capture):
    """A recording (int16 at RATE) captured in real time, BLOCK samples a period, from a thread
    of its own, as a sound card's driver hands them over."""

    def __init__(self, samples: np.ndarray, block: int = BLOCK) -> None:
        super().__init__()
        self._samples = np.asarray(samples, dtype=np.int16)
        self._blocksize = block
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, name="simulated capture", daemon=True)

    def __enter__(self) -> SimulatedCapture:
        self._thread.start()
        return self

    def __exit__(self, *exc: object) -> None:
        self._stop.set()
        self._thread.join()

    def _run(self) -> None:
        period = self._blocksize / RATE
        start = time.perf_counter()
        for k in range(0, self._samples.size, self._blocksize):
            due = start + (k + self._blocksize) / RATE  # when its last sample has been heard
            while (wait := due - time.perf_counter()) > 0 and not self._stop.is_set():
                time.sleep(min(wait, period))
            if self._stop.is_set():
                break
            self._block(self._samples[k : k + self._blocksize])
        self._frames.put(None)


class Microphone(_Capture):
    """The default capture device through miniaudio, 16 kHz mono 16-bit, BLOCK-sample periods;
    ``null`` is miniaudio's null back-end (silence, with no sound card)."""

    def __init__(self, block: int = BLOCK, null: bool = False) -> None:
        super().__init__()
        miniaudio = sound_module("miniaudio")
        self._device = miniaudio.CaptureDevice(
            input_format=miniaudio.SampleFormat.SIGNED16,
            nchannels=1,
            sample_rate=RATE,
            buffersize_msec=max(1, round(1000 * block / RATE)),
            backends=[miniaudio.Backend.NULL] if null else None,
        )

    def __enter__(self) -> Microphone:
        def blocks() -> Generator[None, Any, None]:
            while True:
                data = yield
                self._block(np.frombuffer(bytes(data), dtype="<i2").astype(np.int16))

        generator = blocks()
        next(generator)  # a started generator, as miniaudio takes it
        self._device.start(generator)
        return self

    def __exit__(self, *exc: object) -> None:
        self._device.close()
        self._frames.put(None)


def follow(
    frames: Iterator[Frame], follower: JawFollower, send: Callable[[float], None]
) -> list[float]:
    """Each frame's jaw angle sent as soon as it is known; the seconds from each frame's capture
    to its command, in order."""
    latencies = []
    for frame in frames:
        send(follower.feed(frame.samples))
        latencies.append(time.perf_counter() - frame.captured)
    return latencies
