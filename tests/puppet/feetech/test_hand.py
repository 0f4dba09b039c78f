"""The scripted hand of the Feetech emulator (``sim feetech --hand``): its script format, strictly
read, and how the servos feel it through the control table (present position, speed, moving,
load; a horn whose torque is on holds)."""

from __future__ import annotations

import io
import subprocess
from pathlib import Path

import pytest

from conftest import CLI, run_cli, wait_for
from penpuppet.fileio import FileProblem
from penpuppet.puppet.feetech import protocol
from penpuppet.puppet.feetech.bus import FeetechBus
from penpuppet.puppet.feetech.hand import (
    Hand,
    Move,
    Say,
    Wait,
    console,
    parse_step,
    read_script,
)
from penpuppet.puppet.feetech.sim import FeetechEmulator, Servo
from penpuppet.puppet.feetech.tables import SCS0009, STS3215


def script(tmp_path: Path, *lines: str) -> Path:
    path = tmp_path / "hand.jsonl"
    path.write_text("".join(line + "\n" for line in lines))
    return path


def test_a_script_reads_as_its_steps(tmp_path: Path) -> None:
    path = script(
        tmp_path,
        "# a comment, then a blank line",
        "",
        '{"id": 1, "to": 2000}',
        '{"id": 2, "deg": -90, "over": 1.5}',
        '{"to": {"1": 1000.5, "3": 3000}, "over": 2}',
        '{"deg": {"3": 45}}',
        '{"wait": 0.25}',
        '{"wait": "read", "id": 3}',
        '{"wait": "read", "id": 3, "reads": 1}',
        '{"wait": "torque-off"}',
        '{"wait": "torque-off", "id": 2}',
        '{"say": "done with the elbow"}',
    )
    assert read_script(path, [1, 2, 3], STS3215) == [
        Move(((1, 2000.0),), 0.0, "line 3"),
        Move(((2, 1024.0),), 1.5, "line 4"),
        Move(((1, 1000.5), (3, 3000.0)), 2.0, "line 5"),
        Move(((3, 2560.0),), 0.0, "line 6"),
        Wait(0.25, None, None, "line 7"),
        Wait(None, "read", 3, "line 8", reads=3),
        Wait(None, "read", 3, "line 9", reads=1),
        Wait(None, "torque-off", None, "line 10"),
        Wait(None, "torque-off", 2, "line 11"),
        Say("done with the elbow", "line 12"),
    ]
    # SCS: 1024 steps over 300 degrees, 512 its centre
    scs = read_script(
        script(tmp_path, '{"id": 1, "deg": -150}', '{"id": 1, "deg": 75}'), [1], SCS0009
    )
    assert scs == [Move(((1, 0.0),), 0.0, "line 1"), Move(((1, 768.0),), 0.0, "line 2")]
    with pytest.raises(
        FileProblem, match=r"deg: expected degrees -150\.\.149\.707 from the centre"
    ):
        read_script(script(tmp_path, '{"id": 1, "deg": 150}'), [1], SCS0009)


