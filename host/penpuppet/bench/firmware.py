"""Firmware and link figures: the host build behind a pty (streaming, the failsafe), and the
real ELF in simavr (pulse error and jitter, a frame's cycles, the wire's rate, the frame
period with every channel at its widest, a STATUS flood, the pulse error under traffic)."""

from __future__ import annotations

import contextlib
import itertools
import json
import os
import random
import tempfile
import time

import serial

from penpuppet.bench.timing import Figures
from penpuppet.puppet.link import firmware
from penpuppet.puppet.link import protocol as lp
from penpuppet.puppet.link.driver import LinkBus


def bench_link(quick: bool = False) -> Figures:
    """The firmware's host build behind a pty. ``link_pty_rate_ratio``: target frames streamed as
    fast as the host can, received (every one counted) per second over what 115200 baud could
    carry; a pty has no baud, so this shows the core keeping up with a fast host, not a wire
    (``link_rate_ratio`` is the wire figure, from simavr). ``failsafe_ms``: from the last frame
    to the pulses stopping, with the failsafe set to 500 ms and relax."""
    if not firmware.available():
        return {"link_pty_rate_ratio": None, "failsafe_ms": None}
    pulses = os.path.join(tempfile.mkdtemp(), "pulses.jsonl")
    try:
        with firmware.running("native", pulses) as (path, _):
            return measure_link(path, pulses, quick)
    except (serial.SerialException, OSError):
        return {"link_pty_rate_ratio": None, "failsafe_ms": None}


def measure_link(path: str, pulses: str, quick: bool) -> Figures:
    bus = LinkBus(path)
    bus.open()
    bus.handshake()
    for ch in range(12):
        bus.command(lp.config_channel(ch, ch + 2, 600, 2400, 0, 1500))
    bus.command(lp.failsafe(500, "relax"))
    before = bus.status().good
    frame = lp.frame(0, lp.set_targets([3000 + ch for ch in range(12)]))
    count = 200 if quick else 2000
    t0 = time.perf_counter()
    for _ in range(count):
        bus.serial_port().write(frame)
    received = 0
    while received < count and time.perf_counter() - t0 < 10:
        received = bus.status().good - before - 1  # less this STATUS
        before += 1
    elapsed = time.perf_counter() - t0
    wire = 115200 / 10 / len(frame)
    figures: Figures = {
        "link_pty_frames_lost": count - received,
        "link_pty_rate_ratio": round(received / elapsed / wire, 1),
    }
    bus.serial_port().write(frame)  # the last frame; then the link goes quiet
    t_last = time.perf_counter()
    size, grew_at = os.path.getsize(pulses), t_last
    while time.perf_counter() - grew_at < 0.2 and time.perf_counter() - t_last < 3:
        time.sleep(0.002)
        now = os.path.getsize(pulses)
        if now != size:
            size, grew_at = now, time.perf_counter()
    figures["failsafe_ms"] = round(1000 * (grew_at - t_last), 1)
    bus.close()
    return figures


def bench_firmware(quick: bool = False) -> Figures:
    if not firmware.available() or firmware.build("simavr").returncode != 0:
        return dict.fromkeys(FIRMWARE_FIGURES)
    return bench_firmware_pulses(quick) | bench_firmware_frames(quick)


FIRMWARE_FIGURES = (
    "firmware_pulse_error_ticks",
    "firmware_pulse_jitter_ticks",
    "firmware_frame_cycles",
    "firmware_frame_cycles_max",
    "firmware_frame_cpu_cycles",
    "link_rate_ratio",
    "link_frames_lost",
)


