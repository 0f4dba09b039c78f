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

from conftest import ROOT, run_cli, sim_link
from penpuppet.puppet import default_puppet
from penpuppet.puppet.link import firmware
from penpuppet.puppet.link import protocol as p
from penpuppet.puppet.link.driver import LinkBackend, LinkBus
from penpuppet.puppet.output import PuppetOutput
from penpuppet.show.files import load_show
from penpuppet.stage.status import describe

FIRMWARE = ROOT / "firmware"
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


@pytest.mark.parametrize("engine", ["simavr", "native"])
def test_the_walk_held_pulses_within_a_microsecond_of_the_calibrated_mapping(
    engine: str, tmp_path: Path
) -> None:
    """The same firmware on the simulated chip and as a Linux process: after the soft start a
    held pose pulses within 1 us of the calibration, every pulse in range, none after stop."""
    pulses = tmp_path / "pulses.jsonl"
    show = load_show("walk")
    puppet = default_puppet(show.rig, "link")
    with sim_link(pulses, engine) as path:
        out = PuppetOutput(show.rig, puppet, LinkBackend(LinkBus(path), puppet.channels)).start()
        try:
            pose = show.composer.pose_at(2.2)
            want = np.clip(puppet.units_for(show.rig, pose), puppet.minimum, puppet.maximum)
            end = time.monotonic() + 3.0
            while time.monotonic() < end:  # the soft start, then the pose held
                out.send(pose)
                time.sleep(0.02)
            assert np.allclose(out.last_command, want, atol=1e-6), "the host has not arrived"
            last: dict[int, float] = {}
            for r in read(pulses):
                last[r["channel"]] = r["width_us"]
            got = np.array([last[c.address] for c in puppet.channels])
            # within 1 us of the calibrated mapping (the bound): typically 0.25 us short
            # on the chip (the edges' cycles below a tick), 0.875 us the worst seen under traffic
            assert np.abs(got - want).max() <= 1.0
            widths = [r["width_us"] for r in read(pulses)]
            assert min(widths) >= 600 - TICK_US and max(widths) <= 2400 + TICK_US
        finally:
            out.stop()
        time.sleep(0.1)  # the last frame's pulses written
        count = len(read(pulses))
        time.sleep(0.2)
        assert len(read(pulses)) == count  # stopped: relaxed, no more pulses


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


def test_a_hung_main_loop_is_reset_by_the_watchdog_and_configured_again(tmp_path) -> None:
    pulses, log = tmp_path / "pulses.jsonl", tmp_path / "simavr.log"
    show = load_show("walk")
    puppet = default_puppet(show.rig, "link")
    pose = show.composer.pose_at(2.2)
    want = np.clip(puppet.units_for(show.rig, pose), puppet.minimum, puppet.maximum)
    with (
        log.open("w") as err,
        firmware.running("simavr", str(pulses), stderr=err, hang_at_ms=1000) as (path, _),
    ):
        backend = LinkBackend(LinkBus(path), puppet.channels)
        out = PuppetOutput(show.rig, puppet, backend, telemetry_every=10).start()
        try:

            def at_target_after_restart() -> bool:
                # configured again: found restarted by its status, or (the driver noticing the
                # freeze first) reconnected
                if not (backend.restarts or backend.reconnects):
                    return False
                last: dict[int, dict] = {}
                for r in read(pulses):
                    last[r["channel"]] = r
                return all(
                    c.address in last
                    and last[c.address]["t_us"] > hung_ms * 1000 + 500_000
                    and abs(last[c.address]["width_us"] - w) <= DEADBAND_US
                    for c, w in zip(puppet.channels, want, strict=True)
                )

            hung_ms = float("inf")
            deadline = time.monotonic() + 60  # simulated time runs free of the wall clock
            while not at_target_after_restart() and time.monotonic() < deadline:
                out.send(pose)
                time.sleep(0.02)
                found = re.search(r"hanging the program at (\d+) ms", log.read_text())
                hung_ms = float(found[1]) if found else float("inf")
            assert at_target_after_restart(), (backend.restarts, describe(out.figures()))
            assert backend.last_status.watchdog_resets == 1  # counted across the reset
            assert "1 watchdog resets" in describe(out.figures())
        finally:
            out.stop()
    channel = puppet.channels[0].address
    rows = [r for r in read(pulses) if r["channel"] == channel]
    gap = max(range(1, len(rows)), key=lambda i: rows[i]["t_us"] - rows[i - 1]["t_us"])
    before, after = rows[gap - 1], rows[gap]
    # the pulses went on while the main loop hung (the timer interrupt still ran), until the
    # frame in progress at the watchdog's first timeout 250 ms later; then none, through the
    # reset, until configured
    assert hung_ms * 1000 + 200_000 <= before["t_us"] <= hung_ms * 1000 + 300_000
    assert after["t_us"] - before["t_us"] >= 250_000
    # the last pulse before the reset was whole: the reset never cut one short
    assert abs(before["width_us"] - rows[gap - 2]["width_us"]) <= DEADBAND_US
    widths = [r["width_us"] for r in read(pulses)]
    assert min(widths) >= 600 - TICK_US and max(widths) <= 2400 + TICK_US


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


