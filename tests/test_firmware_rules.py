"""The firmware's rules checked on what it really does, on both engines (the real ELF in simavr
and the Linux build): every exchange vector byte for byte through the pty, a flood of STATUS
requests that must not reset it, and the pins themselves (speed, frame period, soft resume,
the failsafe under telemetry). Simulated time only: nothing here is timed by the wall clock."""

from __future__ import annotations

import json
import os
import threading
import time
from pathlib import Path

import numpy as np
import pytest
from test_link_protocol import exchange_vectors

from penpuppet.puppet.link import firmware
from penpuppet.puppet.link import protocol as p
from penpuppet.puppet.link.driver import LinkBus

ENGINES = ["simavr", "native"]
WIRE_BYTES_PER_S = 115200 / 10


@pytest.fixture(params=ENGINES)
def engine(request) -> str:
    return request.param


def read_pulses(path: Path) -> list[dict]:
    """The pulses written so far, less a last line the engine may still be writing."""
    lines = path.read_text().split("\n")[:-1] if path.exists() else []
    return [json.loads(x) for x in lines if x.strip()]


def replies_to(bus: LinkBus, data: bytes, wait_s: float = 20.0) -> bytes:
    """Every byte the firmware sends in answer to `data`: `data` is followed by a STATUS with a
    seq of its own, and what comes before that STATUS's report is the answer."""
    marker = 14
    bus.serial.reset_input_buffer()
    bus.serial.write(data + p.frame(marker, p.status()))
    got, parser, frames = b"", p.Parser(), []
    deadline = time.monotonic() + wait_s  # a bound on a hang only; the check is the bytes
    while time.monotonic() < deadline:
        chunk = bus.serial.read(256)
        if not chunk:
            time.sleep(0.002)
            continue
        got += chunk
        for f in parser.feed(chunk):
            frames.append(f)
            if f.seq == marker and f.payload[:1] == bytes([p.STATUS_REPORT]):
                return b"".join(p.frame(x.seq, x.payload) for x in frames[:-1])
    raise AssertionError(f"no answer to the marker STATUS; got {got.hex()}")


def configure_all(bus: LinkBus) -> None:
    for ch in range(12):  # the vectors' setup=all
        bus.command(p.config_channel(ch, ch + 2, 500, 2500, 0, 1500))


def test_every_exchange_vector_byte_for_byte(engine) -> None:
    with firmware.running(engine) as (path, _):
        bus = LinkBus(path)
        bus.open()
        bus.handshake()
        vectors = exchange_vectors()
        for setup in ("none", "all"):
            if setup == "all":
                configure_all(bus)
            for name, data, want, needs in vectors:
                if needs == setup:
                    got = replies_to(bus, data)
                    assert got == want, (engine, name, got.hex(), want.hex())
        bus.close()


def flood(path: str, requests: bytes) -> int:
    """Writes `requests` as fast as the pty takes them while reading (and counting) whatever
    comes back; returns the bytes read."""
    fd = os.open(path, os.O_RDWR | os.O_NOCTTY | os.O_NONBLOCK)
    got, done = [0], threading.Event()

    def reader() -> None:
        while not done.is_set():
            try:
                got[0] += len(os.read(fd, 4096))
            except BlockingIOError:
                time.sleep(0.001)

    thread = threading.Thread(target=reader, daemon=True)
    thread.start()
    try:
        at = 0
        while at < len(requests):
            try:
                at += os.write(fd, requests[at : at + 4096])
            except BlockingIOError:
                time.sleep(0.002)
        return got[0]
    finally:
        done.set()
        thread.join()
        os.close(fd)


def status_after(bus: LinkBus, tries: int = 200) -> p.StatusReport:
    """The status once the firmware has worked through what was queued before it."""
    for _ in range(tries):
        try:
            return bus.command(p.status())
        except Exception:  # the request waits behind the flood: ask again
            time.sleep(0.1)
    raise AssertionError("the firmware never answered again")


def test_ten_seconds_of_status_requests_at_wire_rate_reset_nothing(engine, tmp_path) -> None:
    pulses = tmp_path / "pulses.jsonl"
    with firmware.running(engine, str(pulses)) as (path, _):
        bus = LinkBus(path)
        bus.open()
        bus.handshake()
        for ch in range(12):
            bus.command(p.config_channel(ch, ch + 2, 600, 2400, 0, 1500))
        bus.targets([3000] * 12)
        before = bus.command(p.status())
        request = p.frame(1, p.status())
        count = int(10 * WIRE_BYTES_PER_S / len(request))  # 10 s of the wire, back to back
        flood(path, request * count)
        after = status_after(bus)
        deadline = time.monotonic() + 5  # (the Linux build is through it at once: a few frames)
        while len(read_pulses(pulses)) < 36 and time.monotonic() < deadline:
            time.sleep(0.02)
        bus.close()
    assert after.watchdog_resets == 0 and after.configured  # no reset: its configuration kept
    assert after.good - before.good >= count  # every request was read
    if engine == "simavr":  # the wire took 10 s of simulated time to carry them
        assert after.uptime_ms - before.uptime_ms >= 10_000
        # most replies could not fit on the wire (29 bytes out for every 6 in): dropped, counted
        assert after.replies_dropped > count / 2
    rows = [r for r in read_pulses(pulses) if r["channel"] == 0]
    t = np.array([r["t_us"] for r in rows])
    assert t[-1] - t[0] >= 10e6 if engine == "simavr" else len(t) >= 3
    # the pulses went on, every 20 ms, all through it (the failsafe holds: they never stop)
    assert np.diff(t).max() <= 20_000 + 1.0
