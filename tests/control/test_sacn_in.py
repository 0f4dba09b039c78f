"""sACN input: a lighting desk's slots drive joints in ``live``. The desk here is the sACN
output itself (the sacn package's packets), sending to the input on loopback; every packet is
validated, what is not a mapped data packet in order is ignored, a flood does not stop the
output loop, and ``live --sacn-in`` takes the desk's value end to end. Loopback only; every
wait bounded."""

from __future__ import annotations

import json
import math
import socket
import subprocess
import sys
import threading
import time

import numpy as np
import pytest

from penpuppet.control.sacn_in import DeskOutput, SacnInput, parse_listen, parse_mapping
from penpuppet.puppet import default_puppet
from penpuppet.puppet.dmx.slots import read_values
from penpuppet.puppet.output import PuppetOutput
from penpuppet.puppet.sacn.driver import SacnBackend
from penpuppet.puppet.sacn.sim import SacnReceiver
from penpuppet.puppet.sim.output import SimOutput
from penpuppet.rig import load_rig
from penpuppet.rig.pose import ANGLES

WAIT = 10.0  # the most any wait here lasts (a bound on a stuck test, never a figure)
RIG = load_rig("child")


def desk(universe: int, port: int, width: int = 16) -> SacnBackend:
    """A desk: the sACN output's back-end, sending raw slot values 1..width."""
    top = 255.0
    b = SacnBackend(universe, "127.0.0.1", port, list(range(1, width + 1)), 8,
                    [0.0] * width, [top] * width)  # fmt: skip
    b.open()
    return b


def until(condition, timeout: float = WAIT) -> bool:
    end = time.monotonic() + timeout
    while not condition():
        if time.monotonic() > end:
            return False
        time.sleep(0.002)
    return True


def test_mappings_and_the_listening_address_are_checked() -> None:
    c = parse_mapping("1:10=head", RIG)
    assert (c.universe, c.address, c.bits, c.joint) == (1, 10, 8, "head")
    rest = math.degrees(RIG.rest_angles[RIG.index["head"]])
    assert (c.low, c.high) == (rest - 90.0, rest + 90.0)  # the child's head has no limits
    assert parse_mapping("7:511/16=knee_l", RIG).bits == 16
    for bad, said in [
        ("1:10", "expected UNIVERSE:ADDRESS"),
        ("0:10=head", "universe is 1 to 63999"),
        ("1:513=head", "address is 1 to 512"),
        ("1:512/16=head", "address is 1 to 511"),
        ("1:10=tail", "'tail' is not a joint of rig 'child'"),
    ]:
        with pytest.raises(ValueError, match=said):
            parse_mapping(bad, RIG)
    assert parse_listen("0.0.0.0") == ("0.0.0.0", 5568)
    assert parse_listen("127.0.0.1:6000") == ("127.0.0.1", 6000)
    for bad in ("localhost", "1.2.3.4:0", "1.2.3.4:x"):
        with pytest.raises(ValueError, match="--sacn-listen"):
            parse_listen(bad)


def test_the_desks_slots_become_joint_angles_8_and_16_bit() -> None:
    head, knee = parse_mapping("3:2=head", RIG), parse_mapping("3:5/16=knee_l", RIG)
    inp = SacnInput([head, knee], "127.0.0.1", 0).start()
    try:
        d = desk(3, inp.port)
        units = np.zeros(16)
        units[1] = 51.0  # 20 % of 255
        units[4], units[5] = 0xC0, 0x00  # 0xC000 of 0xFFFF: 75 %
        d.write(units)
        assert until(lambda: inp.taken >= 1)
        got = inp.values()
        assert got["head"] == pytest.approx(head.low + 0.2 * (head.high - head.low))
        assert got["knee_l"] == pytest.approx(knee.low + 0xC000 / 0xFFFF * (knee.high - knee.low))
        d.stop()  # the desk ends its stream: the joints are the pen's again
        assert until(lambda: inp.taken >= 4)
        assert inp.values() == {}
        d.close()
    finally:
        inp.close()


def test_what_is_not_a_mapped_packet_in_order_is_ignored() -> None:
    inp = SacnInput([parse_mapping("1:1=head", RIG)], "127.0.0.1", 0)
    good = desk(1, 9)  # (only its packets are used: fed by hand)
    other = desk(2, 9)
    first = good._next(bytes([100]))
    assert inp.take(first, 0.0)
    for junk in (b"", b"x" * 700, first[:-1], other._next(bytes([1]))):
        assert not inp.take(junk, 0.1)
    assert not inp.take(first, 0.2)  # the same sequence again: late, dropped
    newer = good._next(bytes([200]))
    assert inp.take(newer, 0.3)
    assert (inp.taken, inp.ignored) == (2, 5)
    assert inp.values(0.3)["head"] == pytest.approx(-90 + 200 / 255 * 180 + math.degrees(
        RIG.rest_angles[RIG.index["head"]]))  # fmt: skip
    assert inp.values(0.3 + 2.6) == {}  # silent past E1.31's loss timeout: the pen's again
    inp.close()
    good.close()
    other.close()


