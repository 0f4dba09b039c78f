"""Sound figures: how far the show clock strays from where the audio device is.

``audio_drift_ms``: 10 simulated minutes (1 with ``--quick``) of a show played to the audio
clock on the null device's simulated twin (``sound.sim``: 10 ms pulls, three periods held, its
crystal 100 ppm fast against the host's clock, its thread waking 0.3 to 0.7 ms late each time,
one time in a hundred up to 5 ms more), the clock read 50 times a second as the output loop
does; the largest gap between the show time and the frames the device has taken (target at
most 1). ``audio_drift_free_clock_ms`` is the peer: the same run timed by the transport's own
clock (what ``play`` did before audio), which the crystal leaves behind.
``audio_peaks_build_ms``: the waveform's peak pyramid of a 10-minute 48 kHz voice (1 minute
quick), built once; ``audio_peaks_span_ms``: the median time to read 1920 columns of it, at
zooms from the whole sound to a second of it (what the app's timeline draws from).
``audio_null_pull_late_p99_ms``: how late miniaudio's real null device's pulls come on this
machine (2 s of it; 0.5 s quick), the 99th percentile: its thread wakes a little late each
period, so its pulls come later and later until two come at once, which the twin does too.
"""

from __future__ import annotations

import time

import numpy as np

from penpuppet.bench.timing import Figures, median_ms, time_each
from penpuppet.perform.transport import Transport
from penpuppet.sound.clock import AudioClock
from penpuppet.sound.device import AudioDevice
from penpuppet.sound.mix import Program, Track
from penpuppet.sound.peaks import Peaks
from penpuppet.sound.read import Sound
from penpuppet.sound.sim import BUFFERED, PERIOD, SimulatedDevice

RATE = 48_000
PPM = 100.0
READS_HZ = 50


def bench_audio(quick: bool = False) -> Figures:
    minutes = 1 if quick else 10
    ours, peer = _drift(minutes * 60.0)
    return {
        "audio_drift_ms": round(ours * 1000, 3),
        "audio_drift_free_clock_ms": round(peer * 1000, 1),
        "audio_null_pull_late_p99_ms": round(_null_lateness(0.5 if quick else 2.0) * 1000, 3),
        **_peaks(minutes * 60),
    }


def _peaks(seconds: int) -> Figures:
    rng = np.random.default_rng(23)
    voice = Sound(rng.uniform(-0.5, 0.5, (seconds * RATE, 1)).astype(np.float32), RATE)
    built = time_each(Peaks.of, [(voice,)])
    peaks = Peaks.of(voice)
    spans = [(0.0, float(seconds)), (10.0, 70.0), (30.0, 40.0), (100.5, 101.5)] * 5
    reads = time_each(peaks.span, [(a, b, 1920) for a, b in spans])
    return {
        "audio_peaks_build_ms": round(median_ms(built), 1),
        "audio_peaks_span_ms": round(median_ms(reads), 3),
    }


def _drift(seconds: float) -> tuple[float, float]:
    rng = np.random.default_rng(17)

    def late() -> float:
        return float(rng.uniform(0.0003, 0.0007) + (rng.random() < 0.01) * rng.uniform(0, 0.005))

    voice = Sound((0.2 * np.sin(np.arange(RATE * 30) / 20)).astype(np.float32)[:, None], RATE)
    program = Program([Track(voice, 60.0), Track(voice, seconds - 40.0, -6.0)], rate=RATE)
    device = SimulatedDevice(RATE, ppm=PPM, late=late)
    clock = AudioClock(program, clock=device)
    device.start(clock)
    transport = Transport(seconds + 1.0)
    transport.seek(clock.position(), device.now)  # the peer starts where the audio does
    transport.play(device.now)
    ours = peer = 0.0
    for k in range(1, int(seconds * READS_HZ)):
        device.advance(k / READS_HZ + rng.uniform(0, 0.002))  # the output loop's own jitter
        heard = device.consumed() / RATE
        ours = max(ours, abs(clock.position() - heard))
        peer = max(peer, abs(transport.position(device.now) - heard))
    return ours, peer


class _Stamped(AudioClock):
    """An audio clock that keeps the moment of each pull."""

    def __init__(self, program: Program) -> None:
        super().__init__(program)
        self.stamps: list[float] = []

    def callback(self, frames: int) -> np.ndarray:
        self.stamps.append(time.monotonic())
        return super().callback(frames)


def _null_lateness(seconds: float) -> float:
    """The 99th percentile of how much later than its due time each pull of the null device
    came: due on a line through the earliest ones, at the device's period, after the buffer
    was filled."""
    clock = _Stamped(Program([], rate=RATE))
    with AudioDevice("null", RATE) as device:
        device.start(clock)
        time.sleep(seconds)
    stamps = np.array(clock.stamps[BUFFERED:])
    if len(stamps) < 3:
        return float("nan")
    due = np.arange(len(stamps)) * (PERIOD / RATE)
    late = stamps - due
    return float(np.percentile(late - late.min(), 99))
