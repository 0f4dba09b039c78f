"""The sACN output on loopback: what it sends decoded by the sacn package's own receiver and by
its twin (``puppet/sacn/sim.py``); values, 16-bit coarse and fine, 8-bit, frames counted against
the loop's, the stream ended on stop, the calibrated limits whatever the pose, and every fault
said in one line. Every socket binds 127.0.0.1 (or a multicast group joined on loopback only);
every wait is bounded."""

from __future__ import annotations

import dataclasses
import math
import subprocess
import sys
import threading
import time
from collections.abc import Iterator

import numpy as np
import pytest

from conftest import ManualClock
from penpuppet.fileio import FormatError
from penpuppet.puppet import default_puppet, open_output
from penpuppet.puppet.dmx.receiver import Faults
from penpuppet.puppet.dmx.slots import read_values, widths
from penpuppet.puppet.errors import OutputError
from penpuppet.puppet.files import puppet_from_dict, puppet_to_dict
from penpuppet.puppet.model import Puppet
from penpuppet.puppet.output import PuppetOutput
from penpuppet.puppet.sacn import parse_spec
from penpuppet.puppet.sacn.driver import SacnBackend, multicast_group
from penpuppet.puppet.sacn.sim import SacnReceiver, library_receiver
from penpuppet.puppet.sacn.wire import decode
from penpuppet.rig import Pose, load_rig
from penpuppet.rig.pose import ANGLES

WAIT = 10.0  # the most any wait here lasts (a bound on a stuck test, never a figure)


@pytest.fixture
def rig():
    return load_rig("child")


class Library:
    """The sacn package's receiver on one universe: every packet it passes on, and its word on
    the stream's availability."""

    def __init__(self, universe: int) -> None:
        self.receiver, self.socket = library_receiver()
        self.packets: list = []
        self.availability: list[str] = []
        self._cond = threading.Condition()

        def on_packet(packet) -> None:
            with self._cond:
                self.packets.append(packet)
                self._cond.notify_all()

        def on_availability(universe: int, changed: str) -> None:
            with self._cond:
                self.availability.append(changed)
                self._cond.notify_all()

        self.receiver.register_listener("universe", on_packet, universe=universe)
        self.receiver.register_listener("availability", on_availability)
        self.receiver.start()

    @property
    def port(self) -> int:
        return self.socket.port

    def wait(self, condition, timeout: float = WAIT) -> bool:
        with self._cond:
            return self._cond.wait_for(condition, timeout)

    def close(self) -> None:
        self.receiver.stop()


@pytest.fixture
def library() -> Iterator[Library]:
    lib = Library(5)
    yield lib
    lib.close()


def calibrated(rig, bits: int = 16, speed: float = 1e9) -> Puppet:
    """The default sACN puppet, fast enough that a pose is reached in a few frames."""
    p = default_puppet(rig, "sacn", {"bits": bits})
    channels = tuple(
        dataclasses.replace(c, max_speed=speed, max_accel=speed * 10) for c in p.channels
    )
    return dataclasses.replace(p, channels=channels)


def posed(rig, degrees: dict[str, float]) -> Pose:
    values = rig.rest.values.copy()
    for joint, d in degrees.items():
        values[ANGLES + rig.index[joint]] = math.radians(d)
    return Pose(values)


def stepped(rig, puppet: Puppet, backend, frames: int, pose: Pose) -> PuppetOutput:
    """``frames`` ticks of the real output loop on a clock of the test's (no thread)."""
    clock = ManualClock()
    out = PuppetOutput(rig, puppet, backend, clock=clock, threaded=False, report=lambda s: None)
    out.start()
    for _ in range(frames):
        clock.now += out.period
        out.send(pose, clock.now)
        out.tick(clock.now)
    return out


def backend_for(puppet: Puppet, universe: int, port: int, **kw) -> SacnBackend:
    return SacnBackend(
        universe,
        kw.pop("host", "127.0.0.1"),
        port,
        [c.address for c in puppet.channels],
        widths(puppet),
        puppet.minimum.tolist(),
        puppet.maximum.tolist(),
        **kw,
    )


# -- the spec ----------------------------------------------------------------------------------


def test_the_spec_names_a_universe_and_perhaps_a_host_and_port() -> None:
    assert parse_spec("sacn:1") == (1, None, 5568)
    assert parse_spec("sacn:63999@10.0.0.7") == (63999, "10.0.0.7", 5568)
    assert parse_spec("sacn:2@localhost:6000") == (2, "localhost", 6000)
    assert multicast_group(1) == "239.255.0.1" and multicast_group(513) == "239.255.2.1"
    for bad, said in [
        ("sacn:", "expected sacn:UNIVERSE"),
        ("sacn:0", "1 to 63999"),
        ("sacn:64000", "1 to 63999"),
        ("sacn:x", "1 to 63999"),
        ("sacn:1@", "a host after @"),
        ("sacn:1@h:0", "port is a number"),
        ("sacn:1@h:99999", "port is a number"),
    ]:
        with pytest.raises(ValueError, match=said):
            parse_spec(bad)