BAD = [
    ('{"id": 9, "to": 2000}', "line 1: id: expected a servo ID on the emulated bus (1-3, 7)"),
    ('{"id": true, "to": 2000}', "line 1: id: expected a servo ID on the emulated bus"),
    ('{"id": 1, "to": 4096}', "line 1: to: expected steps 0..4095, got 4096"),
    ('{"id": 1, "to": "up"}', "line 1: to: expected steps 0..4095, got 'up'"),
    ('{"id": 1, "deg": 181}', "line 1: deg: expected degrees -180..179.912 from the centre"),
    ('{"to": 100}', "line 1: a move needs the id of its servo"),
    ('{"id": 1, "to": {"2": 100}}', "line 1: id: give id with one number, or to as an object"),
    ('{"to": {}}', "line 1: to: an object that names no servo"),
    ('{"to": {"01": 100}}', "line 1: to: 01: expected a servo ID on the emulated bus"),
    ('{"to": {"2": 5000}}', "line 1: to: 2: expected steps 0..4095, got 5000"),
    ('{"id": 1, "to": 1, "over": -1}', "line 1: over: expected seconds 0..3600, got -1"),
    ('{"id": 1, "to": 1, "speed": 3}', "line 1: unknown key 'speed' (a move step takes id"),
    ('{"id": 1, "to": 1, "deg": 3}', "line 1: to and deg on one line: one step a line"),
    ('{"wait": "later"}', """line 1: wait: expected seconds, "read" or "torque-off", got"""),
    ('{"wait": "read"}', "line 1: a wait for a read needs the id of the servo read"),
    ('{"wait": "read", "id": 1, "reads": 0}', "line 1: reads: expected a count 1..1000, got 0"),
    ('{"wait": 2, "reads": 2}', "line 1: reads: only a wait for a read counts reads"),
    ('{"wait": "torque-off", "reads": 2}', "line 1: reads: only a wait for a read counts"),
    ('{"wait": 2, "id": 1}', "line 1: id: a wait of seconds holds every servo: it takes no id"),
    ('{"wait": 1e9}', "line 1: wait: expected seconds 0..3600"),
    ('{"say": ""}', "line 1: say: expected a line of text (1 to 200 characters)"),
    ('{"say": "a\\u0007b"}', "line 1: say: expected a line of text"),
    ('{"id": 1}', "line 1: expected a step: to or deg (a move), wait or say"),
    ("[1, 2]", "line 1: expected an object: a move (to or deg), a wait or a say"),
    ('{"id": 1, "to": 1', "line 1: invalid JSON: Expecting ',' delimiter"),
    ('{"id": 1, "id": 2, "to": 1}', 'line 1: duplicate key "id" in $ (a key may appear once)'),
    ('{"id": 1, "to": NaN}', "line 1: to: expected steps 0..4095, got nan"),
]


@pytest.mark.parametrize(("line", "message"), BAD)
def test_a_bad_line_is_named_with_its_file_and_number(
    tmp_path: Path, line: str, message: str
) -> None:
    path = script(tmp_path, '{"say": "fine"}', "", line.replace("line 1", ""))
    with pytest.raises(FileProblem) as e:
        read_script(path, [1, 2, 3, 7], STS3215)
    assert str(e.value).startswith(f"{path}: " + message.replace("line 1", "line 3"))


def test_a_script_that_cannot_be_run_starts_no_bus(tmp_path: Path) -> None:
    bad = script(tmp_path, '{"id": 1, "to": 2000}', '{"id": 4, "to": 2000}')
    result = run_cli("sim", "feetech", "--ids", "1-3", "--hand", str(bad))
    assert result.returncode == 1 and "pty:" not in result.stdout
    assert result.stderr == (
        f"penpuppet: {bad}: line 2: id: expected a servo ID on the emulated bus (1-3), got 4\n"
    )
    empty = script(tmp_path, "# nothing to do")
    result = run_cli("sim", "feetech", "--hand", str(empty))
    assert result.returncode == 1 and "the script holds no steps" in result.stderr
    result = run_cli("sim", "feetech", "--hand", str(tmp_path / "missing.jsonl"))
    assert result.returncode == 1 and "missing.jsonl: no such file" in result.stderr
    data = tmp_path / "binary.jsonl"
    data.write_bytes(b'{"say": "ok"}\n\xff\n')
    result = run_cli("sim", "feetech", "--hand", str(data))
    assert result.returncode == 1 and "binary.jsonl: line 2: not UTF-8 text" in result.stderr


# -- the hand on the servos, step by step (its own clock: nothing here is timed) -------------


def servos(*ids: int) -> dict[int, Servo]:
    return {i: Servo(i, STS3215) for i in ids}


def hand_of(*lines: str, more: bool = False) -> tuple[Hand, list[str]]:
    steps = [
        parse_step(line, "test", f"line {n}", [1, 2], STS3215) for n, line in enumerate(lines, 1)
    ]
    said: list[str] = []
    return Hand([s for s in steps if s], more=more, say=said.append, warn=said.append), said


