"""Feetech faults are loud (issue 12): hardware error bits, a silent bus, scan on a lossy bus.

The emulator raises the faults; the official SDK (feetech-servo-sdk) is the client where it fits,
and our bus and output loop run on an injected clock, so nothing here measures wall-clock time.
"""

from __future__ import annotations

import subprocess
import sys

import pytest

from conftest import ManualClock, run_cli, wait_for
from penpuppet.puppet import default_puppet
from penpuppet.puppet.feetech import protocol as p
from penpuppet.puppet.feetech.backend import FeetechBackend
from penpuppet.puppet.feetech.bus import FeetechBus
from penpuppet.puppet.feetech.sim import Faults, FeetechEmulator
from penpuppet.puppet.output import PuppetOutput
from penpuppet.show.files import load_show
from penpuppet.stage.status import describe

sdk = pytest.importorskip("scservo_sdk")


def walk_output(emu: FeetechEmulator, lines: list[str], clock: ManualClock, **kw):
    show = load_show("walk")
    puppet = default_puppet(show.rig, "feetech")
    ids = [c.address for c in puppet.channels]
    backend = FeetechBackend(FeetechBus(emu.path), ids, puppet.channels, clock=clock)
    out = PuppetOutput(
        show.rig, puppet, backend, clock=clock, threaded=False, report=lines.append, **kw
    ).start()
    return show, ids, backend, out


def play_frames(out: PuppetOutput, show, clock: ManualClock, frames: int) -> None:
    for _ in range(frames):
        clock.now += out.period
        out.send(show.composer.pose_at(clock.now % show.duration), clock.now)
        out.tick(clock.now)


WALK_IDS = list(range(1, 13))


# -- hardware error bits -----------------------------------------------------------------------


def test_every_bit_of_the_error_byte_has_a_name() -> None:
    assert p.error_names(0) == []
    assert p.error_names(0x24) == ["overheat", "overload"]
    assert p.error_names(0x7F) == [
        "voltage",
        "angle sensor",
        "overheat",
        "over-current",
        "error bit 4",
        "overload",
        "error bit 6",
    ]
    assert p.SAFE_STATE_BITS & 0x04 and p.SAFE_STATE_BITS & 0x20  # overheat, overload
    assert not p.SAFE_STATE_BITS & 0x01  # a low voltage is said, the servo keeps playing


def test_the_emulator_raises_error_bits_the_official_sdk_reads() -> None:
    with FeetechEmulator([1, 2], faults=Faults.parse("error=2:0x24")) as emu:
        port = sdk.PortHandler(emu.path)
        assert port.openPort() and port.setBaudRate(1_000_000)
        ph = sdk.PacketHandler(0)
        assert ph.ping(port, 1) == (777, sdk.COMM_SUCCESS, 0)
        assert ph.ping(port, 2) == (777, sdk.COMM_SUCCESS, 0x24)
        assert ph.read2ByteTxRx(port, 2, 56) == (2048, sdk.COMM_SUCCESS, 0x24)
        port.closePort()


