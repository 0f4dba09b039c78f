"""Feetech: the emulator, driven by the official SDK (feetech-servo-sdk), and our bus on top."""

from __future__ import annotations

import time

import numpy as np
import pytest
import serial
from hypothesis import given
from hypothesis import strategies as st

from conftest import ManualClock, run_cli, wait_for
from penpuppet.puppet import default_puppet
from penpuppet.puppet.contract import ContractChecker
from penpuppet.puppet.errors import OutputError
from penpuppet.puppet.feetech import parse_spec
from penpuppet.puppet.feetech import protocol as p
from penpuppet.puppet.feetech.backend import FeetechBackend
from penpuppet.puppet.feetech.bus import FeetechBus
from penpuppet.puppet.feetech.contract import check_feetech
from penpuppet.puppet.feetech.sim import Faults, FeetechEmulator, parse_ids
from penpuppet.puppet.feetech.tables import SCS0009, STS3215, from_sign_magnitude, sign_magnitude
from penpuppet.puppet.output import PuppetOutput
from penpuppet.show.files import load_show
from penpuppet.stage.status import describe

sdk = pytest.importorskip("scservo_sdk")


@pytest.fixture
def bus():
    with FeetechEmulator(range(1, 7)) as emu:
        port = sdk.PortHandler(emu.path)
        assert port.openPort() and port.setBaudRate(1_000_000)
        yield emu, port, sdk.PacketHandler(0)
        port.closePort()


# -- the wire -------------------------------------------------------------------------------------


def test_packets_are_byte_exact() -> None:
    # PING servo 1, and the status packet of a read of two bytes (from the protocol manual)
    assert p.packet(1, p.PING) == bytes([0xFF, 0xFF, 0x01, 0x02, 0x01, 0xFB])
    assert p.packet(1, p.READ, [0x38, 0x02]) == bytes(
        [0xFF, 0xFF, 0x01, 0x04, 0x02, 0x38, 0x02, 0xBE]
    )
    assert sign_magnitude(-5) == 0x8005 and from_sign_magnitude(0x8005) == -5


@given(
    st.lists(
        st.one_of(
            st.tuples(
                st.just("packet"),
                st.integers(0, 253),
                st.sampled_from(sorted(p.INSTRUCTIONS)),
                st.binary(max_size=20),
            ),
            st.tuples(
                st.just("garbage"),
                st.binary(min_size=1, max_size=12).filter(lambda b: 0xFF not in b),
            ),
        )
    ),
    st.integers(1, 7),
)
def test_the_parser_finds_every_packet_among_garbage(items, chunk) -> None:
    stream, want = b"", []
    for item in items:
        if item[0] == "packet":
            _, ident, code, params = item
            stream += p.packet(ident, code, params)
            want.append((ident, code, params))
        else:
            stream += item[1]
    parser = p.Parser()
    got = []
    for k in range(0, len(stream), chunk):  # in pieces, as a serial port delivers
        got += [(x.ident, x.code, x.params) for x in parser.feed(stream[k : k + chunk])]
    assert got == want


def test_a_corrupt_packet_is_dropped_and_the_next_one_found() -> None:
    bad = bytearray(p.packet(3, p.WRITE, [42, 0, 8]))
    bad[-1] ^= 0x55
    parser = p.Parser()
    got = list(parser.feed(bytes(bad) + p.packet(4, p.PING)))
    assert [(x.ident, x.code) for x in got] == [(4, p.PING)] and parser.dropped == 1


# -- the emulator under the official SDK ----------------------------------------------------------


def test_ping_and_a_missing_servo(bus) -> None:
    _emu, port, ph = bus
    for ident in range(1, 7):
        model, result, error = ph.ping(port, ident)
        assert (model, result, error) == (777, sdk.COMM_SUCCESS, 0)
    _, result, _ = ph.ping(port, 9)
    assert result == sdk.COMM_RX_TIMEOUT