def test_a_flood_does_not_stop_the_output_loop() -> None:
    inp = SacnInput([parse_mapping("1:1=head", RIG)], "127.0.0.1", 0).start()
    puppet = default_puppet(RIG, "sacn")
    with SacnReceiver() as twin:
        backend = SacnBackend(1, "127.0.0.1", twin.port, [c.address for c in puppet.channels],
                              16, puppet.minimum.tolist(), puppet.maximum.tolist())  # fmt: skip
        out = DeskOutput(
            PuppetOutput(RIG, puppet, backend, steady=True, report=lambda s: None).start(),
            inp,
            RIG,
        )
        d = desk(1, inp.port)
        flood = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        packet = d._next(bytes([255]))
        ticks = []
        try:
            for k in range(20_000):  # garbage and data, as fast as this thread can send
                flood.sendto(packet if k % 2 else b"\xff" * 600, ("127.0.0.1", inp.port))
                if k % 500 == 0:
                    out.send(RIG.rest)
                    ticks.append(out.output.figures().frames)
            assert until(lambda: inp.taken >= 1)
            out.send(RIG.rest)
            assert until(lambda: twin.state(1).frames > ticks[-1] + 5)
        finally:
            flood.close()
            d.close()
            out.stop()
    # the loop ticked on through the flood, and nothing went wrong
    assert ticks[-1] > ticks[0] and out.output.error is None and out.lost is None
    assert inp.ignored > 0 and inp.taken >= 1


def test_the_desk_replaces_its_joints_in_the_poses_sent() -> None:
    inp = SacnInput([parse_mapping("1:1=head", RIG)], "127.0.0.1", 0)
    d = desk(1, 9)
    inp.take(d._next(bytes([0])), time.monotonic())
    sim = SimOutput(RIG)
    out = DeskOutput(sim, inp, RIG)
    out.send(RIG.rest)
    head = RIG.index["head"]
    assert sim.last is not None
    assert math.degrees(sim.last.values[ANGLES + head]) == pytest.approx(
        math.degrees(RIG.rest_angles[head]) - 90.0
    )
    others = [k for k in range(len(RIG.joints)) if k != head]
    assert np.allclose(sim.last.values[ANGLES:][others], RIG.rest.values[ANGLES:][others])
    assert "desk 1 in, 0 ignored, 1 live" in out.figures().readings
    out.stop()
    d.close()


def test_live_with_a_desk_end_to_end(tmp_path) -> None:
    # six seconds of pen: the sACN stream begins with the first pose, and its soft start (a
    # quarter of the head's speed) takes three of them to bring the head down to the desk's 0
    trace = tmp_path / "pen.jsonl"
    trace.write_text(
        "".join(json.dumps({"t": k / 50, "x": 0.5, "y": 0.5}) + "\n" for k in range(300))
    )
    with SacnReceiver() as twin:
        inp = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        inp.bind(("127.0.0.1", 0))
        port = inp.getsockname()[1]
        inp.close()  # (a free port for live's input)
        d = desk(1, 9)  # (its packets only, sent unconnected: live may not listen yet)
        plain = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        done = threading.Event()

        def send() -> None:  # the desk: slot 1 at 0, 44 times a second, until live ends
            while not done.is_set():
                plain.sendto(d._next(bytes(16)), ("127.0.0.1", port))
                time.sleep(1 / 44)

        sender = threading.Thread(target=send)
        sender.start()
        try:
            run = subprocess.run(
                [sys.executable, "-m", "penpuppet", "live", "--pen", f"trace:{trace}",
                 "--show", "walk", "--output", f"sacn:4@127.0.0.1:{twin.port}",
                 "--sacn-in", "1:1=head", "--sacn-listen", f"127.0.0.1:{port}"],
                capture_output=True, text=True, timeout=60, check=False,
            )  # fmt: skip
        finally:
            done.set()
            sender.join()
            plain.close()
            d.close()
        assert run.returncode == 0, run.stderr
        assert twin.wait(lambda r: r.state(4).terminated)
        puppet = default_puppet(RIG, "sacn")
        k = [c.drive for c in puppet.channels].index("head")
        got = read_values(twin.state(4).slots, [c.address for c in puppet.channels], 16)
    # the desk's 0 is the head's rest angle less 90 degrees: past the calibration, so the
    # safety layer holds it at the minimum, where it arrived within the three seconds
    assert got[k] == math.ceil(puppet.channels[k].minimum)
    assert "desk" in run.stderr


