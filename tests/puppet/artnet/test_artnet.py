"""The Art-Net output on loopback: what it sends decoded by stupidArtnet's own server and by its
twin (``puppet/artnet/sim.py``); values 8- and 16-bit, sequence numbers, the frame's length and
port-address, the last values held at stop, faults said in one line. Every socket binds
127.0.0.1; every wait is bounded."""

from __future__ import annotations

import dataclasses
import importlib
import math
import socket
import subprocess
import sys
import threading
import time
import types
from collections.abc import Iterator

import numpy as np
import pytest
from stupidArtnet import StupidArtnetServer

from conftest import ManualClock
from penpuppet.puppet import default_puppet, open_output
from penpuppet.puppet.artnet import parse_spec
from penpuppet.puppet.artnet.driver import ArtnetBackend
from penpuppet.puppet.artnet.sim import ArtnetReceiver, decode
from penpuppet.puppet.dmx.receiver import Faults
from penpuppet.puppet.dmx.slots import read_values
from penpuppet.puppet.model import Puppet
from penpuppet.puppet.output import PuppetOutput
from penpuppet.rig import Pose, load_rig
from penpuppet.rig.pose import ANGLES

WAIT = 10.0  # the most any wait here lasts (a bound on a stuck test, never a figure)


class LoopbackSocket(socket.socket):
    """A socket whose bind stays on loopback: stupidArtnet's server binds every interface."""

    def bind(self, address) -> None:  # type: ignore[override]
        super().bind(("127.0.0.1", address[1]))


class Library:
    """stupidArtnet's own server on a free loopback port, listening on universe 3: every buffer
    its callback was given."""

    def __init__(self) -> None:
        probe = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        probe.bind(("127.0.0.1", 0))
        self.port = probe.getsockname()[1]
        probe.close()
        self.buffers: list[list[int]] = []
        self._cond = threading.Condition()
        self.server = StupidArtnetServer(port=self.port)
        self.server.listeners = []  # (its class keeps one list for every server otherwise)
        self.server.register_listener(3, callback_function=self._take)
        deadline = time.monotonic() + WAIT  # its thread binds: frames before that are refused
        while not self._bound() and time.monotonic() < deadline:
            time.sleep(0.005)
        assert self._bound(), "stupidArtnet's server did not bind"

    def _bound(self) -> bool:
        s = self.server.socket_server
        try:
            return s is not None and s.getsockname()[1] == self.port
        except OSError:
            return False

    def _take(self, buffer) -> None:
        with self._cond:
            self.buffers.append(list(buffer))
            self._cond.notify_all()

    def wait(self, n: int) -> bool:
        with self._cond:
            return self._cond.wait_for(lambda: len(self.buffers) >= n, WAIT)

    def close(self) -> None:
        self.server.close()
        with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as wake:  # its recv never times out
            wake.sendto(b"", ("127.0.0.1", self.port))


@pytest.fixture
def library(monkeypatch) -> Iterator[Library]:
    server_module = importlib.import_module("stupidArtnet.StupidArtnetServer")  # (the class
    # of that name hides the module as the package's attribute)
    monkeypatch.setattr(
        server_module, "socket", types.SimpleNamespace(**{**vars(socket), "socket": LoopbackSocket})
    )
    lib = Library()
    yield lib
    lib.close()


def calibrated(rig, bits: int = 16, speed: float = 1e9) -> Puppet:
    p = default_puppet(rig, "artnet", {"bits": bits})
    channels = tuple(
        dataclasses.replace(c, max_speed=speed, max_accel=speed * 10) for c in p.channels
    )
    return dataclasses.replace(p, channels=channels)


def backend_for(puppet: Puppet, universe: int, port: int) -> ArtnetBackend:
    return ArtnetBackend(
        "127.0.0.1",
        universe,
        port,
        [c.address for c in puppet.channels],
        puppet.options["bits"],
        puppet.minimum.tolist(),
        puppet.maximum.tolist(),
    )


def stepped(rig, puppet: Puppet, backend, frames: int, pose: Pose) -> PuppetOutput:
    clock = ManualClock()
    out = PuppetOutput(rig, puppet, backend, clock=clock, threaded=False, report=lambda s: None)
    out.start()
    for _ in range(frames):
        clock.now += out.period
        out.send(pose, clock.now)
        out.tick(clock.now)
    return out