def test_read_write_lock_and_limits(bus) -> None:
    _emu, port, ph = bus
    assert ph.read2ByteTxRx(port, 2, 56) == (2048, sdk.COMM_SUCCESS, 0)
    # EEPROM is locked: the limit does not take
    assert ph.write2ByteTxRx(port, 2, 9, 1500)[0] == sdk.COMM_SUCCESS
    assert ph.read2ByteTxRx(port, 2, 9)[0] == 0
    ph.write1ByteTxRx(port, 2, 55, 0)  # unlock
    ph.write2ByteTxRx(port, 2, 9, 1500)
    ph.write2ByteTxRx(port, 2, 11, 2500)
    ph.write1ByteTxRx(port, 2, 55, 1)
    assert ph.read2ByteTxRx(port, 2, 9)[0] == 1500 and ph.read2ByteTxRx(port, 2, 11)[0] == 2500
    # the limits clamp goals
    ph.write2ByteTxRx(port, 2, 42, 3900)
    assert ph.read2ByteTxRx(port, 2, 42)[0] == 2500
    # read-only registers stay
    ph.write2ByteTxRx(port, 2, 3, 1)
    assert ph.read2ByteTxRx(port, 2, 3)[0] == 777


def test_motion_follows_speed_torque_and_hands(bus) -> None:
    emu, port, ph = bus
    ph.write1ByteTxRx(port, 1, 40, 1)
    ph.write2ByteTxRx(port, 1, 46, 1000)  # 1000 steps a second
    ph.write2ByteTxRx(port, 1, 42, 2548)
    time.sleep(0.2)
    pos = ph.read2ByteTxRx(port, 1, 56)[0]
    assert 2048 < pos < 2548  # on its way, not there yet
    assert wait_for(lambda: ph.read2ByteTxRx(port, 1, 56)[0] == 2548, 3.0)
    emu.move_by_hand(1, 100)  # torque on: the horn does not give
    assert emu.present(1) == 2548
    ph.write1ByteTxRx(port, 1, 40, 0)
    emu.move_by_hand(1, 300)
    assert ph.read2ByteTxRx(port, 1, 56)[0] == 300


def test_sync_write_sync_read_reg_write_and_action(bus) -> None:
    emu, port, ph = bus
    group = sdk.GroupSyncWrite(port, ph, 42, 2)
    for ident in range(1, 7):
        group.addParam(ident, [sdk.SCS_LOBYTE(2000 + ident), sdk.SCS_HIBYTE(2000 + ident)])
    assert group.txPacket() == sdk.COMM_SUCCESS
    assert wait_for(lambda: all(emu.goal(i) == 2000 + i for i in range(1, 7)))
    reader = sdk.GroupSyncRead(port, ph, 42, 2)
    for ident in range(1, 7):
        reader.addParam(ident)
    assert reader.txRxPacket() == sdk.COMM_SUCCESS
    assert [reader.getData(i, 42, 2) for i in range(1, 7)] == [2001, 2002, 2003, 2004, 2005, 2006]
    assert ph.regWriteTxRx(port, 3, 42, 2, [0x10, 0x07])[0] == sdk.COMM_SUCCESS
    assert emu.goal(3) == 2003  # buffered
    ph.action(port, 3)
    assert wait_for(lambda: emu.goal(3) == 0x0710)


def test_status_return_level_broadcast_and_no_echo(bus) -> None:
    emu, port, ph = bus
    ph.write1ByteTxRx(port, 4, 8, 1)  # EEPROM, locked: no effect
    assert ph.read1ByteTxRx(port, 4, 8)[0] == 2
    ph.write1ByteTxRx(port, 4, 55, 0)
    ph.write1ByteTxRx(port, 4, 8, 1)  # now: answer PING and READ only
    assert ph.write1ByteTxRx(port, 4, 40, 1)[0] == sdk.COMM_RX_TIMEOUT
    assert ph.read1ByteTxRx(port, 4, 40) == (1, sdk.COMM_SUCCESS, 0)
    ph.write1ByteTxOnly(port, 0xFE, 40, 0)  # broadcast: every servo, no reply
    time.sleep(0.05)
    assert port.readPort(100) == b""  # nothing comes back, not even an echo
    assert all(emu.servo(i).get("torque_enable") == 0 for i in range(1, 7))


