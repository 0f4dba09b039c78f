"""The show clock is the audio device's playback position: against a simulated device over a long
run (its crystal off the host's clock, its pulls late at random), and on miniaudio's null device;
seek, loop, speed and pause act on what the device is handed, and the clock says so."""

from __future__ import annotations

import itertools

import numpy as np
import pytest

from penpuppet.sound.clock import AudioClock
from penpuppet.sound.device import AudioDevice, AudioDeviceError
from penpuppet.sound.mix import Program, Track
from penpuppet.sound.read import Sound
from penpuppet.sound.sim import PERIOD, SimulatedDevice

RATE = 48_000


def ramp(seconds: float, rate: int = RATE) -> Sound:
    """A sound whose every sample is its own time in seconds / 100: what the device is handed
    says which show times it was handed."""
    return Sound((np.arange(int(seconds * rate)) / rate / 100).astype(np.float32)[:, None], rate)


def handed_times(clock: AudioClock, frames: int, offset: float = 0.0) -> np.ndarray:
    """The show times of the frames the device pulls next (read back from the ramp)."""
    return clock.callback(frames)[:, 0].astype(np.float64) * 100 + offset


def test_over_twenty_simulated_minutes_the_clock_stays_with_a_device_that_runs_fast() -> None:
    rng = np.random.default_rng(5)

    def late() -> float:  # a thread's wake-up: always a little late, now and then 5 ms more
        return float(rng.uniform(0.0003, 0.0007) + (rng.random() < 0.01) * rng.uniform(0, 0.005))

    device = SimulatedDevice(RATE, ppm=120.0, late=late)  # 144 ms a 20 minutes off the host's
    clock = AudioClock(Program([Track(ramp(2.0), 30.0)], rate=RATE), clock=device)
    device.start(clock)
    worst = 0.0
    for k in range(1, 20 * 60 * 50):  # read 50 times a second, as the output loop does
        device.advance(k / 50 + rng.uniform(0, 0.002))
        worst = max(worst, abs(clock.position() - device.consumed() / RATE))
    assert worst < 0.002  # the wake-ups' delays, filtered out: never the crystal's 144 ms
    assert clock.consumed == pytest.approx(device.consumed(), abs=2 * PERIOD)


def test_between_pulls_the_clock_moves_on_and_holds_two_periods_past_the_last() -> None:
    device = SimulatedDevice(RATE)
    clock = AudioClock(Program([Track(ramp(1.0))]), start=0.25, clock=device)
    assert clock.position() == 0.25  # before the device has pulled: where it will start
    device.start(clock)
    handed = clock.consumed / RATE
    assert clock.position() == pytest.approx(0.25 + handed - PERIOD / RATE)  # the last pull's
    device.now += 1.0  # the device stops pulling (it is stalled): the show stops with it
    assert clock.position() == pytest.approx(0.25 + handed + 2 * PERIOD / RATE)


def test_seek_loop_and_speed_act_on_what_the_device_is_handed() -> None:
    device = SimulatedDevice(RATE)
    clock = AudioClock(Program([Track(ramp(4.0))]), clock=device)
    device.start(clock)
    clock.seek(2.5)
    assert clock.position() == 2.5  # until the next pull, the time sought
    got = handed_times(clock, 480)
    assert got[0] == pytest.approx(2.5, abs=1e-4) and got[-1] == pytest.approx(2.51, abs=1e-4)
    clock.set_speed(2.0)
    got = handed_times(clock, 480)  # twice the show time a frame, the pitch up with it
    assert np.diff(got) == pytest.approx(np.full(479, 2 / RATE), abs=2e-6)
    assert got[0] == pytest.approx(2.51, abs=1e-4)