def bench_firmware_frames(quick: bool = False) -> Figures:
    """The real ELF in simavr, 12 channels configured, 12-channel target frames written back to
    back at 115200 baud (the harness's wire model), every byte's cost profiled in CPU cycles.
    ``firmware_frame_cycles``: from a frame's last byte reaching the UART to its targets
    applied (the byte taken, the frame checked, the targets set): the median, and the worst
    (``_max``: a byte that arrives while the main loop runs its 20 ms frame waits for it).
    ``firmware_frame_cpu_cycles``: all the CPU time one frame costs, every byte's interrupt and
    parsing included (a frame lasts 31 x 1389 cycles on the wire). ``link_rate_ratio``: frames
    applied per simulated second over what 115200 baud carries; ``link_frames_lost``: frames
    sent and not applied (from the firmware's own count)."""
    folder = tempfile.mkdtemp()
    profile = os.path.join(folder, "profile.jsonl")
    count = 50 if quick else 300
    frames = [
        lp.frame(0, lp.set_targets([2000 + 7 * i + ch for ch in range(12)])) for i in range(count)
    ]
    size = len(frames[0])
    with firmware.running("simavr", profile=profile) as (path, _):
        bus = LinkBus(path)
        bus.open()
        bus.handshake()
        for ch in range(12):
            bus.command(lp.config_channel(ch, ch + 2, 600, 2400, 0, 1500))
        before = bus.status().good
        with open(profile) as f:
            start = sum(1 for _ in f)  # the lines so far are the set-up's
        bus.serial_port().write(b"".join(frames))
        need = start + count * size
        rows: list[str] = []
        deadline = time.monotonic() + 60
        while len(rows) < need and time.monotonic() < deadline:
            time.sleep(0.05)
            with open(profile) as f:
                rows = f.readlines()
        applied = bus.status().good - before - 1  # less this STATUS
        bus.close()
    if len(rows) < need:
        return dict.fromkeys(FIRMWARE_FIGURES[2:])
    got = [json.loads(line) for line in rows[start:need]]
    last = [got[(k + 1) * size - 1] for k in range(count)]
    latency = sorted(r["done"] - r["arrived"] for r in last)
    cpu = sorted(
        sum(r["isr"] + r["core"] for r in got[k * size : (k + 1) * size]) for k in range(count)
    )
    # from the first frame's last byte on the wire to the last frame applied: the wire paces
    # the arrivals, so a first frame applied late cannot make the rate look above the wire's
    span_s = (last[-1]["done"] - last[0]["arrived"]) / 16e6
    return {
        "firmware_frame_cycles": latency[count // 2],
        "firmware_frame_cycles_max": latency[-1],
        "firmware_frame_cpu_cycles": cpu[count // 2],
        "link_rate_ratio": round((count - 1) / span_s / (115200 / 10 / size), 3),
        "link_frames_lost": count - applied,
    }


def bench_firmware_pulses(quick: bool = False) -> Figures:
    """The real ELF in simavr, 11 of 12 channels configured, targets streamed every 20 ms: each
    pulse's error against its target and each channel's spread, in timer ticks (0.5 us)."""
    pulses = os.path.join(tempfile.mkdtemp(), "pulses.jsonl")
    want = [2000 + 150 * i for i in range(12)]
    with firmware.running("simavr", pulses) as (path, _):  # simavr's chatter: not shown
        bus = LinkBus(path)
        bus.open()
        bus.handshake()
        configured = [c for c in range(12) if c != 3]
        for ch in configured:
            bus.command(lp.config_channel(ch, ch + 2, 600, 2400, 0, 1500))
        # Stream targets until every channel has pulsed `enough` times at its target (within
        # 5 us, the soft start over): simulated time runs slower than the wall clock on a busy
        # machine, so a fixed number of wall-clock frames may end inside the ramp.
        enough = 20 if quick else 50
        by: dict[int, list[float]] = {}
        arrived = dict.fromkeys(configured, 0)
        deadline = time.monotonic() + 30
        partial = ""  # a line the harness is still writing
        with open(pulses) as f:
            while min(arrived.values()) < enough and time.monotonic() < deadline:
                bus.targets(want)
                time.sleep(0.02)
                *lines, partial = (partial + f.read()).split("\n")
                for line in lines:
                    r = json.loads(line)
                    by.setdefault(r["channel"], []).append(r["width_us"])
                    if abs(r["width_us"] - want[r["channel"]] / 2) <= 5:
                        arrived[r["channel"]] += 1
        bus.close()
    if min(arrived.values()) < enough:
        return {"firmware_pulse_error_ticks": None, "firmware_pulse_jitter_ticks": None}
    error = jitter = 0.0
    for ch, widths in by.items():
        recent = widths[-20:]
        error = max(error, max(abs(w - want[ch] / 2) for w in recent))
        jitter = max(jitter, max(recent) - min(recent))
    return {
        "firmware_pulse_error_ticks": round(error / 0.5, 3),
        "firmware_pulse_jitter_ticks": round(jitter / 0.5, 3),
    }


def bench_firmware_safety(quick: bool = False) -> Figures:
    """The real ELF in simavr, in simulated time. ``firmware_frame_period_us_max``: the longest
    period of any channel with all 12 at 2500 us (20,000 the promise, to a tick).
    ``status_flood_resets``: watchdog resets after STATUS requests back to back at the full
    wire rate (10 s; 2 s quick). ``firmware_pulse_error_us_max``: the worst pulse against its
    target over a run under traffic (targets every 20 ms, STATUS requests and noise between;
    60 s of pulses, 5 s quick), the figure PROTOCOL.md promises."""
    if not firmware.available() or firmware.build("simavr").returncode != 0:
        return dict.fromkeys(
            ("firmware_frame_period_us_max", "status_flood_resets", "firmware_pulse_error_us_max")
        )
    folder = tempfile.mkdtemp()

    def rows(path: str) -> list[dict]:
        with open(path) as f:
            return [json.loads(x) for x in f.read().split("\n")[:-1] if x.strip()]

    def session(want: list[int], seconds: float, noise: bool) -> tuple[list[dict], lp.StatusReport]:
        pulses = os.path.join(folder, f"pulses-{len(os.listdir(folder))}.jsonl")
        rng = random.Random(12)
        with firmware.running("simavr", pulses) as (path, _):
            bus = LinkBus(path)
            bus.open()
            bus.handshake()
            for ch in range(12):
                bus.command(lp.config_channel(ch, ch + 2, 500, 2500, 0, 1500))
            bus.command(lp.failsafe(60_000, "hold"))
            deadline = time.monotonic() + 10 * seconds + 60  # bounds a stall only
            got: list[dict] = []
            while time.monotonic() < deadline:
                bus.targets(want)
                if noise:
                    noisy = bytes(rng.getrandbits(8) for _ in range(8))
                    bus.serial_port().write(lp.frame(3, lp.status()) + noisy)
                time.sleep(0.02)
                got = rows(pulses)
                if got and got[-1]["t_us"] - got[0]["t_us"] >= seconds * 1e6 + 200_000:
                    break
            status = bus.status()
            bus.close()
        return got, status

    # 12 x 2500 us: the widths sum to 30 ms; each bank's six fit its own 20 ms frame
    got, _ = session([5000] * 12, 1.0 if quick else 3.0, noise=False)
    period = 0.0
    for ch in range(12):
        t = [r["t_us"] for r in got if r["channel"] == ch and r["width_us"] > 2499]
        period = max([period] + [b - a for a, b in itertools.pairwise(t[5:])])
    # the pulse error: distinct widths on every channel, traffic all along
    want = [1200 + 290 * ch for ch in range(12)]
    got, _ = session(want, 5.0 if quick else 60.0, noise=True)
    settled = got[0]["t_us"] + 200_000 if got else 0
    error = max(
        (abs(r["width_us"] - want[r["channel"]] / 2) for r in got if r["t_us"] > settled),
        default=None,
    )
    # the flood
    seconds = 2.0 if quick else 10.0
    pulses = os.path.join(folder, "flood.jsonl")
    with firmware.running("simavr", pulses) as (path, _):
        bus = LinkBus(path)
        bus.open()
        bus.handshake()
        for ch in range(12):
            bus.command(lp.config_channel(ch, ch + 2, 600, 2400, 0, 1500))
        request = lp.frame(1, lp.status())
        flood = request * int(seconds * 11520 / len(request))
        fd = os.open(path, os.O_RDWR | os.O_NOCTTY | os.O_NONBLOCK)
        at = 0
        while at < len(flood):
            try:
                at += os.write(fd, flood[at : at + 4096])
            except BlockingIOError:
                time.sleep(0.002)
            with contextlib.suppress(BlockingIOError):
                os.read(fd, 65536)  # the replies that made it: read, not kept
        os.close(fd)
        after = None
        for _ in range(300):
            try:
                after = bus.status()
                break
            except Exception:  # still behind the flood: ask again
                time.sleep(0.1)
        bus.close()
    return {
        "firmware_frame_period_us_max": round(period, 3) if period else None,
        "status_flood_resets": after.watchdog_resets if after else None,
        "firmware_pulse_error_us_max": round(error, 4) if error is not None else None,
    }