def test_bad_checksums_and_garbage_are_ignored_and_the_port_reopens(bus) -> None:
    emu, port, ph = bus
    raw = serial.Serial(emu.path, 1_000_000, timeout=0.2)
    bad = bytearray(p.packet(1, p.WRITE, [42, 0x00, 0x04]))
    bad[-1] ^= 1
    raw.write(bytes(bad) + b"\x13\x37\xff\x00" + p.packet(2, p.PING))
    reply = raw.read(6)
    assert reply == p.packet(2, 0)  # the ping after the junk was answered; the bad write not
    assert emu.goal(1) == 2048
    raw.close()
    assert port.setBaudRate(1_000_000) and port.setBaudRate(1_000_000)  # the SDK reopens
    assert ph.ping(port, 5)[1] == sdk.COMM_SUCCESS


def test_faults_drop_corrupt_and_silence() -> None:
    with FeetechEmulator([1, 2], faults=Faults.parse("silent=2,drop=1.0")) as emu:
        port = sdk.PortHandler(emu.path)
        port.openPort()
        ph = sdk.PacketHandler(0)
        assert ph.ping(port, 1)[1] == sdk.COMM_RX_TIMEOUT
        emu.faults.drop = 0.0
        assert ph.ping(port, 1)[1] == sdk.COMM_SUCCESS
        assert ph.ping(port, 2)[1] == sdk.COMM_RX_TIMEOUT
        emu.faults.corrupt = 1.0
        results = {ph.ping(port, 1)[1] for _ in range(10)}
        assert results <= {sdk.COMM_RX_CORRUPT, sdk.COMM_RX_TIMEOUT, sdk.COMM_SUCCESS}
        assert results != {sdk.COMM_SUCCESS}
        port.closePort()
    with pytest.raises(ValueError, match="unknown fault"):
        Faults.parse("melt=1")
    assert parse_ids("1-3,7") == [1, 2, 3, 7]


def test_scs_is_big_endian_and_has_no_sync_read() -> None:
    with FeetechEmulator([1, 2], model="scs0009") as emu:
        bus = FeetechBus(emu.path, model=SCS0009)
        bus.open()
        bus.check([1, 2])
        assert bus.read(1, "present_position") == 512
        bus.set_torque([1], True)
        bus.sync_write("goal_position", {1: 700})
        assert wait_for(lambda: emu.goal(1) == 700)
        assert emu.servo(1).regs[42:44] == bytes([0x02, 0xBC])  # high byte first
        assert bus.sync_read("goal_position", [1, 2]) == {1: 700, 2: 512}
        bus.close()


# -- our bus and the puppet output ----------------------------------------------------------------


def test_a_bus_not_yet_open_says_so_and_an_unanswered_write_lands() -> None:
    with pytest.raises(OutputError, match="the bus is not open"):
        FeetechBus("/dev/nonexistent").read_position(1)
    with FeetechEmulator([1, 2]) as emu:
        bus = FeetechBus(emu.path)
        bus.open()
        bus.set_torque([1, 2], True)
        bus.write_unanswered(2, "torque_enable", 0)  # a lost reply's last try: none asked for
        assert wait_for(lambda: emu.servo(2).get("torque_enable") == 0)
        assert emu.servo(1).get("torque_enable") == 1
        bus.close()