def test_a_loop_wraps_the_audio_and_the_clock_together() -> None:
    device = SimulatedDevice(RATE)
    clock = AudioClock(Program([Track(ramp(4.0))]), start=1.0, loop=(1.0, 1.5), clock=device)
    device.start(clock)
    reads = []
    for k in range(1, 190):
        device.advance(k * 0.01)
        reads.append(clock.position())
    assert min(reads) >= 1.0 and max(reads) < 1.5
    wraps = sum(b < a for a, b in itertools.pairwise(reads))
    assert wraps == 3  # 1.9 s (and the buffer's 20 ms) over a 0.5 s loop: 3 times round
    clock.seek(1.49)
    got = handed_times(clock, 960)  # 20 ms from 1.49: the loop's end, then its start again
    assert got.max() < 1.5 and got[-1] == pytest.approx(1.0 + 0.01, abs=1e-4)


def test_paused_the_device_gets_silence_and_the_time_stands() -> None:
    device = SimulatedDevice(RATE)
    clock = AudioClock(Program([Track(ramp(4.0))]), start=1.0, clock=device)
    device.start(clock)
    device.advance(0.5)
    clock.pause()
    at = clock.position()
    device.advance(1.5)
    assert clock.position() == at and not clock.callback(480).any()
    clock.play()
    got = handed_times(clock, 480)
    assert got[0] == pytest.approx(at, abs=1e-4)


def test_tracks_are_placed_scaled_and_muted_in_the_mix() -> None:
    one = Sound(np.full((RATE, 1), 0.5, dtype=np.float32), RATE)
    left = Sound(np.tile(np.array([[0.2, 0.0]], dtype=np.float32), (RATE // 2, 1)), RATE // 2)
    program = Program(
        [Track(one, 1.0, -6.0), Track(left, 1.5), Track(one, 5.0, 0.0, mute=True)], rate=RATE
    )
    assert program.end == 2.5  # the muted track is not heard, and does not lengthen it
    at = program.render(np.array([0.5, 1.25, 1.75, 5.5]))
    half = 0.5 * 10 ** (-6 / 20)
    assert at[0] == pytest.approx([0, 0]) and at[3] == pytest.approx([0, 0])
    assert at[1] == pytest.approx([half, half], abs=1e-6)  # mono to both sides
    assert at[2] == pytest.approx([half + 0.2, half], abs=1e-6)  # resampled 24 -> 48 kHz


def test_on_the_null_device_the_clock_is_the_frames_it_has_taken() -> None:
    program = Program([Track(ramp(2.0))], rate=RATE)
    clock = AudioClock(program)
    try:
        device = AudioDevice("null", RATE)
    except AudioDeviceError as e:  # pragma: no cover - miniaudio always has its null device
        pytest.fail(str(e))
    with device:
        assert device.is_null
        device.start(clock)
        reads = []
        while clock.pulls < 30:  # the device's own pace: about 0.3 s
            before = clock.consumed
            t = clock.position()
            reads.append((before, t, clock.consumed))
    largest = PERIOD  # what the null device pulls at a time here: 10 ms
    for before, t, after in reads:
        assert (before - 3 * largest) / RATE <= t <= (after + 2 * largest) / RATE + 1e-9
    times = [t for _, t, _ in reads]
    assert all(b >= a - 1e-12 for a, b in itertools.pairwise(times))  # never back
    assert times[-1] > 0.1


def test_scrubbing_plays_a_snippet_from_where_the_playhead_went_and_holds_the_time() -> None:
    device = SimulatedDevice(RATE)
    clock = AudioClock(Program([Track(ramp(4.0))]), start=1.0, clock=device)
    device.start(clock)
    device.advance(0.3)
    clock.scrub(3.0, seconds=0.015)  # 720 frames: a pull and a half
    assert clock.position() == 3.0
    first, second, third = (clock.callback(480)[:, 0].astype(np.float64) * 100 for _ in range(3))
    assert first[0] == pytest.approx(3.0, abs=1e-4) and first[-1] == pytest.approx(3.01, abs=1e-4)
    assert second[:240] == pytest.approx(3.01 + np.arange(240) / RATE, abs=1e-4)
    assert not second[240:].any() and not third.any()  # then silence
    device.advance(1.0)
    assert clock.position() == 3.0  # the playhead stays where it was dragged
    clock.play()
    assert handed_times(clock, 480)[0] == pytest.approx(3.0, abs=1e-4)  # and plays on from it