# -- values, decoded by the library --------------------------------------------------------------


@pytest.mark.parametrize("bits", [16, 8])
def test_the_library_reads_each_channels_value_coarse_and_fine(rig, library, bits) -> None:
    puppet = calibrated(rig, bits)
    pose = posed(rig, {"hand_r": 30.0, "knee_l": -20.0})
    expected = np.clip(np.rint(puppet.units_for(rig, pose)), puppet.minimum, puppet.maximum)
    out = stepped(rig, puppet, backend_for(puppet, 5, library.port), 5, pose)
    addresses = [c.address for c in puppet.channels]
    assert addresses[:3] == ([1, 3, 5] if bits == 16 else [1, 2, 3])  # two slots at 16 bits
    assert library.wait(lambda: len(library.socket.arrivals) >= 5)
    out.stop()
    assert library.wait(lambda: "timeout" in library.availability)
    last = next(p for p in reversed(library.packets) if not p.option_StreamTerminated)
    got = read_values(last.dmxData, addresses, bits)
    assert got == expected.astype(int).tolist()
    assert len(set(got)) > 2  # the pose is in them, not the rest position alone
    if bits == 16:  # the coarse byte first, then the fine
        k = [c.drive for c in puppet.channels].index("hand_r")
        a = addresses[k]
        assert last.dmxData[a - 1] == int(expected[k]) >> 8
        assert last.dmxData[a] == int(expected[k]) & 0xFF
    assert last.universe == 5 and last.sourceName == "penpuppet" and last.priority == 100


def test_an_8_bit_channel_beside_16_bit_ones_takes_one_slot(rig, library) -> None:
    """A channel's own ``bits`` (an 8-bit decoder in a 16-bit puppet's universe), from a puppet
    file, read back by the library: one slot for it, two for the others."""
    data = puppet_to_dict(calibrated(rig, 16, speed=1e7))
    top = [dict(c) for c in data["channels"][:3]]
    top[1] |= {"bits": 8, "address": 3, "minimum": 10, "maximum": 245, "neutral": 128,
               "rest": 128, "units_per_drive": 255 / 180}  # fmt: skip
    top[2]["address"] = 4  # at once after it
    puppet = puppet_from_dict(rig, "sacn", {**data, "channels": top})
    assert widths(puppet) == [16, 8, 16]
    assert puppet_from_dict(rig, "sacn", puppet_to_dict(puppet)) == puppet  # saved, loaded
    pose = posed(rig, {c.drive: 25.0 for c in puppet.channels})
    expected = np.clip(np.rint(puppet.units_for(rig, pose)), puppet.minimum, puppet.maximum)
    assert 10 <= expected[1] <= 245 and expected[0] > 255  # each in its own width
    out = stepped(rig, puppet, backend_for(puppet, 5, library.port), 5, pose)
    assert library.wait(lambda: len(library.socket.arrivals) >= 5)
    out.stop()
    assert library.wait(lambda: "timeout" in library.availability)
    last = next(p for p in reversed(library.packets) if not p.option_StreamTerminated)
    d = last.dmxData
    assert [d[0] << 8 | d[1], d[2], d[3] << 8 | d[4]] == expected.astype(int).tolist()
    bad = [
        ({"bits": 12}, r"channels\[1\]\.bits: expected 8 or 16, got 12"),
        ({"bits": 8, "maximum": 300}, r"channels\[1\]: minimum..maximum must lie within 0..255"),
        ({"bits": 16, "address": 3}, r"channels\[2\]\.address: slot 4 is also \$\.channels\[1\]'s"),
    ]
    for change, said in bad:
        channels = [top[0], {**top[1], **change}, top[2]]
        with pytest.raises(FormatError, match=said):
            puppet_from_dict(rig, "sacn", {**data, "channels": channels})
    for wrong in (12, True, 8.0, "8", None, [8]):  # one line each, naming the one place
        channels = [top[0], {**top[1], "bits": wrong}, top[2]]
        with pytest.raises(FormatError) as e:
            puppet_from_dict(rig, "sacn", {**data, "channels": channels})
        assert [p.where for p in e.value.problems] == ["$.channels[1].bits"], e.value.problems
    with pytest.raises(FormatError, match=r"^\$\.bits: expected 8 or 16, got 8\.0"):
        puppet_from_dict(rig, "sacn", {**data, "bits": 8.0})
    wide, narrow = {**top[0], "address": 512}, {**top[1], "address": 512}
    with pytest.raises(FormatError) as e:  # each problem said at its own channel
        puppet_from_dict(rig, "sacn", {**data, "channels": [top[2], wide, narrow]})
    said = {(p.where, p.message) for p in e.value.problems}
    assert ("$.channels[1].address", "a 16-bit channel's fine byte would be slot 513") in said
    assert any(w == "$.channels[2].address" and "used twice" in m for w, m in said), said
    feetech = puppet_to_dict(default_puppet(rig, "feetech"))
    feetech["channels"][0]["bits"] = 8
    with pytest.raises(FormatError, match=r"channels\[0\]\.bits: only a DMX puppet's channels"):
        puppet_from_dict(rig, "feetech", feetech)