def test_overheat_puts_that_servo_in_its_safe_state_said_once_the_others_play_on() -> None:
    with FeetechEmulator(WALK_IDS) as emu:
        lines: list[str] = []
        clock = ManualClock()
        show, ids, _backend, out = walk_output(emu, lines, clock, telemetry_every=0)
        play_frames(out, show, clock, 20)
        assert not [x for x in lines if "reports" in x]
        emu.faults.errors = {3: 0x24, 5: 0x01}  # servo 3 overheats and overloads, 5 low voltage
        play_frames(out, show, clock, 30)  # every servo's status is read in 12 frames or fewer
        three = [x for x in lines if "servo 3 reports" in x]
        five = [x for x in lines if "servo 5 reports" in x]
        assert len(three) == 1 and len(five) == 1, lines  # once, not every frame
        assert "servo 3 reports overheat, overload: put in its safe state (torque off)" in three[0]
        assert "servo 5 reports voltage" in five[0] and "safe state" not in five[0]
        assert wait_for(lambda: emu.servo(3).get("torque_enable") == 0)
        assert all(emu.servo(i).get("torque_enable") == 1 for i in ids if i != 3)
        status = describe(out.figures())
        assert "servo 3: overheat, overload (safe state)" in status, status
        assert "servo 5: voltage" in status, status
        # servo 3 gets no more goals; the others keep following the walk
        goals = {i: emu.goal(i) for i in ids}
        emu.faults.errors = {5: 0x01}  # a cooled servo stays off until the next start
        play_frames(out, show, clock, 40)
        assert wait_for(lambda: sum(emu.goal(i) != goals[i] for i in ids) >= 6)
        assert emu.goal(3) == goals[3] and emu.servo(3).get("torque_enable") == 0
        assert not out.stopped and out.lost_since is None
        assert [x for x in lines if "servo 3 reports" in x][1:] == [
            "feetech: servo 3 reports no error now (was overheat, overload); "
            "it stays in its safe state until the next start"
        ], lines
        out.stop()
    assert out.lost is not None and "servo 3" in out.lost and "safe state" in out.lost


def test_a_servo_overheated_at_the_start_is_left_off_and_the_rest_start() -> None:
    with FeetechEmulator(WALK_IDS, faults=Faults.parse("error=4:0x04")) as emu:
        lines: list[str] = []
        clock = ManualClock()
        show, ids, _backend, out = walk_output(emu, lines, clock)
        assert [x for x in lines if "servo 4" in x and "safe state" in x], lines
        assert emu.servo(4).get("torque_enable") == 0
        assert all(emu.servo(i).get("torque_enable") == 1 for i in ids if i != 4)
        play_frames(out, show, clock, 5)
        out.stop()
    assert "servo 4" in (out.lost or "")


def sim_feetech(*faults: str) -> tuple[subprocess.Popen[str], str]:
    extra = ["--faults", ",".join(faults)] if faults else []
    proc = subprocess.Popen(
        [sys.executable, "-m", "penpuppet", "sim", "feetech", "--ids", "1-12", *extra],
        stdout=subprocess.PIPE,
        stderr=subprocess.DEVNULL,
        text=True,
    )
    assert proc.stdout is not None
    first = proc.stdout.readline().strip()
    assert first.startswith("pty: /dev/"), first
    return proc, first.split(" ", 1)[1]


def test_play_exits_1_when_a_servo_was_put_in_its_safe_state() -> None:
    proc, path = sim_feetech("error=7:0x20")
    try:
        played = run_cli("play", "walk", "--output", f"feetech:{path}", "--speed", "8")
    finally:
        proc.terminate()
        proc.wait(timeout=5)
    assert played.returncode == 1, played.stderr
    said = [x for x in played.stderr.splitlines() if "servo 7 reports overload" in x]
    assert len(said) == 1, played.stderr  # once, however long it lasts
    assert "servo 7: overload (safe state)" in played.stderr  # the status line names it
    assert "Traceback" not in played.stderr
    assert "servo 7" in played.stderr.strip().splitlines()[-1]


# -- a silent bus --------------------------------------------------------------------------------


@pytest.mark.parametrize("rate", [50.0, 100.0])
def test_a_silent_bus_is_a_lost_output_found_within_100_ms_then_reconnected(rate: float) -> None:
    with FeetechEmulator(WALK_IDS) as emu:
        lines: list[str] = []
        clock = ManualClock()
        show, ids, _backend, out = walk_output(emu, lines, clock, telemetry_every=0, rate_hz=rate)
        play_frames(out, show, clock, 10)
        heard_at = clock.now  # the last frame a servo answered
        emu.faults.silent = set(ids)  # the servos' power fails
        for _ in range(20):
            play_frames(out, show, clock, 1)
            if out.lost_since is not None:
                break
        assert out.lost_since is not None, describe(out.figures())
        assert out.lost_since - heard_at <= 0.1 + 1e-9  # within 100 ms at the output rate
        assert "no servo answers" in (out.lost_reason or "") and "lost: " in describe(out.figures())
        # reconnection attempts while it stays silent: it stays lost, said once
        play_frames(out, show, clock, round(1.2 * rate))  # 1.2 s: two attempts
        assert out.lost_since is not None and out.recoveries == 0
        emu.faults.silent = set()  # the power is back
        goals = {i: emu.goal(i) for i in ids}
        play_frames(out, show, clock, round(0.6 * rate))
        assert out.recoveries == 1 and out.lost_since is None, describe(out.figures())
        assert len([x for x in lines if "output lost" in x]) == 1, lines
        assert len([x for x in lines if "reconnected after" in x]) == 1, lines
        assert wait_for(lambda: sum(emu.goal(i) != goals[i] for i in ids) >= 6)  # playing
        out.stop()
    assert out.lost is None  # it came back: play exits 0