def test_connect_checks_every_servo_and_its_model() -> None:
    with FeetechEmulator(range(1, 7)) as emu:
        backend = FeetechBackend(FeetechBus(emu.path, retries=0), range(1, 9))
        with pytest.raises(OutputError, match="servo 7 does not answer; servo 8 does not answer"):
            backend.open()
    with (
        FeetechEmulator([1], model="scs0009") as emu,
        pytest.raises(
            OutputError,
            match=r"servo 1 is scs0009 \(model 1284, read as 1029\), the puppet expects sts3215",
        ),
    ):
        FeetechBackend(FeetechBus(emu.path, retries=0), [1]).open()
    with pytest.raises(OutputError, match="no serial port /dev/nonexistent"):
        FeetechBus("/dev/nonexistent").open()
    assert parse_spec("feetech:/dev/ttyUSB0@115200") == ("/dev/ttyUSB0", 115200)
    with pytest.raises(ValueError, match="one of"):
        parse_spec("feetech:/dev/ttyUSB0@12345")


def test_the_walk_moves_the_servos_in_step_within_one_position_step() -> None:
    show = load_show("walk")
    puppet = default_puppet(show.rig, "feetech")
    ids = [c.address for c in puppet.channels]
    with FeetechEmulator(ids) as emu:
        # one servo was left elsewhere: the soft start begins from where it really is
        servo = emu.servo(5)
        servo.move_by_hand(1500)
        clock = ManualClock()
        out = PuppetOutput(
            show.rig, puppet, FeetechBackend(FeetechBus(emu.path), ids), clock=clock, threaded=False
        ).start()
        assert out.last_command[4] == 1500
        frames = int(show.duration / out.period)
        for k in range(frames + 1):
            clock.now = k * out.period
            out.send(show.composer.pose_at(clock.now), clock.now)
            cmd = out.tick(clock.now)
            want = np.clip(np.rint(cmd), 0, 4095).astype(int)
            assert wait_for(lambda want=want: [emu.goal(i) for i in ids] == want.tolist())
            # within one step of what the calibration asks for, once the soft start is over
            if k % 50 == 0 and not out.safety.soft:
                exact = puppet.units_for(show.rig, show.composer.pose_at(clock.now))
                lagging = np.abs(cmd - np.clip(exact, puppet.minimum, puppet.maximum))
                assert (np.abs(want - cmd) <= 0.5).all() and lagging.max() < 200
        out.stop()
        assert wait_for(lambda: all(emu.servo(i).get("torque_enable") == 0 for i in ids))


def test_the_port_vanishing_mid_show_is_reported_once_and_left_lost(tmp_path) -> None:
    show = load_show("walk")
    puppet = default_puppet(show.rig, "feetech")
    ids = [c.address for c in puppet.channels]
    emu = FeetechEmulator(ids).start()
    # the adapter's device node, as udev makes one: pulling the adapter out removes it (a pty's
    # own number may go to another process's pty at once, servos and all, on a shared machine)
    adapter = tmp_path / "ttyUSB0"
    adapter.symlink_to(emu.path)
    lines: list[str] = []
    backend = FeetechBackend(FeetechBus(str(adapter)), ids, puppet.channels)
    out = PuppetOutput(show.rig, puppet, backend, report=lines.append).start()
    assert wait_for(lambda: out.frames > 10 and out.lost_since is None)
    said = len(lines)  # (a loaded machine may starve the emulator past the heartbeat before)
    adapter.unlink()
    emu.stop()  # the adapter is pulled out
    for _ in range(50):
        if out.lost_since is not None:
            break
        out.send(show.composer.pose_at(1.0))
        time.sleep(0.02)
    assert out.lost_since is not None and "lost: " in describe(out.figures()), describe(
        out.figures()
    )
    time.sleep(0.6)  # a reconnection is tried, and fails: the port is gone
    out.stop()
    # a send failing on the dead port, or the heartbeat's silence, whichever the loop met first
    assert out.lost and ("cannot send" in out.lost or "no servo answers" in out.lost), out.lost
    after = lines[said:]
    assert len([x for x in after if "output lost" in x]) == 1, lines  # said once
    assert not any("reconnected" in x for x in after), lines  # and left lost: the port is gone


