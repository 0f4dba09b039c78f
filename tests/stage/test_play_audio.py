"""``play`` and ``live`` with a show's audio: the sound plays on the device (miniaudio's null
device here, as in CI) and the poses sent are the show at the audio clock's time, not at a clock
of their own. A show without audio plays as it always did (the other tests of play)."""

from __future__ import annotations

import itertools
import subprocess
import sys
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
import soundfile

from conftest import ManualClock, run_cli, wait_for
from penpuppet.pen.trace import read_trace
from penpuppet.perform.layers import Layer
from penpuppet.puppet.feetech import backend as feetech_backend
from penpuppet.puppet.feetech import protocol as p
from penpuppet.puppet.feetech.backend import FeetechBackend
from penpuppet.puppet.feetech.bus import FeetechBus
from penpuppet.puppet.feetech.sim import FeetechEmulator, Servo
from penpuppet.puppet.feetech.tables import STS3215, magnitude
from penpuppet.puppet.output import PuppetOutput
from penpuppet.puppet.sim.output import SimOutput
from penpuppet.show.audio import program
from penpuppet.show.codec import dumps_show
from penpuppet.show.files import load_show
from penpuppet.show.model import AudioTrack, Show
from penpuppet.sound.clock import AudioClock
from penpuppet.sound.device import AudioDevice
from penpuppet.sound.sim import PERIOD
from penpuppet.stage.live import live
from penpuppet.stage.play import Audio, play

RATE = 48_000


class Watched(AudioDevice):
    """The null device, keeping the clock it was started with for the test to read."""

    clock: AudioClock | None = None

    def start(self, clock: AudioClock) -> None:
        self.clock = clock
        super().start(clock)


def show_with_voice(folder: Path, seconds: float = 1.0) -> Show:
    t = np.arange(int(seconds * RATE)) / RATE
    soundfile.write(folder / "voice.wav", (0.3 * np.sin(2 * np.pi * 200 * t)), RATE)
    walk = load_show("walk")
    return replace(walk, folder=str(folder), audio=(AudioTrack("voice.wav", 0.25),))


def test_play_sends_the_show_at_the_audio_devices_position(tmp_path: Path) -> None:
    show = show_with_voice(tmp_path)
    mix = program(show)
    assert mix is not None and mix.rate == RATE
    out = SimOutput(show.rig)
    sent: list[tuple[float, int]] = []
    poses = []
    send = out.send
    out.send = lambda pose, now=None: (poses.append(pose), send(pose, now))  # type: ignore[method-assign]
    device = Watched("null", RATE)
    result = play(
        show,
        out,
        t_from=0.5,
        t_to=1.0,
        audio=Audio(mix, device),
        on_frame=lambda t, clock: sent.append((t, clock.consumed if clock else -1)),
    )
    assert not result.interrupted and out.stopped and result.end_time >= 1.0
    assert device.clock is not None and device.clock.consumed >= 0.5 * RATE - 2 * PERIOD
    before = 0  # the frames taken when the last pose was sent: no more than when t was read
    for (t, taken), pose in zip(sent, poses, strict=True):
        # the time each pose was made for is where the frames the device had taken reached
        # (two periods past them at most, four before them at least: the buffer and a pull);
        # ``taken`` is read just after the pose was sent, the device's callback may have run
        # between, so it bounds t from above and the frame before's from below
        assert 0.5 + (before - 4 * PERIOD) / RATE <= t <= 0.5 + (taken + 2 * PERIOD) / RATE
        assert pose == show.composer.pose_at(t)
        before = taken
    times = [t for t, _ in sent]
    assert all(b >= a for a, b in itertools.pairwise(times))


def test_play_a_show_with_audio_from_the_command_line(tmp_path: Path) -> None:
    show = show_with_voice(tmp_path, 0.5)
    path = tmp_path / "talk.json"
    path.write_text(dumps_show(show))
    result = run_cli(
        "play", str(path), "--to", "0.8", "--output", "pca9685:sim", "--audio-device", "null"
    )
    assert result.returncode == 0, result.stderr
    assert "walk: played to 0.8" in result.stderr and "no faults" in result.stderr
    listed = run_cli("play", str(path), "--audio-device", "list")
    assert listed.returncode == 0 and "null" in listed.stdout
    nowhere = run_cli("play", str(path), "--audio-device", "no such card")
    assert nowhere.returncode == 1 and "--audio-device no such card: no such" in nowhere.stderr
    assert "Traceback" not in nowhere.stderr


def test_live_waits_for_the_audio_so_the_take_lines_up_with_it(tmp_path: Path) -> None:
    show = show_with_voice(tmp_path)
    trace = tmp_path / "pen.jsonl"
    trace.write_text("".join(f'{{"t": {5 + k / 50}, "x": 0.7, "y": 0.4}}\n' for k in range(25)))
    mix = program(show)
    assert mix is not None
    device = Watched("null", RATE)
    out = SimOutput(show.rig)
    heard = []
    send = out.send

    def spy(pose, now=None):  # type: ignore[no-untyped-def]
        assert device.clock is not None
        heard.append(device.clock.position())
        send(pose, now)

    out.send = spy  # type: ignore[method-assign]
    result = live(
        show,
        read_trace(trace),
        out,
        layer=Layer("mouth", (), frozenset({"hand_l"})),
        key_set="stride",
        start=0.2,
        audio=Audio(mix, device),
    )
    assert result.samples == 25 and not result.interrupted
    for k, at in enumerate(heard):  # each sample performed once the audio reached its time
        assert at >= 0.2 + k / 50


