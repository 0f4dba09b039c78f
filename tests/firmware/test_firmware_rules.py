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
    """The status once the firmware has worked through what was queued before it: two answers
    in a row whose count of good frames differs by one (the request between them alone). A
    single answer may be to a request of the flood's still on its way (the same request)."""
    last: p.StatusReport | None = None
    for _ in range(tries):
        try:
            now = bus.command(p.status())
        except Exception:  # the request waits behind the flood: ask again
            time.sleep(0.1)
            continue
        if last is not None and now.good - last.good == 1:
            return now
        last = now
        time.sleep(0.05)
    raise AssertionError("the firmware never worked through the flood")


def test_three_seconds_of_status_requests_at_wire_rate_reset_nothing(engine, tmp_path) -> None:
    """Twelve watchdog periods (250 ms) of requests back to back: 3 s of wire, not more, as
    simavr takes about 6 s of the suite's time for each second of it."""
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
        count = int(3 * WIRE_BYTES_PER_S / len(request))  # 3 s of the wire, back to back
        flood(path, request * count)
        after = status_after(bus)
        deadline = time.monotonic() + 5  # (the Linux build is through it at once: a few frames)
        while len(read_pulses(pulses)) < 36 and time.monotonic() < deadline:
            time.sleep(0.02)
        bus.close()
    assert after.watchdog_resets == 0 and after.configured  # no reset: its configuration kept
    assert after.good - before.good >= count  # every request was read (and ours)
    if engine == "simavr":  # the wire took 3 s of simulated time to carry them
        assert after.uptime_ms - before.uptime_ms >= 3_000
        # most replies could not fit on the wire (29 bytes out for every 6 in): dropped, counted
        assert after.replies_dropped > count / 2
    rows = [r for r in read_pulses(pulses) if r["channel"] == 0]
    t = np.array([r["t_us"] for r in rows])
    assert t[-1] - t[0] >= 3e6 if engine == "simavr" else len(t) >= 3
    # the pulses went on, every 20 ms, all through it (the failsafe holds: they never stop)
    assert np.diff(t).max() <= 20_000 + 0.5 + JITTER_US[engine]  # a tick, the edge's latency


# an edge's interrupt latency under traffic: the worst seen in simavr is 1.06 us (a receive
# interrupt just before a compare); PROTOCOL.md promises a pulse within 2 us
JITTER_US = {"simavr": 1.5, "native": 0.0}


def stream_until(bus: LinkBus, pulses: Path, targets, done, extra=None, limit_s: float = 60):
    """Streams `targets` every 20 ms (and `extra` bytes, if any) until done(rows) holds; the
    limit only bounds a failure (simulated time runs free of the wall clock)."""
    deadline = time.monotonic() + limit_s
    while time.monotonic() < deadline:
        if targets is not None:
            bus.targets(targets)
        if extra:
            bus.serial.write(extra)
        time.sleep(0.02)
        rows = read_pulses(pulses)
        if done(rows):
            return rows
    raise AssertionError("the pulses never got there")


def channel(rows: list[dict], ch: int) -> tuple[np.ndarray, np.ndarray]:
    mine = [r for r in rows if r["channel"] == ch]
    return np.array([r["t_us"] for r in mine]), np.array([r["width_us"] for r in mine])


def test_twelve_channels_at_2500_us_keep_a_20_ms_frame_and_a_true_clock(engine, tmp_path):
    pulses = tmp_path / "pulses.jsonl"
    with firmware.running(engine, str(pulses)) as (path, _):
        bus = LinkBus(path)
        bus.open()
        bus.handshake()
        for ch in range(12):
            bus.command(p.config_channel(ch, ch + 2, 500, 2500, 0, 1500))

        def wide(rows) -> bool:
            return all(
                (w >= 2500 - 1).sum() >= 30 for w in (channel(rows, ch)[1] for ch in range(12))
            )

        before = stream_until(bus, pulses, [5000] * 12, wide)
        status = bus.command(p.status())
        after = read_pulses(pulses)
        bus.close()
    for ch in range(12):
        t, w = channel(before, ch)
        t, w = t[w >= 2500 - 1][-25:], w[w >= 2500 - 1][-25:]
        # every channel pulses every 20 ms, to a tick (0.5 us), though the widths sum to 30 ms
        assert np.abs(np.diff(t) - 20_000).max() <= 0.5 + JITTER_US[engine], (ch, np.diff(t))
        assert np.abs(w - 2500).max() <= 0.5 + JITTER_US[engine], (ch, w)
    if engine == "simavr":  # millis() true to the timer: the uptime is the simulated time
        # (counted as each frame begins: up to a frame ahead, PROTOCOL.md says; and the last
        # pulse logged may be a frame older than the STATUS)
        assert before[-1]["t_us"] <= status.uptime_ms * 1000 <= after[-1]["t_us"] + 40_000


