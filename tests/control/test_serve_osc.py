"""``serve`` over OSC on loopback, through python-osc's own client: cues, the transport, live
channels, loading, status and replies; malformed and flooding packets; the safe state at the
end; the command as a user runs it, stopped by SIGTERM."""

from __future__ import annotations

import json
import math
import socket
import struct
import subprocess
import threading
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from pythonosc.osc_message_builder import OscMessageBuilder
from pythonosc.udp_client import SimpleUDPClient

from conftest import CLI, run_cli, wait_for
from penpuppet.control.osc import OscServer, parse_listen
from penpuppet.control.serve import Controller, serve
from penpuppet.puppet import default_puppet
from penpuppet.puppet.output import PuppetOutput
from penpuppet.puppet.pca9685.driver import PCA9685Backend
from penpuppet.puppet.pca9685.sim import SimBus
from penpuppet.puppet.sim.output import SimOutput
from penpuppet.show.files import load_show

HAND = 2 + load_show("shadow-play").rig.index["hand_f"]


@dataclass
class Served:
    client: SimpleUDPClient
    server: OscServer
    control: Controller
    output: SimOutput
    thread: threading.Thread
    halt: threading.Event

    def ask(self, address: str, *args: Any, tries: int = 5) -> dict[str, Any]:
        """Send and wait for the reply to ``address`` (replies to others are passed over)."""
        self.client.send_message(address, list(args))
        for _ in range(tries):
            for m in self.client.get_messages(2.0):
                if m.address == "/reply" + address:
                    return json.loads(m.params[0])
        raise AssertionError(f"no reply to {address}")

    def status(self) -> dict[str, Any]:
        return self.ask("/penpuppet/status")["data"]


@pytest.fixture
def served() -> Iterator[Served]:
    show = load_show("shadow-play")
    output = SimOutput(show.rig)
    server = OscServer(("127.0.0.1", 0))
    halt, got = threading.Event(), []
    thread = threading.Thread(
        target=serve, args=(show, [output], server), kwargs={"halt": halt, "ready": got.append}
    )
    thread.start()
    assert wait_for(lambda: got and output.frames > 0, 10.0)
    client = SimpleUDPClient("127.0.0.1", server.address[1])
    try:
        yield Served(client, server, got[0], output, thread, halt)
    finally:
        halt.set()
        thread.join(10.0)
        client._sock.close()


def test_cues_go_and_stop_with_replies_to_the_sender(served: Served) -> None:
    assert served.status()["cue"] == "stand"  # the idle cue plays from the start
    cues = served.ask("/penpuppet/cues")["data"]
    assert [(c["name"], c["policy"]) for c in cues] == [
        ("stand", "interrupt"),
        ("wave", "layer"),
        ("bow", "queue"),
    ]
    assert served.ask("/penpuppet/replies", 1)["status"] == "ok"
    assert served.ask("/penpuppet/go", "wave") == {
        "address": "/penpuppet/go",
        "status": "ok",
        "data": None,
    }
    status = served.status()
    assert status["layers"] == ["wave"] and status["osc"]["accepted"] >= 4
    missing = served.ask("/penpuppet/go", "jump")
    assert missing["status"] == "error" and "no cue 'jump'" in missing["data"]
    assert served.ask("/penpuppet/go", "bow")["status"] == "ok"
    assert served.status()["cue"] == "bow"  # queued over the idle cue: at once
    assert served.ask("/penpuppet/stop")["status"] == "ok"
    status = served.status()
    assert (status["cue"], status["layers"], status["queue"]) == ("stand", [], [])


def test_commands_are_silent_unless_replies_are_asked_for(served: Served) -> None:
    served.client.send_message("/penpuppet/go", "wave")
    assert served.status()["layers"] == ["wave"]  # done, and the status reply the only one
    assert served.ask("/penpuppet/replies", 0)["status"] == "ok"  # the last said
    served.client.send_message("/penpuppet/stop", "wave")
    assert wait_for(lambda: served.control.state.layers == ())
    assert not list(served.client.get_messages(0.3))