def registers(servo: Servo) -> dict[str, int]:
    """What a host reads from 56: present position, speed and load (raw, sign-magnitude, as
    they go on the wire) and moving."""
    data = servo.read(56, 11)
    word = lambda at: data[at] | data[at + 1] << 8  # noqa: E731 - STS: little-endian
    return {"position": word(0), "speed": word(2), "load": word(4), "moving": data[10]}


def test_a_move_goes_in_a_straight_line_and_reads_as_a_hand_turning_the_horn() -> None:
    bus = servos(1, 2)
    hand, said = hand_of('{"to": {"1": 3048, "2": 1048}, "over": 2}', '{"say": "there"}')
    hand.tick(10.0, bus)  # the step begins
    hand.tick(11.0, bus)  # half way
    assert registers(bus[1]) == {"position": 2548, "speed": 500, "load": 0, "moving": 1}
    assert registers(bus[2]) == {"position": 1548, "speed": 0x8000 | 500, "load": 0, "moving": 1}
    for servo in bus.values():
        servo.step(0.01)  # the servo's own motion with its torque off: the hand's
    assert registers(bus[1])["speed"] == 500 and bus[1].position == 2548
    assert said == [] and not hand.done
    hand.tick(12.5, bus)  # past the end: there, and at rest
    assert registers(bus[1]) == {"position": 3048, "speed": 0, "load": 0, "moving": 0}
    assert registers(bus[2])["position"] == 1048
    assert said == ["hand: there", "hand: done"] and hand.done
    assert bus[1].get("goal_position") == 2048  # a hand moves no goal


def test_a_move_starts_from_where_the_servo_is_and_waits_take_their_time() -> None:
    bus = servos(1, 2)
    bus[1].position = 1000.0  # left there by something else
    hand, said = hand_of('{"wait": 0.5}', '{"id": 1, "deg": 90, "over": 1}', '{"say": "up"}')
    hand.tick(0.0, bus)
    hand.tick(0.4, bus)
    assert bus[1].position == 1000.0
    hand.tick(0.5, bus)  # the wait is over: the move begins from 1000
    hand.tick(1.0, bus)
    assert bus[1].position == pytest.approx(1000 + (3072 - 1000) / 2)
    hand.tick(1.5, bus)
    assert bus[1].position == 3072.0 and said == ["hand: up", "hand: done"]


def test_a_horn_with_its_torque_on_holds_against_the_hand() -> None:
    bus = servos(1, 2)
    bus[1].regs[40] = 1  # torque on
    hand, said = hand_of('{"id": 1, "to": 1048, "over": 2}', '{"id": 2, "to": 2000}')
    hand.tick(0.0, bus)
    hand.tick(0.5, bus)
    hand.tick(0.6, bus)
    # it stays at its goal, working against the push: full load, toward lower positions
    assert registers(bus[1]) == {"position": 2048, "speed": 0, "load": 0x400 | 1000, "moving": 0}
    assert said == ["hand: line 1: servo 1 holds against the hand: its torque is on"]  # once
    bus[1].regs[40] = 0  # the torque goes off mid-move: the horn follows the hand
    hand.tick(1.0, bus)
    assert registers(bus[1])["position"] == 1548 and registers(bus[1])["load"] == 0
    hand.tick(2.0, bus)
    assert bus[1].position == 1048 and bus[2].position == 2000
    assert hand.refused == 1 and said[-1] == "hand: done (1 move(s) met a servo's torque)"


def test_waits_wait_for_the_host() -> None:
    bus = servos(1, 2)
    bus[1].regs[40] = 1
    hand, said = hand_of(
        '{"wait": "torque-off", "id": 1}',
        '{"id": 1, "to": 1000}',
        '{"say": "moved"}',
        '{"wait": "read", "id": 2}',
        '{"id": 2, "to": 3000}',
        '{"say": "read three times"}',
        '{"wait": "torque-off"}',
        '{"say": "every torque off"}',
    )
    hand.tick(0.0, bus)
    hand.tick(100.0, bus)
    assert said == [] and bus[1].position == 2048  # the torque is still on
    bus[1].regs[40] = 0
    hand.tick(100.1, bus)
    assert said == ["hand: moved"] and bus[1].position == 1000
    bus[2].position_reads += 2
    hand.tick(100.2, bus)
    assert said == ["hand: moved"] and bus[2].position == 2048  # two reads are not three
    bus[2].position_reads += 1
    bus[1].regs[40] = 1  # servo 1 holds again
    hand.tick(100.3, bus)
    assert said == ["hand: moved", "hand: read three times"] and bus[2].position == 3000
    hand.tick(200.0, bus)
    assert len(said) == 2  # not every torque is off
    bus[1].regs[40] = 0
    hand.tick(200.1, bus)
    assert said[2:] == ["hand: every torque off", "hand: done"]