def test_every_frame_arrives_in_sequence_and_stop_ends_the_stream(rig, library) -> None:
    puppet = calibrated(rig, 16, speed=5000.0)  # slow: the values change every frame
    with SacnReceiver() as twin:
        for port in (library.port, twin.port):
            out = stepped(
                rig, puppet, backend_for(puppet, 5, port), 60, posed(rig, {"knee_l": -60})
            )
            assert out.frames == 60
            out.stop()
        assert twin.wait(lambda r: r.state(5).terminated and r.datagrams >= 63)
        u = twin.state(5)
        # every frame the loop sent, then the three that end the stream (E1.31 6.2.6)
        assert (u.frames, u.gaps, u.out_of_order, twin.ignored) == (63, 0, 0, 0)
    assert library.wait(lambda: len(library.socket.arrivals) >= 63)
    assert library.wait(lambda: "timeout" in library.availability)  # the library saw the end
    # the library passes on each packet whose values changed: every one the loop sent, in order
    # (none dropped as late), and the three ending the stream held the last values
    assert [p.sequence for p in library.packets] == list(range(60))
    assert not any(p.option_StreamTerminated for p in library.packets)
    assert bytes(library.packets[-1].dmxData) == u.slots


def test_the_output_loop_runs_at_the_puppets_rate_44_hz_by_default(rig) -> None:
    puppet = default_puppet(rig, "sacn")
    assert puppet.rate_hz == 44.0 and puppet.options == {"bits": 16}
    with SacnReceiver() as twin:
        out = open_output(f"sacn:9@127.0.0.1:{twin.port}", rig, puppet=puppet)
        assert isinstance(out, PuppetOutput) and out.period == pytest.approx(1 / 44)
        try:
            out.send(rig.rest)
            assert twin.wait(lambda r: r.state(9).frames >= 30)
        finally:
            out.stop()
        sent = out.figures().frames + 3  # and the three ending the stream
        assert twin.wait(lambda r: r.state(9).frames >= sent and r.state(9).terminated)
        # every frame the loop counted reached the receiver, and nothing else
        assert twin.state(9).frames == sent
        assert twin.state(9).gaps == 0
    faster = puppet_from_dict(rig, "sacn", {**puppet_to_dict(puppet), "rate_hz": 30})
    assert faster.rate_hz == 30.0  # settable in the puppet file


def test_values_stay_inside_the_calibration_whatever_the_pose(rig) -> None:
    puppet = calibrated(rig, 8)
    wild = Pose(np.full_like(rig.rest.values, 1e3))  # every joint far past its range
    with SacnReceiver() as twin:
        out = stepped(rig, puppet, backend_for(puppet, 5, twin.port), 20, wild)
        out.stop()
        assert twin.wait(lambda r: r.state(5).terminated)
        got = read_values(twin.state(5).slots, [c.address for c in puppet.channels], 8)
    assert all(c.minimum <= v <= c.maximum for c, v in zip(puppet.channels, got, strict=True))
    assert any(
        v in (math.ceil(c.minimum), math.floor(c.maximum))
        for c, v in zip(puppet.channels, got, strict=True)
    )


def test_multicast_by_default_to_the_universes_group(rig) -> None:
    puppet = calibrated(rig)
    group = multicast_group(77)
    with SacnReceiver(group=group) as twin:  # joined on the loopback interface only
        backend = backend_for(puppet, 77, twin.port, host=None, interface="127.0.0.1")
        assert backend.sender.host == group
        stepped(rig, puppet, backend, 3, rig.rest).stop()
        assert twin.wait(lambda r: r.state(77).frames >= 6 and r.state(77).terminated)
        assert twin.state(77).frames == 6