def test_pause_holds_the_puppet_play_goes_on_and_seek_moves_the_cue(served: Served) -> None:
    served.ask("/penpuppet/replies", 1)
    served.ask("/penpuppet/go", "wave")
    assert served.ask("/penpuppet/pause")["status"] == "ok"
    first = served.status()
    frames = served.output.frames
    assert wait_for(lambda: served.output.frames > frames + 3)
    held = served.output.last
    assert wait_for(lambda: served.output.frames > frames + 6)
    assert served.output.last is not None and held is not None
    assert (served.output.last.values == held.values).all()
    second = served.status()
    assert not second["playing"] and second["clock"] == first["clock"]
    assert served.ask("/penpuppet/play")["status"] == "ok"
    assert served.status()["clock"] > second["clock"]
    assert served.ask("/penpuppet/go", "bow")["status"] == "ok"
    assert served.ask("/penpuppet/seek", 1.5)["status"] == "ok"
    assert served.status()["cue_time"] >= 1.5


def test_a_channel_set_live_holds_over_the_cues_until_released(served: Served) -> None:
    served.ask("/penpuppet/replies", 1)
    assert served.ask("/penpuppet/channel", "hand_f", 30.0)["status"] == "ok"
    assert wait_for(
        lambda: abs(served.output.last.values[HAND] - math.radians(30.0)) < 1e-9  # type: ignore[union-attr]
    )
    assert served.status()["live"] == ["hand_f"]
    bad = served.ask("/penpuppet/channel", "wing", 1.0)
    assert bad["status"] == "error" and "no channel 'wing'" in bad["data"]
    refused = served.ask("/penpuppet/channel", "hand_f", "up")
    assert refused["status"] == "error" and "a finite value" in refused["data"]
    # past a file's limit (and a 32-bit float's, which --osc-out would send): refused, served on
    for channel, value in (("root_x", 1e39), ("hand_f", -2e6)):
        b = OscMessageBuilder("/penpuppet/channel")
        b.add_arg(channel, "s")
        b.add_arg(value, "d")  # a float64, as osc.md takes (1e39 does not fit a float32)
        served.client.send(b.build())
        far = next(
            json.loads(m.params[0])
            for _ in range(5)
            for m in served.client.get_messages(2.0)
            if m.address == "/reply/penpuppet/channel"
        )
        assert far["status"] == "error" and "expected a value within 1e+06" in far["data"], far
    assert served.status()["live"] == ["hand_f"]
    assert served.ask("/penpuppet/release")["status"] == "ok"
    assert served.status()["live"] == []


def test_load_takes_a_show_of_the_same_rig_and_refuses_others(served: Served) -> None:
    served.ask("/penpuppet/replies", 1)

    def loaded(spec: str) -> dict[str, Any]:
        first = served.ask("/penpuppet/load", spec)
        if first["status"] != "loading":
            return first
        return _next_reply(served)  # loaded (or not) beside the loop: the second reply

    assert loaded("walk") == {
        "address": "/penpuppet/load",
        "status": "error",
        "data": "rig 'child' has other joints than 'shadow' served",
    }
    assert loaded("../x.json")["data"].startswith("a show is a bundled name or a path inside")
    assert "no such file" in loaded("nothing.json")["data"]
    assert loaded("shadow-play")["status"] == "ok"
    assert served.status()["cue"] == "stand"


def _next_reply(served: Served) -> dict[str, Any]:
    for _ in range(5):
        for m in served.client.get_messages(2.0):
            if m.address == "/reply/penpuppet/load":
                return json.loads(m.params[0])
    raise AssertionError("no second reply to /penpuppet/load")


def _message(address: str, *args: Any) -> bytes:
    b = OscMessageBuilder(address)
    for a in args:
        b.add_arg(a)
    return b.build().dgram


def _nested(depth: int) -> bytes:
    """A message inside ``depth`` bundles, each as OSC 1.0 spells one: ``#bundle``, the time
    tag (1: at once), then each element's size and bytes."""
    inner = _message("/penpuppet/go", "wave")
    for _ in range(depth):
        inner = b"#bundle\0" + struct.pack(">QI", 1, len(inner)) + inner
    return inner


BAD = [
    b"",
    b"hello",
    b"/penpuppet/go\0\0\0,s\0\0wav",  # a string cut short
    b"/penpuppet/go\0\0\0,x\0\0\0\0\0\0",  # a type the space does not use
    b"#bundle\0\0\0",  # a bundle cut short
    _nested(40),  # bundles too deep
    b"/penpuppet/go\0\0\0,i\0\0\xff\xff",  # an int cut short
    bytes(range(256)),
]


