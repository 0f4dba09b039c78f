"""MIDI ports by spec (``control/midi.py``) and ``penpuppet timecode``: a sender and a watcher,
each in a process of its own, over tcp: ports (this machine has no MIDI system: the ports by
name are tried only for their error)."""

from __future__ import annotations

import json
import socket
import subprocess
import threading
import time

import mido
import pytest

from conftest import CLI, run_cli
from penpuppet.control.midi import Input, MidiError, Output


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def wait_for(condition, seconds: float = 10.0) -> bool:
    end = time.monotonic() + seconds
    while time.monotonic() < end:
        if condition():
            return True
        time.sleep(0.01)
    return condition()


def test_a_tcp_output_reaches_every_client_and_outlives_one_that_leaves() -> None:
    spec = f"tcp:127.0.0.1:{free_port()}"
    out = Output(spec)
    got: dict[str, list[int]] = {"a": [], "b": []}
    a = Input(spec, lambda m, at: got["a"].append(m.frame_value))
    b = Input(spec, lambda m, at: got["b"].append(m.frame_value))
    try:
        for k in range(200):  # the clients connect meanwhile; each gets what came after
            out.send(mido.Message("quarter_frame", frame_type=k % 8, frame_value=k % 16))
            if out.clients == 2 and k > 20:
                break
            time.sleep(0.01)
        assert out.clients == 2
        b.close()
        for _ in range(5):
            out.send(mido.Message("quarter_frame", frame_type=0, frame_value=15))
            time.sleep(0.01)
        assert wait_for(lambda: got["a"][-5:] == [15] * 5)
        assert out.clients == 1
    finally:
        a.close()
        out.close()


def test_ports_that_cannot_be_opened_say_why() -> None:
    with pytest.raises(MidiError, match="expected tcp:HOST:PORT"):
        Output("tcp:localhost")
    with pytest.raises(MidiError, match=r"no MIDI system|no such MIDI"):
        Input("a port that is not there", lambda m, at: None)
    with socket.socket() as taken, pytest.raises(MidiError, match="cannot listen there"):
        taken.bind(("127.0.0.1", 0))
        taken.listen()  # another program listens there
        Output(f"tcp:127.0.0.1:{taken.getsockname()[1]}")


def test_timecode_send_and_watch_between_two_processes() -> None:
    spec = f"tcp:127.0.0.1:{free_port()}"
    sender = subprocess.Popen(
        [*CLI, "timecode", "send", spec, "--offset", "01:00:00:00", "--rate", "25", "--for", "6"],
        stdout=subprocess.DEVNULL,
        stderr=subprocess.PIPE,
        text=True,
    )
    try:
        watch = run_cli(
            "timecode", "watch", spec, "--offset", "01:00:00:00", "--for", "3", "--every", "0.25"
        )
    finally:
        sender.terminate()
        _, err = sender.communicate(timeout=10)
    assert watch.returncode == 0, watch.stderr
    lines = [json.loads(line) for line in watch.stdout.splitlines()]
    locked = [line for line in lines if line["state"] == "locked"]
    assert len(locked) >= 4, lines
    times = [line["show_time"] for line in locked]
    assert times == sorted(times) and times[-1] > times[0]
    assert all(line["timecode"].startswith("01:00:0") for line in locked)
    assert all(line["jumps"] == 0 and line["ignored"] == 0 for line in locked)
    assert "Traceback" not in err


def test_watching_silence_fails_loudly_and_bad_arguments_are_refused() -> None:
    quiet = run_cli("timecode", "watch", f"tcp:127.0.0.1:{free_port()}", "--for", "0.5")
    assert quiet.returncode == 1 and "no timecode locked" in quiet.stderr
    assert "waiting for the sender" in quiet.stderr and "Traceback" not in quiet.stderr
    bad = run_cli("timecode", "send", "tcp:127.0.0.1:9", "--offset", "00:00:61:00")
    assert bad.returncode == 1 and "--offset timecode '00:00:61:00'" in bad.stderr
    rate = run_cli("timecode", "send", "tcp:127.0.0.1:9", "--rate", "23")
    assert rate.returncode == 2 and "invalid choice" in rate.stderr
    ports = run_cli("timecode", "ports")
    assert ports.returncode in (0, 1) and "Traceback" not in ports.stderr
    if ports.returncode == 1:
        assert "no MIDI system here" in ports.stderr


def test_an_input_waits_for_a_sender_that_comes_later() -> None:
    spec = f"tcp:127.0.0.1:{free_port()}"
    said: list[str] = []
    got: list[float] = []
    inp = Input(spec, lambda m, at: got.append(at), say=said.append)
    try:
        assert wait_for(lambda: bool(said))
        assert "waiting for the sender" in said[0]
        out = Output(spec)
        stop = threading.Event()

        def send() -> None:
            while not stop.is_set():
                out.send(mido.Message("quarter_frame", frame_type=0, frame_value=1))
                time.sleep(0.01)

        t = threading.Thread(target=send)
        t.start()
        try:
            assert wait_for(lambda: len(got) > 3)
        finally:
            stop.set()
            t.join()
            out.close()
    finally:
        inp.close()


def test_a_client_joining_a_sender_midway_is_told_where_the_timecode_is() -> None:
    spec = f"tcp:127.0.0.1:{free_port()}"
    sender = subprocess.Popen(
        [*CLI, "timecode", "send", spec, "--offset", "01:00:59:00", "--for", "20"],
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
    )
    try:
        host, port = spec[4:].rsplit(":", 1)
        for _ in range(200):
            try:
                conn = socket.create_connection((host, int(port)), timeout=5)
                break
            except OSError:
                time.sleep(0.05)
        with conn:
            data = b""
            while len(data) < 10:
                data += conn.recv(10 - len(data))
        assert data[:5] == bytes([0xF0, 0x7F, 0x7F, 0x01, 0x01]) and data[9] == 0xF7
        assert data[5] & 0x1F == 1 and data[6] in (0, 1)  # 01:00:59 or just past it
    finally:
        sender.terminate()
        sender.wait(timeout=10)


def test_watch_stops_at_for_even_with_a_longer_every() -> None:
    port = f"tcp:127.0.0.1:{free_port()}"
    result = subprocess.run(
        [*CLI, "timecode", "watch", port, "--for", "0.5", "--every", "120"],
        check=False,
        capture_output=True,
        text=True,
        timeout=60,  # at --every it would take two minutes
    )
    assert result.returncode == 1 and len(result.stdout.splitlines()) == 1