def test_the_emulator_counts_the_reads_a_host_can_have_taken() -> None:
    emu = FeetechEmulator([1, 2])  # not started: its packets handled here, one batch at a time
    try:
        read = protocol.packet(1, protocol.READ, bytes([56, 2]))
        emu._batch = 1
        for packet in emu.parser.feed(read + read):  # sent again before the first answer
            emu._handle(packet)
        assert emu.servo(1).position_reads == 1
        emu._batch = 2
        for packet in emu.parser.feed(read + protocol.packet(1, protocol.READ, bytes([3, 2]))):
            emu._handle(packet)  # a request after that answer; the model number is no position
        assert emu.servo(1).position_reads == 2
        emu._batch = 3
        sync = protocol.packet(protocol.BROADCAST, protocol.SYNC_READ, bytes([56, 8, 1, 2]))
        for packet in emu.parser.feed(sync):
            emu._handle(packet)
        assert [emu.servo(i).position_reads for i in (1, 2)] == [3, 1]
    finally:
        emu.stop()


def test_the_console_takes_steps_as_they_are_typed() -> None:
    bus = servos(1, 2)
    hand, said = hand_of(more=True)
    console(hand, [1, 2], STS3215, io.StringIO('{"id": 1, "to": 100}\nnope\n\n{"say": "typed"}\n'))
    assert wait_for(lambda: len(said) == 1)  # the console's thread said the bad line
    assert said == ["hand: -: line 2: invalid JSON: Expecting value"]
    assert wait_for(lambda: hand.tick(0.0, bus) or "hand: typed" in said)
    assert bus[1].position == 100 and "hand: done" not in said  # more may come


# -- over the wire ------------------------------------------------------------------------------


def test_the_hand_reads_over_the_wire_as_the_control_table_says() -> None:
    said: list[str] = []
    hand = Hand(
        [parse_step('{"to": {"1": 3048, "2": 1048}, "over": 100}', "-", "line 1", [1, 2], STS3215)],  # type: ignore[list-item]
        say=said.append,
    )
    with FeetechEmulator([1, 2], hand=hand) as emu:
        bus = FeetechBus(emu.path)  # the host's own bus, with its tries
        bus.open()
        try:
            assert wait_for(lambda: bus.read_position(1) > 2048)
            # a hundred seconds for 1000 steps: 10 steps a second, long past the test
            up, down = bus.telemetry([1, 2]).values()
            assert (up["speed"], up["load"], down["speed"], down["load"]) == (10, 0, -10, 0)
            assert bus.read(1, "moving") == 1 and bus.read(2, "moving") == 1
        finally:
            bus.close()


def test_sim_feetech_hand_dash_is_a_console() -> None:
    proc = subprocess.Popen(
        [*CLI, "sim", "feetech", "--ids", "1", "--hand", "-"],
        stdin=subprocess.PIPE,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    assert proc.stdin is not None and proc.stdout is not None
    try:
        assert proc.stdout.readline().startswith("pty: /dev/")
        proc.stdin.write('{"say": "hello"}\n{"id": 2, "to": 1}\n{"say": "still here"}\n')
        proc.stdin.flush()
        assert proc.stdout.readline() == "hand: hello\n"
        assert proc.stdout.readline() == "hand: still here\n"
    finally:
        proc.terminate()
        err = proc.communicate(timeout=30)[1]
    assert proc.returncode == 0
    assert "hand: -: line 2: id: expected a servo ID on the emulated bus (1), got 2" in err