def test_malformed_packets_are_counted_and_dropped_and_the_server_goes_on(served: Served) -> None:
    raw = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    for data in BAD:
        raw.sendto(data, served.server.address)
    raw.sendto(_message("/penpuppet/jump", 1), served.server.address)  # not in the space
    raw.sendto(_message("/other/thing"), served.server.address)
    raw.sendto(_message("/penpuppet/seek", float("nan")), served.server.address)
    raw.sendto(_message("/penpuppet/go", 3), served.server.address)
    raw.sendto(_nested(3), served.server.address)  # a good bundle: its message is taken
    raw.close()
    counts = served.server.counts
    assert wait_for(lambda: counts.received >= len(BAD) + 5, 5.0)
    assert counts.malformed == len(BAD)
    assert (counts.ignored, counts.refused) == (2, 2)
    assert wait_for(lambda: served.control.state.layers != ())  # the wave in the bundle
    assert served.status()["osc"]["malformed"] == len(BAD)


def test_a_flood_fills_the_queue_and_the_rest_is_dropped_and_counted() -> None:
    server = OscServer(("127.0.0.1", 0), queue_size=8)  # nothing takes from it
    raw = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    try:
        for _ in range(200):
            raw.sendto(_message("/penpuppet/go", "wave"), server.address)
        c = server.counts
        assert wait_for(lambda: c.received == 200, 10.0), c  # loopback keeps them all
        assert (c.accepted, c.dropped) == (8, 192)
        assert len(server.take(100)) == 8 and server.take(100) == []
    finally:
        raw.close()
        server.close()


def test_a_flood_while_serving_keeps_the_frames_going_and_the_server_answering(
    served: Served,
) -> None:
    raw = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    frames = served.output.frames
    for k in range(3000):
        raw.sendto(_message("/penpuppet/go", "wave" if k % 2 else "stand"), served.server.address)
    raw.close()
    c = served.server.counts
    assert wait_for(lambda: served.output.frames > frames + 10, 10.0)
    for _ in range(5):  # UDP: a request sent while the socket is still full is lost
        try:
            assert served.ask("/penpuppet/status", tries=1)["data"]["show"] == "shadow-play"
            break
        except AssertionError:
            continue
    else:
        raise AssertionError("no status after the flood")
    assert c.accepted + c.dropped == c.received and c.received > 1
    assert c.malformed == c.ignored == c.refused == 0


def test_the_outputs_end_in_their_safe_state() -> None:
    show = load_show("shadow-play")
    puppet = default_puppet(show.rig, "pca9685")
    bus = SimBus()
    backend = PCA9685Backend(bus, [0x40], [ch.address for ch in puppet.channels])
    output = PuppetOutput(show.rig, puppet, backend).start()
    server = OscServer(("127.0.0.1", 0))
    result = serve(show, [output], server, max_seconds=0.5)
    assert result.frames > 0 and not result.interrupted and output.stopped
    chip = bus.chips[0x40]
    assert output.frames > 0 and all(chip.pulse_us(n) == 0.0 for n in range(16))


def test_listen_takes_an_address_and_a_port_once() -> None:
    assert parse_listen("127.0.0.1") == ("127.0.0.1", 53100)
    assert parse_listen("0.0.0.0:9000") == ("0.0.0.0", 9000)
    assert parse_listen("[::1]:9000") == ("::1", 9000)
    assert parse_listen("10.0.0.2", 7000) == ("10.0.0.2", 7000)
    with pytest.raises(ValueError, match="name two ports"):
        parse_listen("10.0.0.2:9000", 7000)
    with pytest.raises(ValueError, match="a port from 0 to 65535"):
        parse_listen("10.0.0.2:99999")