def test_a_bus_that_never_comes_back_or_whose_pty_closes_fails_the_run() -> None:
    with FeetechEmulator(WALK_IDS) as emu:
        lines: list[str] = []
        clock = ManualClock()
        show, ids, _backend, out = walk_output(emu, lines, clock, telemetry_every=0)
        play_frames(out, show, clock, 5)
        emu.faults.silent = set(ids)
        play_frames(out, show, clock, 30)
        out.stop()
    assert out.lost is not None and "no servo answers" in out.lost  # play exits 1
    emu = FeetechEmulator(WALK_IDS).start()
    lines = []
    clock = ManualClock()
    show, ids, _backend, out = walk_output(emu, lines, clock, telemetry_every=0)
    play_frames(out, show, clock, 5)
    emu.stop()  # the emulator's pty closes: the adapter is pulled out
    play_frames(out, show, clock, 1)
    assert out.lost_since == clock.now, describe(out.figures())  # found on the first frame after
    play_frames(out, show, clock, 30)  # a reconnection is tried, and fails
    out.stop()
    assert out.lost is not None and len([x for x in lines if "output lost" in x]) == 1


# -- scan on a lossy bus -------------------------------------------------------------------------


def test_scan_finds_every_servo_through_dropped_replies_and_speaks_our_words() -> None:
    with FeetechEmulator(WALK_IDS, faults=Faults.parse("drop=0.1,seed=7"), record=True) as emu:
        scan = run_cli("scan", f"feetech:{emu.path}", "--ids", "0-14")
        assert emu.log is not None
        pings = [pk.ident for pk in emu.log if pk.code == p.PING]
        asked = [pk.ident for pk in emu.log if pk.ident in WALK_IDS]
    assert scan.returncode == 0, scan.stderr
    rows = [line.split() for line in scan.stdout.splitlines()[1:]]
    assert [int(r[0]) for r in rows] == WALK_IDS, scan.stdout
    assert all(r[1] == "sts3215" and r[2] == "2048" for r in rows), scan.stdout
    assert "12 servo(s)" in scan.stderr
    # replies were lost, and tried again: up to 3 tries a servo (the absent ones got 3 each)
    assert len(asked) > 3 * len(WALK_IDS)  # more than a PING, a READ of the model and one of
    # the status each
    assert all(pings.count(i) <= 3 for i in range(15))
    assert [pings.count(i) for i in (0, 13, 14)] == [3, 3, 3]
    said = scan.stdout + scan.stderr
    for sdk_text in ("[TxRxResult]", "[RxPacketError]", "status packet", "Traceback"):
        assert sdk_text not in said, said


def test_scan_in_the_wrong_family_names_the_right_one() -> None:
    # issue 15: an STS bus scanned as SCS suggested `--model #2307`, not a model name
    with FeetechEmulator([1, 2], "sts3215") as emu:
        scan = run_cli("scan", f"feetech:{emu.path}", "--ids", "0-3", "--model", "scs0009")
    assert scan.returncode == 0, scan.stderr
    assert "sts3215    (another family: scan with --model sts3215)" in scan.stdout, scan.stdout
    assert "#" not in scan.stdout