def test_garbage_on_the_line_leaves_the_show_running() -> None:
    show = load_show("walk")
    puppet = default_puppet(show.rig, "feetech")
    ids = [c.address for c in puppet.channels]
    with FeetechEmulator(ids, faults=Faults.parse("garbage=0.5,corrupt=0.2,seed=4")) as emu:
        out = PuppetOutput(
            show.rig, puppet, FeetechBackend(FeetechBus(emu.path, retries=5), ids)
        ).start()
        for k in range(30):
            out.send(show.composer.pose_at(k / 30))
            time.sleep(0.01)
        assert not out.stopped, describe(out.figures())
        assert (out.last_command >= puppet.minimum).all() and (
            out.last_command <= puppet.maximum
        ).all()
        out.stop()


def test_sim_scan_and_play_from_the_command_line() -> None:
    import subprocess
    import sys

    proc = subprocess.Popen(
        [sys.executable, "-m", "penpuppet", "sim", "feetech", "--ids", "1-12"],
        stdout=subprocess.PIPE,
        stderr=subprocess.DEVNULL,
        text=True,
    )
    try:
        first = proc.stdout.readline().strip()
        assert first.startswith("pty: /dev/")
        path = first.split(" ", 1)[1]
        scan = run_cli("scan", f"feetech:{path}", "--ids", "0-14")
        assert scan.returncode == 0, scan.stderr
        lines = [line.split() for line in scan.stdout.splitlines()[1:]]
        assert [int(x[0]) for x in lines] == list(range(1, 13))
        assert all(x[1] == "sts3215" and x[2] == "2048" for x in lines)
        played = run_cli("play", "walk", "--output", f"feetech:{path}", "--speed", "8")
        assert played.returncode == 0, played.stderr
        assert "; feetech " in played.stderr and "12 channels" in played.stderr, played.stderr
    finally:
        proc.terminate()
        proc.wait(timeout=5)
    missing = run_cli("play", "walk", "--output", "feetech:/dev/nonexistent")
    assert missing.returncode == 1 and "no serial port /dev/nonexistent" in missing.stderr
    assert "Traceback" not in missing.stderr


def test_telemetry_reads_position_load_voltage_and_temperature() -> None:
    for model in (STS3215, SCS0009):
        with FeetechEmulator([1, 2], model=model.name) as emu:
            emu.servo(2).regs[63] = 44  # a warm servo
            bus = FeetechBus(emu.path, model=model)
            bus.open()
            got = bus.telemetry([1, 2])
            assert got[1]["position"] == model.centre and got[1]["voltage"] == 12.0
            assert got[2]["temperature"] == 44.0 and got[1]["load"] == 0.0
            bus.close()
    show = load_show("walk")
    puppet = default_puppet(show.rig, "feetech")
    ids = [c.address for c in puppet.channels]
    with FeetechEmulator(ids) as emu:
        clock = ManualClock()
        backend = FeetechBackend(FeetechBus(emu.path), ids)
        out = PuppetOutput(
            show.rig, puppet, backend, clock=clock, threaded=False, telemetry_every=5
        ).start()
        for k in range(10):
            clock.now = k * out.period
            out.tick(clock.now)
        assert "hottest 31 C, lowest 12.0 V" in describe(out.figures())
        out.stop()


def test_dropped_replies_mid_show_leave_it_running() -> None:
    show = load_show("walk")
    puppet = default_puppet(show.rig, "feetech")
    ids = [c.address for c in puppet.channels]
    # (every reply dropped is a silent bus, a lost output: see test_feetech_faults.py)
    with FeetechEmulator(ids, faults=Faults.parse("seed=1")) as emu:
        clock = ManualClock()
        bus = FeetechBus(emu.path, retries=0)
        out = PuppetOutput(
            show.rig,
            puppet,
            FeetechBackend(bus, ids, clock=clock),
            clock=clock,
            threaded=False,
            telemetry_every=2,
        ).start()
        emu.faults.drop = 0.3  # from now on almost one reply in three is lost
        for k in range(20):
            clock.now = k * out.period
            out.send(show.composer.pose_at(clock.now), clock.now)
            cmd = out.tick(clock.now)
            assert (cmd >= puppet.minimum).all() and (cmd <= puppet.maximum).all()
        assert not out.stopped and out.losses == 0, out.reported
        assert out.telemetry_missed >= 8  # a sync read of 12 servos rarely survives
        assert f"telemetry missed {out.telemetry_missed}x" in describe(out.figures())
        emu.faults.drop = 0.0
        want = np.clip(np.rint(out.last_command), 0, 4095).astype(int).tolist()
        assert wait_for(lambda: [emu.goal(i) for i in ids] == want)  # goals still arrive
        out.stop()