def test_the_spec_names_a_host_and_perhaps_a_universe_and_port() -> None:
    assert parse_spec("artnet:10.0.0.9") == ("10.0.0.9", 0, 6454)
    assert parse_spec("artnet:node.local:17") == ("node.local", 17, 6454)
    assert parse_spec("artnet:127.0.0.1:32767:7000") == ("127.0.0.1", 32767, 7000)
    for bad, said in [
        ("artnet:", "expected artnet:HOST"),
        ("artnet:h:32768", "0 to 32767"),
        ("artnet:h:x", "0 to 32767"),
        ("artnet:h:1:0", "port is a number"),
        ("artnet:h:1:2:3", "expected artnet:HOST"),
    ]:
        with pytest.raises(ValueError, match=said):
            parse_spec(bad)


@pytest.mark.parametrize("bits", [16, 8])
def test_the_library_reads_each_channels_value(library, bits) -> None:
    rig = load_rig("child")
    puppet = calibrated(rig, bits)
    values = rig.rest.values.copy()
    values[ANGLES + rig.index["hand_r"]] = math.radians(30.0)
    pose = Pose(values)
    expected = np.clip(np.rint(puppet.units_for(rig, pose)), puppet.minimum, puppet.maximum)
    out = stepped(rig, puppet, backend_for(puppet, 3, library.port), 5, pose)
    assert library.wait(5)  # the server passes on every packet in sequence
    out.stop()
    assert library.wait(6)  # and the last frame once more, at stop: held
    addresses = [c.address for c in puppet.channels]
    assert read_values(library.buffers[4], addresses, bits) == expected.astype(int).tolist()
    assert library.buffers[5] == library.buffers[4]
    assert len(library.buffers[4]) == (24 if bits == 16 else 12)  # the slots used, even


def test_sequence_port_address_and_the_held_frame_at_stop() -> None:
    rig = load_rig("child")
    puppet = calibrated(rig, 16, speed=5000.0)
    with ArtnetReceiver() as twin:
        out = stepped(
            rig,
            puppet,
            backend_for(puppet, 0x1234 & 0x7FFF, twin.port),
            300,
            Pose(rig.rest.values + 0.5),
        )
        out.stop()
        assert twin.wait(lambda r: r.datagrams >= 301)
        u = twin.state(0x1234)
    # 300 frames and the last once more (nothing ends an Art-Net stream): 1..255, then 1 again,
    # never 0 (which would tell the node not to order them)
    assert (u.frames, u.gaps, u.out_of_order, twin.ignored) == (301, 0, 0, 0)
    assert u.sequence == 301 % 255


def test_the_twin_counts_drops_and_late_frames_and_ignores_the_rest() -> None:
    rig = load_rig("child")
    puppet = calibrated(rig, 8, speed=500.0)
    with ArtnetReceiver(faults=Faults(drop=0.1, reorder=0.1, seed=5)) as twin:
        stepped(rig, puppet, backend_for(puppet, 3, twin.port), 200, Pose(rig.rest.values + 0.5))
        assert twin.wait(lambda r: r.datagrams >= 200)
        u = twin.state(3)
        assert u.frames + twin.dropped + u.out_of_order == 200
        assert twin.dropped > 0 and u.out_of_order > 0
        # every loss is a gap in the sequence but those after the last frame taken (1..200)
        assert u.gaps == twin.dropped + u.out_of_order - (200 - u.sequence)
    good = backend_for(puppet, 3, 1)._packet(bytes(12))
    assert decode(good) is not None and decode(good).universe == 3
    bad = [
        b"",
        b"Art-Net\0",
        good[:8] + b"\x00\x20" + good[10:],
        good[:17] + b"\x03" + good[18:],
        good[:-2],
        good[:16] + b"\x02\x02" + good[18:],
    ]
    assert [decode(b) for b in bad] == [None] * len(bad)


def test_play_walk_to_artnet_end_to_end() -> None:
    with ArtnetReceiver() as twin:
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
                f"artnet:127.0.0.1:2:{twin.port}",
            ],
            capture_output=True,
            check=False,
            text=True,
            timeout=60,
        )
        assert run.returncode == 0, run.stderr
        assert twin.wait(lambda r: r.state(2).frames > 10)
        assert twin.state(2).gaps == 0


def test_a_node_that_is_not_there_is_one_line_and_exit_1() -> None:
    with ArtnetReceiver() as twin:
        port = twin.port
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
            f"artnet:127.0.0.1:0:{port}",
        ],
        capture_output=True,
        check=False,
        text=True,
        timeout=60,
    )
    assert run.returncode == 1 and "Traceback" not in run.stderr
    assert f"cannot send to 127.0.0.1:{port}: nothing receives on that port" in run.stderr


def test_open_output_names_the_spec_it_cannot_parse() -> None:
    with pytest.raises(ValueError, match="0 to 32767"):
        open_output("artnet:127.0.0.1:99999", load_rig("child"))