class Stalled(AudioDevice):
    """The null device, opened but never started: its clock is never pulled."""

    def start(self, clock: AudioClock) -> None:
        pass


def test_live_goes_on_when_the_audio_device_stops_pulling(tmp_path: Path) -> None:
    show = show_with_voice(tmp_path)
    trace = tmp_path / "pen.jsonl"
    trace.write_text("".join(f'{{"t": {k / 10}, "x": 0.7, "y": 0.4}}\n' for k in range(4)))
    mix = program(show)
    assert mix is not None
    clock = ManualClock()
    result = live(
        show,
        read_trace(trace),
        SimOutput(show.rig),
        layer=Layer("mouth", (), frozenset({"hand_l"})),
        key_set="stride",
        start=0.0,
        audio=Audio(mix, Stalled("null", RATE)),
        clock=clock,
        sleep=clock.sleep,
    )
    assert result.samples == 4 and not result.interrupted
    assert clock.now <= 4 * 0.5 + 0.3 + 1e-9  # each sample waited half a second at most


# -- hello: the skull says its line on emulated servos (issue 17's "done when") -----------------


def goals_of(packets: list[p.Packet], ident: int) -> list[float]:
    """The goal positions servo ``ident`` was sent, in order, as its registers took them."""
    shadow = Servo(ident, STS3215)
    goal_at = STS3215.address("goal_position")
    goals = []
    for pk in packets:
        if pk.code != p.SYNC_WRITE or len(pk.params) < 2:
            continue
        address, size = pk.params[0], pk.params[1]
        for k in range(2, len(pk.params) - size, size + 1):
            if pk.params[k] == ident and address <= goal_at + 1 < address + size:
                shadow.write(address, pk.params[k + 1 : k + 1 + size])
                goals.append(float(magnitude(shadow.get("goal_position"))))
    return goals


def test_hello_says_its_line_and_the_jaw_follows_it_on_feetech_servos(monkeypatch) -> None:
    # the emulator is a thread of this process, which a loaded machine starves past the bus's
    # 80 ms of silence (lost, and reconnected 3 s later): what is tested here is the voice
    # and the jaw, so the bus is given a second before it counts as lost
    monkeypatch.setattr(feetech_backend, "LOST_S", 1.0)
    show = load_show("hello")
    mix = program(show)  # the voice, found beside the bundled show
    assert mix is not None and mix.end == pytest.approx(show.duration, abs=0.05)
    puppet = show.puppet["feetech"]
    ids = [c.address for c in puppet.channels]
    jaw = next(c for c in puppet.channels if c.drive == "jaw")
    with FeetechEmulator(ids, record=True) as emu:
        out = PuppetOutput(
            show.rig, puppet, FeetechBackend(FeetechBus(emu.path), ids, puppet.channels)
        ).start()
        device = Watched("null", mix.rate)
        sent: list[tuple[float, int]] = []
        result = play(
            show,
            out,
            audio=Audio(mix, device),
            on_frame=lambda t, clock: sent.append((t, clock.consumed if clock else -1)),
        )
        out.stop()
        assert wait_for(lambda: len(emu.log) > 0 and emu.log[-1].code == p.WRITE)
        packets = list(emu.log)
    assert not result.interrupted and result.end_time >= show.duration - 0.05
    # the voice played through: the device took the whole line, and each frame's time is where
    # its playback was (the same bounds as the walk's above)
    assert device.clock is not None and device.clock.consumed >= mix.rate * (show.duration - 0.1)
    before = 0
    for t, taken in sent:
        assert (before - 4 * PERIOD) / mix.rate <= t <= (taken + 2 * PERIOD) / mix.rate
        before = taken
    # the jaw on the wire: shut through the silence before the line, open as wide as the
    # mouth's take asks while it speaks, every goal inside the jaw's range
    times = np.array([t for t, _ in sent])
    wanted = np.array([puppet.units_for(show.rig, show.composer.pose_at(t)) for t in times])
    want_jaw = np.clip(wanted[:, ids.index(jaw.address)], jaw.minimum, jaw.maximum)
    goals = np.array(goals_of(packets, jaw.address))
    assert len(goals) > 100
    assert jaw.minimum - 0.5 <= goals.min() and goals.max() <= jaw.maximum + 0.5
    shut = want_jaw[times < 0.2]
    assert np.ptp(shut) < 1.0  # (the voice starts at 0.25 s)
    widest = np.abs(want_jaw - shut[0]).max()
    assert widest > 60  # a real opening, in servo steps
    assert np.abs(goals - shut[0]).max() >= widest - 5  # reached on the servo


def test_play_hello_on_the_emulated_bus_from_the_command_line() -> None:
    proc = subprocess.Popen(
        [sys.executable, "-m", "penpuppet", "sim", "feetech", "--ids", "1-5"],
        stdout=subprocess.PIPE,
        stderr=subprocess.DEVNULL,
        text=True,
    )
    try:
        assert proc.stdout is not None
        first = proc.stdout.readline().strip()
        assert first.startswith("pty: /dev/")
        port = first.split(" ", 1)[1]
        played = run_cli("play", "hello", "--output", f"feetech:{port}", "--audio-device", "null")
    finally:
        proc.terminate()
        proc.wait(timeout=5)
    assert played.returncode == 0, played.stderr
    assert "hello: played to 3.81 s" in played.stderr and "5 channels" in played.stderr
    assert "Traceback" not in played.stderr  # (a starved emulator may be "lost" a moment)