def test_two_desks_on_a_universe_merge_by_priority_then_highest_value() -> None:
    """A main desk and a backup on one universe, each followed by its own CID and sequence:
    the higher priority wins; at the same priority the higher value of each slot does; a desk
    that ends its stream leaves the other; preview data and a flood of made-up sources are
    ignored."""
    inp = SacnInput([parse_mapping("1:1=head", RIG), parse_mapping("1:2=knee_l", RIG)],
                    "127.0.0.1", 0)  # fmt: skip
    main, backup = desk(1, 9), desk(1, 9)
    main.packet.cid, backup.packet.cid = tuple(range(16)), tuple(range(16, 32))
    head, knee = inp.channels

    def degrees(c, value: int) -> float:
        return c.low + value / 255 * (c.high - c.low)

    t = 0.0

    def feed(d, slots: bytes, priority: int = 100, preview: bool = False) -> bool:
        nonlocal t
        t += 0.02
        d.packet.priority = priority
        d.packet.option_PreviewData = preview
        return inp.take(d._next(slots), t)

    assert feed(main, bytes([100, 10]))
    assert feed(backup, bytes([50, 80]))  # its own sequence, from 0: not "late"
    assert inp.values(t) == {"head": pytest.approx(degrees(head, 100)),
                             "knee_l": pytest.approx(degrees(knee, 80))}  # fmt: skip
    assert feed(backup, bytes([20, 0]), priority=150)  # the backup takes over
    assert inp.values(t) == {"head": pytest.approx(degrees(head, 20)),
                             "knee_l": pytest.approx(degrees(knee, 0))}  # fmt: skip
    assert not feed(main, bytes([255, 255]), preview=True)  # a visualiser's: not live
    assert inp.heard(t) == (1, 2)
    ended = backup._next(bytes([20, 0]), terminated=True)
    assert inp.take(ended, t)  # it ends its stream: the main's again
    assert inp.values(t)["head"] == pytest.approx(degrees(head, 100))
    assert feed(main, bytes([101, 10]))
    flood = [desk(1, 9) for _ in range(9)]
    for k, d in enumerate(flood):
        d.packet.cid = tuple([200, k] + [0] * 14)
    taken = [feed(d, bytes([255, 255])) for d in flood]
    assert taken == [True] * 7 + [False] * 2  # eight sources followed (the main's one)
    assert inp.values(t)["head"] == pytest.approx(degrees(head, 255))  # merged: the highest
    assert not feed(backup, bytes([7, 7]))  # a ninth source while eight are heard: ignored
    t += 2.6
    assert inp.values(t) == {}  # every source silent past the loss timeout
    assert feed(backup, bytes([7, 7]))  # and a new one is followed again
    inp.close()
    for d in (main, backup, *flood):
        d.close()


def test_a_16_bit_joint_takes_one_desks_value_whole() -> None:
    """Two desks at one priority: the higher value of the channel wins, its coarse and fine
    bytes both from that desk (slot by slot, (100, 0) and (99, 255) would make (100, 255))."""
    knee = parse_mapping("1:1/16=knee_l", RIG)
    inp = SacnInput([knee], "127.0.0.1", 0)
    a, b = desk(1, 9), desk(1, 9)
    a.packet.cid, b.packet.cid = tuple(range(16)), tuple(range(16, 32))
    inp.take(a._next(bytes([100, 0])), 0.0)
    inp.take(b._next(bytes([99, 255])), 0.01)
    want = knee.low + (100 << 8) / 65535.0 * (knee.high - knee.low)
    assert inp.values(0.02)["knee_l"] == pytest.approx(want)
    inp.close()
    for d in (a, b):
        d.close()


def test_mappings_that_cannot_all_be_are_refused_before_anything_opens(tmp_path) -> None:
    trace = tmp_path / "pen.jsonl"
    trace.write_text(json.dumps({"t": 0, "x": 0.5, "y": 0.5}) + "\n")
    for args, said in [
        (["--sacn-in", "1:1=head", "--sacn-in", "1:5=head"], "head is given twice"),
        (["--sacn-in", "1:1/16=head", "--sacn-in", "1:2=neck"], "universe 1's slot 2 is in"),
        (["--output", "sacn:2@127.0.0.1", "--sacn-in", "2:9=head"], "the puppet would drive"),
    ]:
        run = subprocess.run(
            [sys.executable, "-m", "penpuppet", "live", "--pen", f"trace:{trace}", "--show",
             "walk", *args], capture_output=True, text=True, timeout=60, check=False,
        )  # fmt: skip
        assert run.returncode == 1 and said in run.stderr, run.stderr
        assert run.stderr.count("\n") == 1 and "Traceback" not in run.stderr