def burst_through_simavr(frames: int, baud: int, tmp_path) -> tuple[p.StatusReport, int]:
    """Writes `frames` target frames back to back at `baud` and asks for the status after;
    returns it (as differences) and the UART overruns the harness counted."""
    log = tmp_path / "simavr.log"
    with log.open("w") as err, firmware.running("simavr", baud=baud, stderr=err) as (path, _):
        bus = LinkBus(path)
        bus.open()
        bus.handshake()
        for ch in range(12):
            bus.command(p.config_channel(ch, ch + 2, 600, 2400, 0, 1500))
        before = bus.command(p.status())
        bus.serial.write(b"".join(p.frame(0, p.set_targets([3000] * 12)) for _ in range(frames)))
        after = bus.command(p.status())  # queued behind the whole burst
        bus.close()
    overruns = re.search(r"uart: \d+ bytes received, (\d+) overruns", log.read_text())
    assert overruns, log.read_text()
    got = dataclasses.replace(after, good=after.good - before.good, bad=after.bad - before.bad)
    return got, int(overruns.group(1))


@pytest.mark.parametrize("baud", [57600, 115200])
def test_a_burst_of_frames_arrives_whole(baud, tmp_path) -> None:
    # uart_pty (simavr's own bridge) stalled for good after 512 bytes at once, and simavr's
    # UART, timing 11 bits a byte, lost bytes at 115200; the harness's wire model delivers
    # them 10 bit times apart into a two-byte receive buffer, as the chip has
    got, overruns = burst_through_simavr(30, baud, tmp_path)
    assert (got.good, got.bad, overruns) == (31, 0, 0)  # the 30 frames and the STATUS itself


def test_the_firmware_keeps_up_with_the_wire_and_its_frames_are_cheap() -> None:
    result = run_cli(
        "bench",
        "--only",
        "firmware_frame",
        "--only",
        "link_rate",
        "--only",
        "link_frames",
        "--quick",
    )
    figures = json.loads(result.stdout)
    # Simulated cycles, not wall-clock time: the same on a busy machine.
    assert figures["link_frames_lost"] == 0 and 0.9 <= figures["link_rate_ratio"] <= 1.0
    assert 0 < figures["firmware_frame_cycles"] <= 2000  # the target
    assert figures["firmware_frame_cycles"] <= figures["firmware_frame_cycles_max"]
    # a frame costs well under the 31 byte times (43 000 cycles) it takes on the wire
    assert 0 < figures["firmware_frame_cpu_cycles"] < 43000 / 2


def test_sim_link_hang_at_shows_the_watchdog_path(tmp_path) -> None:
    from conftest import CLI

    pulses, log = tmp_path / "pulses.jsonl", tmp_path / "sim.log"
    refused = run_cli("sim", "link", "--engine", "native", "--hang-at", "100")
    assert refused.returncode == 1 and "simavr" in refused.stderr
    with log.open("w") as err:
        proc = subprocess.Popen(
            [*CLI, "sim", "link", "--hang-at", "800", "--pulses", str(pulses)],
            stdout=subprocess.PIPE,
            stderr=err,
            text=True,
        )
        try:
            path = proc.stdout.readline().strip().split(" ", 1)[1]
            bus = LinkBus(path)
            bus.open()
            bus.handshake()
            bus.command(p.config_channel(0, 2, 600, 2400, 0, 1500))
            status = None
            deadline = time.monotonic() + 60  # bounds a failure only: simulated time decides
            while time.monotonic() < deadline:
                bus.targets([3200])
                time.sleep(0.02)
                if "hanging the program" in log.read_text():
                    try:
                        status = bus.command(p.status())
                    except Exception:  # hung: no answer until the reset
                        continue
                    if not status.configured:
                        break
            bus.close()
        finally:
            proc.terminate()
            proc.wait(timeout=10)
    hung_ms = int(re.search(r"hanging the program at (\d+) ms", log.read_text())[1])
    assert status is not None and not status.configured and status.watchdog_resets == 1
    t = np.array([r["t_us"] for r in read(pulses)])
    # pulses went on with the interrupts until the watchdog's first timeout (250 ms), then
    # stopped for good: the reset left the channel unconfigured
    assert hung_ms >= 800 and hung_ms * 1000 + 200_000 <= t[-1] <= hung_ms * 1000 + 300_000
    assert status.uptime_ms * 1000 < t[-1]  # the uptime restarted: a reset, not a pause