def test_speed_130_us_a_second_is_exactly_that_on_the_pins(engine, tmp_path) -> None:
    pulses = tmp_path / "pulses.jsonl"
    with firmware.running(engine, str(pulses)) as (path, _):
        bus = LinkBus(path)
        bus.open()
        bus.handshake()
        bus.command(p.config_channel(0, 2, 1000, 2000, 130, 1500))
        bus.command(p.failsafe(60_000, "hold"))  # a stalled test machine must not stop the ramp
        rows = stream_until(bus, pulses, [4000], lambda rows: len(channel(rows, 0)[1]) >= 160)
        bus.close()
    _, w = channel(rows, 0)
    w = w[(w > 1500 + 3) & (w < 2000 - 3)]  # the ramp, its ends left out
    assert len(w) >= 100
    slack = 0.5 + 2 * JITTER_US[engine]  # one tick of rounding, the two edges' latency
    for n in (1, 2, 5, 10, 25, 50):  # over any n frames: at most n x 2.6 us
        moved = w[n:] - w[:-n]
        assert moved.max() <= n * 2.6 + slack, (n, moved.max())
        assert moved.min() >= n * 2.6 - slack, (n, moved.min())  # and no slower


def test_resuming_after_a_failsafe_is_as_soft_as_starting_under_telemetry(engine, tmp_path):
    # 1200 us/s: 24 us a frame. The host streams far targets with telemetry between, goes quiet
    # on targets while its STATUS requests go on (the failsafe must still come), comes back.
    pulses = tmp_path / "pulses.jsonl"
    with firmware.running(engine, str(pulses)) as (path, _):
        bus = LinkBus(path)
        bus.open()
        bus.handshake()
        bus.command(p.config_channel(0, 2, 1000, 2000, 1200, 1500))
        bus.command(p.failsafe(200, "relax"))
        telemetry = p.frame(2, p.status()) * 3
        stops = 0
        for goal in (4000, 2000, 4000):

            def moved(rows, goal=goal) -> bool:
                w = channel(rows, 0)[1]
                return len(w) > 0 and abs(w[-1] - goal / 2) > 100 and len(w) > 10

            stream_until(bus, pulses, [goal], lambda rows: len(channel(rows, 0)[1]) > 0)
            for _ in range(6):  # a few frames toward it
                bus.targets([goal])
                bus.serial.write(telemetry)
                time.sleep(0.02)
            count = len(read_pulses(pulses))

            def stopped(rows, count=count) -> bool:  # relaxed: no new pulse for 300 ms
                t, _ = channel(rows, 0)
                return len(rows) > count and t[-1] + 300_000 < simulated_now(bus)

            stream_until(bus, pulses, None, stopped, extra=telemetry)
            stops += 1
        status = bus.command(p.status())
        bus.close()
    assert status.failsafes == stops  # telemetry did not keep the failsafe off
    t, w = channel(read_pulses(pulses), 0)
    assert (np.diff(t) > 100_000).sum() >= 2  # the pulses did stop, and came back
    steps = np.abs(np.diff(w))
    assert steps.max() <= 24 + 0.5 + 2 * JITTER_US[engine], steps.max()


def simulated_now(bus: LinkBus) -> float:
    """The firmware's own clock, in us (its uptime; true to the timer)."""
    return bus.command(p.status()).uptime_ms * 1000.0
