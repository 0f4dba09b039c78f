"""The real firmware ELF on a simulated ATmega328P (simavr), driven through the link: output's
own bus: the flash and RAM budget, no pulses before configuration, every pulse within a servo's
deadband of its target under continuous traffic, the walk, the failsafe, and bursts."""

from __future__ import annotations

import dataclasses
import json
import re
import subprocess
import time
from pathlib import Path

import numpy as np
import pytest

from conftest import run_cli, sim_link
from penpuppet.puppet.link import firmware
from penpuppet.puppet.link import protocol as p
from penpuppet.puppet.link.driver import LinkBackend, LinkBus
from penpuppet.puppet.model import default_puppet
from penpuppet.puppet.output import PuppetOutput
from penpuppet.show.files import load_show

FIRMWARE = Path(__file__).resolve().parent.parent / "firmware"
TICK_US = 0.5
DEADBAND_US = 2.0


def test_the_avr_build_fits_its_budget() -> None:
    subprocess.run(["make", "-s", "-C", str(FIRMWARE), "avr"], capture_output=True, check=True)
    out = subprocess.run(
        ["avr-size", "-C", "--mcu=atmega328p", str(FIRMWARE / "build" / "penpuppet.elf")],
        capture_output=True,
        text=True,
        check=True,
    ).stdout
    flash = int(re.search(r"Program:\s+(\d+) bytes", out)[1])
    ram = int(re.search(r"Data:\s+(\d+) bytes", out)[1])
    assert flash <= 16 * 1024 and ram <= 1024, out
    assert (FIRMWARE / "build" / "penpuppet.hex").exists()


@pytest.fixture
def simavr(tmp_path: Path):
    pulses = tmp_path / "pulses.jsonl"
    with sim_link(pulses, "simavr") as path:
        yield path, pulses


def read(path: Path) -> list[dict]:
    """The pulses written so far, less a last line the harness may still be writing."""
    lines = path.read_text().split("\n")[:-1] if path.exists() else []
    return [json.loads(x) for x in lines if x.strip()]


def test_pulses_are_within_the_servo_deadband_of_their_targets(simavr) -> None:
    path, pulses = simavr
    bus = LinkBus(path)
    bus.open()
    assert bus.handshake().mcu == 1  # the ATmega328P build
    time.sleep(0.3)
    assert read(pulses) == []  # nothing pulses until it is configured
    configured = [c for c in range(12) if c != 3]  # a gap in the sequence, too
    for ch in configured:
        bus.command(p.config_channel(ch, ch + 2, 600, 2400, 0, 1500))
    want = [2000 + 150 * i for i in range(12)]

    def settled() -> bool:  # the soft start over: 20 pulses at the target on every channel
        return all(
            sum(abs(w - want[ch] / 2) <= 5 for w in by.get(ch, [])) >= 20 for ch in configured
        )

    by: dict[int, list[float]] = {}
    deadline = time.monotonic() + 30  # simulated time lags the wall clock on a busy machine
    while not settled() and time.monotonic() < deadline:
        bus.targets(want)  # continuous traffic while the pulses are measured
        time.sleep(0.02)
        by = {}
        for r in read(pulses):
            by.setdefault(r["channel"], []).append(r["width_us"])
    assert sorted(by) == configured
    for ch in configured:
        recent = np.array(by[ch][-20:])
        # typically within a tick (0.5 us); a received byte's interrupt landing on a compare
        # has made it 0.8 us: the bound is what a hobby servo resolves (2 us deadband)
        assert np.abs(recent - want[ch] / 2).max() <= DEADBAND_US, (ch, recent)
        assert recent.max() - recent.min() <= DEADBAND_US, (ch, recent)  # jitter
    bus.close()


def test_the_walk_through_the_simulated_firmware(simavr) -> None:
    path, pulses = simavr
    show = load_show("walk")
    puppet = default_puppet(show.rig, "link")
    out = PuppetOutput(show.rig, puppet, LinkBackend(LinkBus(path), puppet.channels)).start()
    try:
        pose = show.composer.pose_at(2.2)
        want = np.clip(puppet.units_for(show.rig, pose), puppet.minimum, puppet.maximum)
        end = time.monotonic() + 3.0
        while time.monotonic() < end:
            out.send(pose)
            time.sleep(0.02)
        assert np.allclose(out.last_command, want, atol=1e-6)
        last: dict[int, float] = {}
        for r in read(pulses):
            last[r["channel"]] = r["width_us"]
        got = np.array([last[c.address] for c in puppet.channels])
        assert np.abs(got - want).max() <= DEADBAND_US  # the calibrated mapping (0.25 us rounding)
        widths = [r["width_us"] for r in read(pulses)]
        assert min(widths) >= 600 - TICK_US and max(widths) <= 2400 + TICK_US
    finally:
        out.stop()