# -- starting from out of range (issue 12) --------------------------------------------------------


def walk_on_feetech():
    show = load_show("walk")
    puppet = default_puppet(show.rig, "feetech")
    return show, puppet, [c.address for c in puppet.channels]


def test_a_servo_outside_its_range_comes_in_at_the_soft_start_speed_then_follows() -> None:
    show, puppet, ids = walk_on_feetech()
    with FeetechEmulator(ids, record=True, time_scale=4.0) as emu:
        emu.move_by_hand(5, 100)  # the range is 1024..3072: 924 steps below it
        emu.move_by_hand(7, 3900)
        present = [emu.present(i) for i in ids]
        lines: list[str] = []
        clock = ManualClock()
        backend = FeetechBackend(FeetechBus(emu.path), ids, puppet.channels)
        out = PuppetOutput(
            show.rig, puppet, backend, clock=clock, threaded=False, report=lines.append
        ).start()
        # both were brought to their range's edge, by the servos' own speed registers
        assert abs(emu.present(5) - 1024) <= backend.margin
        assert abs(emu.present(7) - 3072) <= backend.margin
        assert out.last_command[4] >= 1024 and out.last_command[6] <= 3072
        servo = emu.servo(5)
        assert servo.get("goal_speed") == 2400 and servo.get("acceleration") == 120
        assert any("servo 5 was at 100, outside its range 1024..3072" in x for x in lines)
        for k in range(200):
            clock.now = k * out.period
            out.send(show.composer.pose_at(clock.now), clock.now)
            out.tick(clock.now)
        out.stop()
        assert wait_for(lambda: len(emu.log) >= 3 and emu.log[-1].code == p.WRITE)
        packets = list(emu.log)
    # on the wire: no goal outside the range, no step beyond the limits, and the two far
    # goals sent only while the servo's goal speed was the soft start's 600 steps/s
    checker = ContractChecker.for_puppet(puppet, out.period, 1.0)
    check_feetech(checker, packets, "sts3215", present)
    assert checker.violations == [] and checker.commands > 200 * len(ids)
    first = next(pk for pk in packets if pk.code == p.SYNC_WRITE)
    assert first.params[:2] == bytes([41, 7])  # acceleration, goal, time, speed in one
    block = dict(
        (pk[0], pk[1:]) for pk in (first.params[2 + 8 * k : 10 + 8 * k] for k in range(12))
    )
    assert block[5] == bytes([120, 0x00, 0x04, 0, 0, 0x58, 0x02])  # 120, 1024, 0, 600


def test_the_old_start_would_break_the_contract_on_the_wire() -> None:
    # the checker is not blind: a goal stepped to the edge at full speed is what it finds
    _, puppet, _ = walk_on_feetech()
    checker = ContractChecker.for_puppet(puppet, 0.01, 1.0)
    jump = [p.Packet(p.BROADCAST, p.SYNC_WRITE, bytes([42, 2, 5, 0x00, 0x04]))]
    check_feetech(checker, jump, "sts3215", [2048.0] * 4 + [100.0] + [2048.0] * 7)
    assert {v.channel for v in checker.violations} == {5}
    assert "a step of +924.00 where 24.00 is allowed" in str(checker.violations[0])


