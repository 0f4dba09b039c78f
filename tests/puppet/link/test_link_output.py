"""The link: output against the firmware itself (its host build behind a pty)."""

from __future__ import annotations

import json
import os
import threading
import time
from pathlib import Path

import pytest

from conftest import ManualClock, run_cli, sim_link
from penpuppet.puppet import default_puppet
from penpuppet.puppet.errors import OutputError, OutputLost
from penpuppet.puppet.link import protocol as p
from penpuppet.puppet.link.driver import LinkBackend, LinkBus
from penpuppet.puppet.output import PuppetOutput
from penpuppet.show.files import load_show
from penpuppet.stage.status import describe


@pytest.fixture
def firmware(tmp_path: Path):
    pulses = tmp_path / "pulses.jsonl"
    with sim_link(pulses, "native") as path:
        yield path, pulses


def read_pulses(path: Path) -> list[dict]:
    return [json.loads(line) for line in path.read_text().splitlines() if line.strip()]


def wait_for(check, timeout: float = 5.0) -> bool:
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if check():
            return True
        time.sleep(0.02)
    return bool(check())


def test_play_walk_on_the_firmware_keeps_every_pulse_in_range(firmware) -> None:
    path, pulses = firmware
    result = run_cli("play", "walk", "--output", f"link:{path}", "--speed", "4")
    assert result.returncode == 0, result.stderr
    widths = [r["width_us"] for r in read_pulses(pulses)]
    assert len(widths) > 12 * 20
    assert min(widths) >= 600 and max(widths) <= 2400
    assert len({round(w) for w in widths}) > 50  # it moved


def test_link_loss_brings_the_failsafe_and_the_status_says_so(firmware) -> None:
    path, pulses = firmware
    show = load_show("walk")
    puppet = default_puppet(show.rig, "link")
    backend = LinkBackend(LinkBus(path), puppet.channels)
    backend.open()
    backend.write(puppet.rest + 50)
    time.sleep(0.1)
    assert wait_for(lambda: len(read_pulses(pulses)) > 0)
    # the host goes quiet: after the failsafe's 500 ms the firmware relaxes by itself
    time.sleep(0.8)
    settled = len(read_pulses(pulses))
    time.sleep(0.2)
    assert len(read_pulses(pulses)) == settled  # no pulses: relaxed
    status = backend.bus.command(p.status())
    assert status.failsafes == 1 and status.flags & 4 and status.bad == 0
    backend.write(puppet.rest)  # the link returns: pulsing again
    assert wait_for(lambda: len(read_pulses(pulses)) > settled)
    backend.close()


def test_a_stale_reply_with_the_same_sequence_number_is_not_taken(firmware) -> None:
    path, _ = firmware
    bus = LinkBus(path)
    bus.open()
    bus.handshake()
    # a frame from elsewhere, with the number the next command will carry: its ERROR reply
    # arrives before that command is sent and must not be read as the command's answer
    raw = os.open(path, os.O_WRONLY | os.O_NOCTTY)
    os.write(raw, p.frame((bus._seq + 1) & 0x0F, bytes([0x7E])))
    os.close(raw)
    time.sleep(0.1)
    assert isinstance(bus.command(p.status()), p.StatusReport)
    bus.close()


def test_an_unplugged_adapter_is_lost_then_reopened_and_reconfigured(firmware, monkeypatch) -> None:
    path, _ = firmware
    show = load_show("walk")
    puppet = default_puppet(show.rig, "link")
    backend = LinkBackend(LinkBus(path), puppet.channels)
    clock = ManualClock()
    lines: list[str] = []
    out = PuppetOutput(
        show.rig, puppet, backend, clock=clock, threaded=False, report=lines.append
    ).start()

    def pulled(data: bytes) -> int:
        raise OSError("the device disappeared")

    monkeypatch.setattr(backend.bus.serial, "write", pulled)
    clock.now += out.period
    out.tick(clock.now)  # fails: lost, said once
    assert out.lost_since is not None and backend.bus.serial is None
    assert lines == [
        f"link: output lost: {path}: the port vanished (the device disappeared); reconnecting"
    ]
    clock.now += 0.6
    out.tick(clock.now)  # reopens, identifies, configures again
    assert out.lost_since is None and backend.reconnects == 1 and backend.bus.serial is not None
    out.stop()
    assert out.lost is None


def test_a_frozen_firmware_is_lost_within_100_ms_and_comes_back_when_it_thaws(
    tmp_path: Path,
) -> None:
    import signal

    from penpuppet.puppet.link import firmware as fw

    with fw.running("native", str(tmp_path / "p.jsonl")) as (path, process):
        frozen_then_thawed(path, process.pid, signal)