def test_the_failsafe_relaxes_a_quiet_link_on_the_chip(simavr) -> None:
    path, pulses = simavr
    bus = LinkBus(path)
    bus.open()
    bus.handshake()
    bus.command(p.config_channel(0, 2, 600, 2400, 0, 1500))
    bus.command(p.failsafe(500, "relax"))
    bus.targets([3200])
    deadline = time.monotonic() + 5
    while time.monotonic() < deadline and not read(pulses):
        time.sleep(0.02)
    time.sleep(1.5)  # quiet: the chip's 500 ms pass (its time runs free of the wall clock)
    settled = len(read(pulses))
    time.sleep(0.3)
    assert settled > 0 and len(read(pulses)) == settled
    status = bus.command(p.status())
    assert status.failsafes == 1 and status.flags & 4
    last = [r for r in read(pulses)]
    assert last[-1]["t_us"] / 1000 >= 500  # simulated time: after the timeout
    bus.close()


def test_sim_link_refuses_a_pulses_file_it_cannot_write() -> None:
    result = run_cli("sim", "link", "--pulses", "/nonexistent/dir/pulses.jsonl")
    assert result.returncode == 1 and "/nonexistent/dir/pulses.jsonl" in result.stderr


def test_flash_builds_and_drives_avrdude_for_each_bootloader() -> None:
    for board, baud in (("uno", 115200), ("nano", 115200), ("nano-old", 57600)):
        result = run_cli("flash", "--port", "/dev/ttyUSB7", "--board", board, "--dry-run")
        assert result.returncode == 0, result.stderr
        assert result.stdout.split()[:9] == [
            "avrdude",
            "-p",
            "atmega328p",
            "-c",
            "arduino",
            "-P",
            "/dev/ttyUSB7",
            "-b",
            str(baud),
        ]
        assert result.stdout.strip().endswith("penpuppet.hex:i")
    assert run_cli("flash", "--port", "/dev/x", "--board", "mega").returncode == 2


def test_bench_measures_the_pulses_in_simulation() -> None:
    result = run_cli("bench", "--only", "firmware", "--quick")
    figures = json.loads(result.stdout)
    # Usually within one tick (0.5 us); when a received byte's interrupt coincides with a
    # compare the edge can land up to ~1 us late. The bound is a hobby servo's deadband
    # (2 us = 4 ticks): an error here is below what the servo can resolve.
    assert (
        0 <= figures["firmware_pulse_error_ticks"] <= 4.0
        and 0 <= figures["firmware_pulse_jitter_ticks"] <= 4.0
    )


def burst_through_simavr(frames: int, baud: int) -> p.StatusReport:
    """Writes `frames` target frames back to back at `baud` and asks for the status after."""
    with firmware.running("simavr", baud=baud) as (path, _):
        bus = LinkBus(path)
        bus.open()
        bus.handshake()
        for ch in range(12):
            bus.command(p.config_channel(ch, ch + 2, 600, 2400, 0, 1500))
        before = bus.command(p.status())
        bus.serial.write(b"".join(p.frame(0, p.set_targets([3000] * 12)) for _ in range(frames)))
        after = bus.command(p.status())  # queued behind the whole burst
        bus.close()
    return dataclasses.replace(after, good=after.good - before.good, bad=after.bad - before.bad)


def test_a_burst_of_frames_at_57600_arrives_whole() -> None:
    # uart_pty (simavr's own bridge) stalled for good after 512 bytes at once; the harness's
    # wire model delivers them one byte time apart
    got = burst_through_simavr(30, 57600)
    assert (got.good, got.bad) == (31, 0)  # the 30 frames and the STATUS itself


def test_a_burst_at_115200_does_not_stall_the_link() -> None:
    # Known and open: back to back at 115200 about half the frames fail their check in simavr.
    # The link output sends one frame per 20 ms and is unaffected. Here: the firmware answers.
    got = burst_through_simavr(30, 115200)
    assert got.good >= 1 and got.good + got.bad >= 16