# -- faults --------------------------------------------------------------------------------------


def test_a_receiver_that_is_not_there_is_said_and_the_output_reconnects(rig) -> None:
    puppet = calibrated(rig)
    with SacnReceiver() as twin:
        port = twin.port
    said: list[str] = []
    clock = ManualClock()
    out = PuppetOutput(
        rig, puppet, backend_for(puppet, 5, port), clock=clock, threaded=False, report=said.append
    )
    out.start()
    for _ in range(3):
        clock.now += out.period
        out.send(rig.rest, clock.now)
        out.tick(clock.now)
    assert said == [
        f"sacn: output lost: cannot send to 127.0.0.1:{port}: nothing receives on that port; "
        "reconnecting"
    ]
    with SacnReceiver(port) as twin:  # it comes back: the held frame first, then on
        for _ in range(40):
            clock.now += out.period
            out.send(rig.rest, clock.now)
            out.tick(clock.now)
        assert said[-1].startswith("sacn: reconnected after")
        assert twin.wait(lambda r: r.state(5).frames >= 10)
        out.stop()
    assert out.lost is None


def test_a_host_that_cannot_be_found_is_one_line(rig) -> None:
    with pytest.raises(OutputError, match=r"^sacn:1@no\.such\.host\.invalid: cannot find host"):
        open_output("sacn:1@no.such.host.invalid", rig)


def test_the_twin_follows_sequences_through_drops_and_reordering(rig) -> None:
    puppet = calibrated(rig, 16, speed=5000.0)
    with SacnReceiver(faults=Faults(drop=0.1, reorder=0.1, seed=3)) as twin:
        stepped(rig, puppet, backend_for(puppet, 5, twin.port), 200, posed(rig, {"knee_l": -60}))
        assert twin.wait(lambda r: r.datagrams >= 200)
        u = twin.state(5)
    # every datagram is taken, lost or found late, and every loss is a gap in the sequence but
    # those after the last frame taken (0..199)
    assert u.frames + twin.dropped + u.out_of_order == 200
    assert twin.dropped > 0 and u.out_of_order > 0
    assert u.gaps == twin.dropped + u.out_of_order - (199 - u.sequence)


def test_the_twin_ignores_what_is_not_a_data_packet(rig) -> None:
    puppet = calibrated(rig)
    with SacnReceiver() as twin:
        stepped(rig, puppet, backend_for(puppet, 5, twin.port), 1, rig.rest)
        assert twin.wait(lambda r: r.datagrams >= 1)
        good = bytes(backend_for(puppet, 5, twin.port)._next(bytes(512)))
    assert decode(good) is not None and decode(good).universe == 5
    bad = [
        b"",
        b"hello",
        good[:125],
        good[:4] + b"ASC-E1.18\0\0\0" + good[16:],  # not the ACN identifier
        good[:40] + b"\0\0\0\x08" + good[44:],  # a sync or discovery vector
        good[:113] + b"\0\0" + good[115:],  # universe 0
        good[:125] + b"\xdd" + good[126:],  # per-address priority, not levels
        good[:-1],  # shorter than its lengths say
        good + b"\0",
    ]
    assert [decode(b) for b in bad] == [None] * len(bad)
    with SacnReceiver() as twin:
        for b in bad:
            twin.feed(b, 0.0)
        twin.feed(good, 0.0)
        assert twin.ignored == len(bad) and twin.state(5).frames == 1


# -- puppet files --------------------------------------------------------------------------------


def test_a_puppet_says_its_bits_and_each_channel_its_slots(rig) -> None:
    p = puppet_to_dict(default_puppet(rig, "sacn"))
    assert p["bits"] == 16 and p["rate_hz"] == 44.0
    cases = [
        ({**p, "bits": 12}, r"\$\.bits: expected 8 or 16, got 12"),
        ({**p, "channels": [{**p["channels"][0], "address": 512}]}, "fine byte would be slot 513"),
        (
            {**p, "channels": [p["channels"][0], {**p["channels"][1], "address": 2}]},
            r"slot 2 is also \$\.channels\[0\]'s",
        ),
        ({**p, "bits": 8}, "must lie within 0..255 for 8-bit DMX"),
        ({**p, "channels": [{**p["channels"][0], "address": 0}]}, "from 1 to 512, got 0"),
        ({**p, "frequency_hz": 50}, r"\$\.frequency_hz: only PCA9685 puppets have one"),
    ]
    for data, said in cases:
        with pytest.raises(FormatError, match=said):
            puppet_from_dict(rig, "sacn", data)
    eight = puppet_to_dict(default_puppet(rig, "sacn", {"bits": 8}))
    assert [c["address"] for c in eight["channels"]][:3] == [1, 2, 3]
    assert puppet_from_dict(rig, "sacn", eight).options == {"bits": 8}
    with pytest.raises(FormatError, match=r"\$\.bits: only DMX puppets"):
        puppet_from_dict(
            rig, "feetech", {**puppet_to_dict(default_puppet(rig, "feetech")), "bits": 8}
        )