def test_serve_as_a_user_runs_it_stops_on_sigterm_in_the_safe_state(tmp_path: Path) -> None:
    proc = subprocess.Popen(
        [*CLI, "serve", "shadow-play", "--osc", "0", "--output", "pca9685:sim"],
        stderr=subprocess.PIPE,
        text=True,
    )
    try:
        assert proc.stderr is not None
        first = proc.stderr.readline()
        assert first.startswith("penpuppet: serve shadow-play: OSC on 127.0.0.1:"), first
        port = int(first.split("127.0.0.1:")[1].split(",")[0])
        client = SimpleUDPClient("127.0.0.1", port)
        client.send_message("/penpuppet/status", [])
        reply = next(iter(client.get_messages(10.0)))
        assert json.loads(reply.params[0])["data"]["outputs"][0]["name"] == "pca9685"
        proc.terminate()
        rest = proc.stderr.read()
        assert proc.wait(10) == 0
    finally:
        if proc.poll() is None:
            proc.kill()
    assert "serve shadow-play: " in rest and "pca9685" in rest and "no faults" in rest
    assert "Traceback" not in rest


def test_serve_refuses_a_bad_listen_address_in_one_line() -> None:
    result = run_cli("serve", "shadow-play", "--listen", "10.0.0.2:1:2")
    assert result.returncode == 1 and "Traceback" not in result.stderr
    assert result.stderr.count("\n") == 1 and "not an address here" in result.stderr, result.stderr
    taken = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    taken.bind(("127.0.0.1", 0))
    try:
        port = str(taken.getsockname()[1])
        busy = run_cli("serve", "shadow-play", "--osc", port)
        assert busy.returncode == 1 and f"cannot listen on 127.0.0.1:{port}" in busy.stderr
    finally:
        taken.close()
    two = run_cli("serve", "shadow-play", "--listen", "127.0.0.1:9", "--osc", "10")
    assert two.returncode == 1 and "name two ports" in two.stderr


def test_each_frame_s_pose_goes_out_over_osc_to_a_listener() -> None:
    from pythonosc.dispatcher import Dispatcher
    from pythonosc.osc_server import ThreadingOSCUDPServer

    from penpuppet.control.osc import PoseOut
    from penpuppet.perform.layers import channels

    got: dict[str, list[tuple[Any, ...]]] = {"/penpuppet/pose": [], "/penpuppet/channels": []}
    dispatcher = Dispatcher()
    for address in got:
        dispatcher.map(address, lambda a, *args: got[a].append(args))
    listener = ThreadingOSCUDPServer(("127.0.0.1", 0), dispatcher)
    threading.Thread(target=listener.serve_forever, daemon=True).start()
    show = load_show("shadow-play")
    output, server = SimOutput(show.rig), OscServer(("127.0.0.1", 0))
    pose_out = PoseOut(listener.server_address, channels(show.rig))
    try:
        serve(show, [output], server, max_seconds=0.3, pose_out=pose_out)
        assert wait_for(lambda: len(got["/penpuppet/pose"]) == pose_out.sent, 5.0)
    finally:
        listener.shutdown()
        listener.server_close()
    assert got["/penpuppet/channels"][0] == channels(show.rig)
    last = got["/penpuppet/pose"][-1]
    assert output.last is not None and len(last) == output.last.values.size
    want = [*output.last.values[:2], *(math.degrees(v) for v in output.last.values[2:])]
    assert last == pytest.approx(want, abs=1e-4)  # float32 on the wire
    assert pose_out.sent == output.frames > 5


def test_a_pose_past_a_32_bit_float_goes_out_as_its_end() -> None:
    from pythonosc.osc_message import OscMessage

    from penpuppet.control.osc import FLOAT32, PoseOut

    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as listener:
        listener.bind(("127.0.0.1", 0))
        listener.settimeout(5.0)
        out = PoseOut(listener.getsockname(), ("root_x", "root_y", "j"))
        out.send(np.array([1e39, -1e39, 0.5]), 0.0)
        names, pose = OscMessage(listener.recv(2048)), OscMessage(listener.recv(2048))
        out.close()
    assert names.address == "/penpuppet/channels" and pose.address == "/penpuppet/pose"
    assert pose.params[:2] == pytest.approx([FLOAT32, -FLOAT32], rel=1e-6)
    assert pose.params[2] == pytest.approx(math.degrees(0.5), abs=1e-4)


def test_osc_out_needs_a_host_and_a_port() -> None:
    result = run_cli("serve", "shadow-play", "--osc-out", "9000")
    assert result.returncode == 1 and "--osc-out: expected HOST:PORT, got '9000'" in result.stderr