def test_a_blocked_servo_outside_its_range_refuses_the_start_and_says_where() -> None:
    show, puppet, ids = walk_on_feetech()
    with FeetechEmulator(ids, faults=Faults.parse("stuck=5"), time_scale=8.0) as emu:
        emu.move_by_hand(5, 100)
        backend = FeetechBackend(FeetechBus(emu.path), ids, puppet.channels)
        with pytest.raises(
            OutputError, match=r"servo 5 is at 100, outside its range 1024\.\.3072, and did not"
        ):
            PuppetOutput(show.rig, puppet, backend, threaded=False).start()
        assert all(emu.servo(i).get("torque_enable") == 0 for i in ids)  # left safe


def test_read_back_that_disagrees_with_the_goal_is_reported() -> None:
    from penpuppet.rig import Pose

    show, puppet, ids = walk_on_feetech()
    values = show.rig.rest.values.copy()
    values[puppet.drive_index(show.rig)[2:4]] += np.radians(30)  # servos 3 and 4 turn 30 degrees
    pose = Pose(values)
    with FeetechEmulator(ids) as emu:
        lines: list[str] = []
        clock = ManualClock()
        backend = FeetechBackend(FeetechBus(emu.path), ids, puppet.channels)
        out = PuppetOutput(
            show.rig,
            puppet,
            backend,
            clock=clock,
            threaded=False,
            telemetry_every=10,
            report=lines.append,
        ).start()
        emu.faults.stuck = {3}  # something blocks servo 3's horn
        for k in range(300):
            clock.now = k * out.period
            out.send(pose, clock.now)
            out.tick(clock.now)
            if k == 200:
                time.sleep(0.3)  # the servos catch up with the host's ticks
        out.stop()
    # the host ticks faster than the clock here, so a moving servo may lag for a while;
    # the one that cannot move is reported, and stays reported, the others not
    assert [x for x in lines if x.startswith("feetech: servo 3 is at 2048, commanded")], lines
    assert "stalled, blocked or moved by hand" in " ".join(lines)
    assert backend.disagreeing == {3: (2048, 2389)}
    assert describe(out.figures()).endswith("servo 3 at 2048 commanded 2389")


def test_a_scan_knows_both_families_in_either_byte_order_and_waits_briefly() -> None:
    from penpuppet.puppet.feetech.scan import model_of, scan_bus

    for model in (STS3215, SCS0009):
        swapped = ((model.number & 0xFF) << 8) | (model.number >> 8)
        assert model_of(model.number) is model and model_of(swapped) is model
    assert model_of(0x1234) is None
    bus = scan_bus("/dev/null", 500_000, "scs0009")
    assert bus.model is SCS0009 and bus.baud == 500_000
    assert bus.retries == 2 and bus.reply_ms == 5.0  # not the SDK's 34 ms an absent ID


def test_torque_off_reaches_every_servo_past_a_silent_one() -> None:
    """The safe state: one servo that stopped answering must not leave the others holding
    (the emulator's silent servo obeys but never replies, as one with a broken reply line)."""
    with FeetechEmulator([1, 2, 3]) as emu:
        bus = FeetechBus(emu.path, retries=0)
        bus.open()
        bus.set_torque([1, 2, 3], True)
        emu.faults.silent.add(2)
        with pytest.raises(OutputError, match="servo 2") as raised:
            bus.set_torque([1, 2, 3], False)
        assert "servo 1" not in str(raised.value) and "servo 3" not in str(raised.value)
        assert wait_for(lambda: emu.servo(3).get("torque_enable") == 0)
        assert emu.servo(1).get("torque_enable") == 0
        with pytest.raises(OutputError, match="servo 2"):
            bus.set_torque([1, 2, 3], True)  # torque on stops at the first failure
        bus.close()


def test_the_safe_states_broadcast_arrives_though_the_bus_closes_at_once() -> None:
    with FeetechEmulator([1, 2, 3]) as emu:
        for _ in range(5):
            bus = FeetechBus(emu.path, retries=0)
            bus.open()
            bus.set_torque([1, 2, 3], True)
            FeetechBackend(bus, [1, 2, 3]).stop()
            bus.close()
            assert wait_for(lambda: all(emu.servo(i).get("torque_enable") == 0 for i in (1, 2, 3)))