# -- the command line ----------------------------------------------------------------------------


def test_play_walk_to_sacn_end_to_end(rig) -> None:
    with SacnReceiver() as twin:
        run = subprocess.run(
            [
                sys.executable,
                "-m",
                "penpuppet",
                "play",
                "walk",
                "--to",
                "1",
                "--output",
                f"sacn:1@127.0.0.1:{twin.port}",
            ],
            capture_output=True,
            check=False,
            text=True,
            timeout=60,
        )
        assert run.returncode == 0, run.stderr
        assert twin.wait(lambda r: r.state(1).terminated)
        u = twin.state(1)
    assert u.frames > 10 and u.gaps == 0 and "sacn" in run.stderr
    puppet = default_puppet(rig, "sacn")
    got = read_values(u.slots, [c.address for c in puppet.channels], 16)
    assert all(c.minimum <= v <= c.maximum for c, v in zip(puppet.channels, got, strict=True))


def test_play_to_a_receiver_that_never_comes_is_exit_1_and_one_line() -> None:
    with SacnReceiver() as twin:
        port = twin.port  # (closed again: nothing receives there)
    run = subprocess.run(
        [
            sys.executable,
            "-m",
            "penpuppet",
            "play",
            "walk",
            "--to",
            "0.5",
            "--output",
            f"sacn:1@127.0.0.1:{port}",
        ],
        capture_output=True,
        check=False,
        text=True,
        timeout=60,
    )
    assert run.returncode == 1
    assert f"cannot send to 127.0.0.1:{port}: nothing receives on that port" in run.stderr
    assert "Traceback" not in run.stderr


def test_the_twin_follows_each_source_by_its_cid_and_holds_the_highest_priority(rig) -> None:
    """Two sources on one universe, each in sequence from 0 (a main desk and a backup): no
    frame is lost or late; the node holds the higher priority's values, the latest's of equal
    ones; preview data is counted, not held; the universe ends when both sources have."""
    puppet = default_puppet(rig, "sacn", {"bits": 8})
    main, backup = (backend_for(puppet, 3, 9) for _ in range(2))
    main.packet.cid, backup.packet.cid = tuple(range(16)), tuple(range(16, 32))
    with SacnReceiver() as twin:

        def send(b, value: int, priority: int = 100, preview: bool = False, end: bool = False):
            b.packet.priority, b.packet.option_PreviewData = priority, preview
            twin.feed(b._next(bytes([value]) * 4, terminated=end), time.perf_counter())
            return twin.state(3)

        for k in range(5):
            send(main, 10 + k)
            u = send(backup, 50 + k)
        assert (u.frames, u.gaps, u.out_of_order) == (10, 0, 0) and u.slots[0] == 54
        assert send(main, 90, priority=150).slots[0] == 90  # the higher priority holds
        assert send(backup, 60).slots[0] == 90  # a lower one's frame is taken, not held
        u = send(main, 200, priority=150, preview=True)
        assert u.previews == 1 and u.slots[0] == 90
        assert not send(main, 91, priority=150, end=True).terminated  # the backup is still on
        assert send(backup, 61).slots[0] == 61
        assert send(backup, 61, end=True).terminated
    main.close()
    backup.close()


def test_a_dmx_stream_begins_with_its_first_pose(rig) -> None:
    """Before any pose (a show waiting for its timecode's lock) nothing goes out: a node not
    yet told anything holds what it has, where a frame of the start position (rest, for a
    node that cannot be read) would move the servos (an outsider's finding)."""
    puppet = calibrated(rig, 16)
    with SacnReceiver() as twin:
        clock = ManualClock()
        out = PuppetOutput(rig, puppet, backend_for(puppet, 6, twin.port), clock=clock,
                           threaded=False, steady=True, report=lambda s: None).start()  # fmt: skip
        for _ in range(20):  # 20 periods of the loop, and no pose yet
            clock.now += out.period
            out.tick(clock.now)
        assert out.frames == 0 and not twin.wait(lambda r: r.datagrams > 0, 0.3)
        out.send(posed(rig, {"knee_l": -20.0}), clock.now)
        clock.now += out.period
        out.tick(clock.now)
        assert out.frames == 1 and twin.wait(lambda r: r.datagrams == 1)
        out.stop()