def frozen_then_thawed(path: str, proc: int, signal) -> None:
    show = load_show("walk")
    puppet = default_puppet(show.rig, "link")
    clock = ManualClock()
    lines: list[str] = []
    out = PuppetOutput(
        show.rig,
        puppet,
        LinkBackend(LinkBus(path), puppet.channels),
        clock=clock,
        threaded=False,
        report=lines.append,
    ).start()

    def ticks(n: int) -> int:
        for k in range(n):
            clock.now += out.period
            out.tick(clock.now)
            time.sleep(out.period)
            if out.lost_since is not None:
                return k + 1
        return n

    assert ticks(20) == 20 and out.lost_since is None  # heartbeats answered
    os.kill(proc, signal.SIGSTOP)
    try:
        # the firmware is frozen: lost after its heartbeat goes unanswered (60 ms on the
        # wall clock; a generous bound in frames here, the bench measures the milliseconds)
        assert ticks(50) < 50, describe(out.figures())
        assert "no answer from the firmware" in lines[-1] and "reconnecting" in lines[-1]
    finally:
        os.kill(proc, signal.SIGCONT)
    for _ in range(100):
        if out.lost_since is None:
            break
        clock.now += out.period
        out.tick(clock.now)
        time.sleep(0.01)
    assert out.lost_since is None and "reconnected" in lines[-1], lines
    out.stop()
    assert out.lost is None


def test_the_firmware_vanishing_mid_play_exits_non_zero_with_one_line(tmp_path: Path) -> None:
    import subprocess
    import sys

    from penpuppet.puppet.link import firmware as fw

    with fw.running("native", str(tmp_path / "p.jsonl")) as (path, proc):
        play = subprocess.Popen(
            [sys.executable, "-m", "penpuppet", "play", "walk", "--output", f"link:{path}"],
            stderr=subprocess.PIPE,
            text=True,
        )
        time.sleep(1.5)
        proc.kill()  # the controller and its pty vanish
        _, err = play.communicate(timeout=60)
    assert play.returncode == 1, err
    assert len([x for x in err.splitlines() if "output lost" in x]) == 1, err
    assert "the output was lost and did not come back" in err
    assert "Traceback" not in err


def fake_firmware(protocol: int | None):
    """A pty with a responder that answers IDENTIFY with the given protocol (or stays mute)."""
    master, slave = os.openpty()
    import tty

    tty.setraw(slave)
    stop = threading.Event()

    def respond() -> None:
        parser = p.Parser()
        while not stop.is_set():
            try:
                data = os.read(master, 256)
            except OSError:
                return
            for f in parser.feed(data):
                if protocol is not None and f.command == p.IDENTIFY:
                    reply = bytes([p.IDENTITY, protocol, 9, 9, 1, 12]) + (7).to_bytes(4, "little")
                    os.write(master, p.frame(f.seq, reply))

    threading.Thread(target=respond, daemon=True).start()
    return os.ttyname(slave), stop, (master, slave)


def test_status_is_the_firmware_s_report_and_a_closed_port_is_lost(firmware) -> None:
    path, _ = firmware
    bus = LinkBus(path)
    with pytest.raises(OutputLost, match="the port is closed"):
        bus.status()  # never opened
    bus.open()
    bus.handshake()
    status = bus.status()
    assert isinstance(status, p.StatusReport) and status.good >= 1  # the IDENTIFY, at least
    bus.close()
    with pytest.raises(OutputLost, match="the port is closed"):
        bus.targets([3000])


def test_a_wrong_protocol_and_a_mute_port_are_explained() -> None:
    for protocol, message in (
        (2, "speaks link protocol 2"),
        (None, "no answer from the penpuppet"),
    ):
        path, stop, fds = fake_firmware(protocol)
        try:
            with pytest.raises(OutputError, match=message):
                LinkBackend(
                    LinkBus(path), default_puppet(load_show("walk").rig, "link").channels
                ).open()
        finally:
            stop.set()
            for fd in fds:
                os.close(fd)
    assert (
        "no serial port /dev/nonexistent"
        in run_cli("play", "walk", "--output", "link:/dev/nonexistent").stderr
    )
    assert run_cli("sim", "link", "--engine", "fpga").returncode == 2


def test_bench_measures_the_link() -> None:
    result = run_cli("bench", "--only", "link", "--only", "failsafe", "--quick")
    assert result.returncode == 0, result.stderr
    figures = json.loads(result.stdout)
    assert figures["link_pty_frames_lost"] == 0 and figures["link_pty_rate_ratio"] > 0
    assert 0 < figures["failsafe_ms"] < 2000


def test_a_second_hold_after_a_wrap_is_never_taken_for_a_resend(tmp_path) -> None:
    # found by a host written from PROTOCOL.md alone: sixteen commands after a HOLD, a new HOLD
    # got the same seq and read as its resend: ACKed, not applied
    from penpuppet.puppet.link import firmware
    from penpuppet.puppet.link import protocol as lp
    from penpuppet.puppet.link.driver import LinkBus

    with firmware.running("native", str(tmp_path / "pulses.jsonl")) as (path, _):
        bus = LinkBus(path)
        bus.open()
        bus.handshake()
        bus.command(lp.config_channel(0, 2, 1000, 2000, 0, 1500))
        sent: list[bytes] = []
        real = bus.serial.write

        def watch(data: bytes) -> int:
            sent.append(bytes(data))
            return real(data)

        bus.serial.write = watch
        bus.command(lp.hold())
        for _ in range(15):  # the counter comes round to the HOLD's seq again
            bus.command(lp.status())
        bus.command(lp.hold())
        status = bus.command(lp.status())
        bus.close()
    parser = lp.Parser()
    frames = [f for data in sent for f in parser.feed(data)]
    holds = [f.seq for f in frames if f.payload == lp.hold()]
    assert len(holds) == 2 and holds[0] != holds[1]  # a new seq: a new command, applied
    assert status.bad == 0
