"""``penpuppet bench``: speed figures, one flat JSON object, peers measured in the same run.

Each figure group is a function returning a dict of figures; ``--only PREFIX`` runs the groups
that make figures with that prefix. Figures are reported, never asserted: machines are noisy.
"""

from __future__ import annotations

import math
import random
import statistics
import time
from collections.abc import Callable, Iterable
from typing import Any

import numpy as np

from penpuppet.rig import load_rig, solve_ik
from penpuppet.rig.kinematics import joint_positions
from penpuppet.rig.reference import (
    chain_rig,
    pen_path,
    reference_residual,
    shadow_goals,
    singular_cases,
)

Figures = dict[str, Any]


def reachable_goals(links: int, count: int, seed: int) -> list[tuple[float, float]]:
    """Points drawn uniformly from the disc the chain can reach (kept off its very rim)."""
    rng = random.Random(seed)
    goals = []
    for _ in range(count):
        r = 0.98 * links * math.sqrt(rng.random())
        a = rng.uniform(-math.pi, math.pi)
        goals.append((r * math.cos(a), r * math.sin(a)))
    return goals


def _median_us(samples_ns: list[int]) -> float:
    return statistics.median(samples_ns) / 1000.0


def _p99_us(samples_ns: list[int]) -> float:
    ordered = sorted(samples_ns)
    return ordered[min(len(ordered) - 1, math.ceil(0.99 * len(ordered)) - 1)] / 1000.0


def _time_chain(links: int, goals: list[tuple[float, float]], max_iterations: int) -> Figures:
    rig = chain_rig(links)
    tip = f"j{links}"
    times, iters, ok = [], [], 0
    for g in goals:
        t0 = time.perf_counter_ns()
        result = solve_ik(rig, rig.rest, {tip: g}, tolerance=1e-3, max_iterations=max_iterations)
        times.append(time.perf_counter_ns() - t0)
        iters.append(result.iterations)
        ok += result.converged
    return {
        "us": _median_us(times),
        "iterations": statistics.median(iters),
        "converged": ok / len(goals),
    }


def bench_ik(quick: bool = False) -> Figures:
    goals6 = reachable_goals(6, 50 if quick else 200, seed=6)
    chain6 = _time_chain(6, goals6, 500)
    figures: Figures = {
        "ik_chain6_us": round(chain6["us"], 2),
        "ik_chain6_iterations": chain6["iterations"],
        "ik_chain6_converged": chain6["converged"],
    }
    peer = _ikpy_chain_us(goals6[: 20 if quick else len(goals6)])
    figures["ikpy_chain6_us"] = None if peer is None else round(peer, 1)
    figures["ik_chain6_speedup"] = None if peer is None else round(peer / chain6["us"], 1)

    drag = _child_drag(100 if quick else 500)
    figures.update(drag)

    chain100 = _time_chain(100, reachable_goals(100, 10 if quick else 50, seed=100), 20000)
    figures["ik_chain100_us"] = round(chain100["us"], 1)
    figures["ik_chain100_iterations"] = chain100["iterations"]
    figures["ik_chain100_converged"] = chain100["converged"]
    figures.update(_ik_surety(40 if quick else 400))
    return figures


def _ik_surety(count: int) -> Figures:
    """``ik_limited_success``: the share of random reachable goals on ``shadow`` (joint
    limits) that the IK solves, and ``ik_reference_success`` the same share for scipy's
    bounded least squares from rest, in the same run (target: ours at least 0.995).
    ``ik_singular_converged``: the share of straight chains with the goal on their own line
    that converge (target 1)."""
    from penpuppet.rig import solve_ik

    rig = load_rig("shadow")
    tol = 1e-3 * rig.mean_link_length
    ours = ref = 0
    times = []
    cases = shadow_goals(count, seed=14)
    for targets, pins in cases:
        t0 = time.perf_counter_ns()
        result = solve_ik(rig, rig.rest, targets, pinned=pins)
        times.append(time.perf_counter_ns() - t0)
        ours += result.converged
        ref += reference_residual(rig, targets, pins) < tol
    singular = [solve_ik(r, r.rest, g).converged for r, g in singular_cases()]
    return {
        "ik_limited_success": round(ours / len(cases), 4),
        "ik_reference_success": round(ref / len(cases), 4),
        "ik_limited_us": round(_median_us(times), 1),
        "ik_limited_p99_us": round(_p99_us(times), 1),
        "ik_singular_converged": round(sum(singular) / len(singular), 4),
    }


def _ikpy_chain_us(goals: list[tuple[float, float]]) -> float | None:
    """ikpy on the same planar chain (its solver: scipy least squares), median microseconds."""
    try:
        from ikpy.chain import Chain
        from ikpy.link import OriginLink, URDFLink
    except ImportError:
        return None
    links: list[Any] = [OriginLink()]
    for i in range(6):
        links.append(
            URDFLink(
                name=f"j{i}",
                origin_translation=[1.0 if i else 0.0, 0.0, 0.0],
                origin_orientation=[0.0, 0.0, 0.0],
                rotation=[0.0, 0.0, 1.0],
            )
        )
    links.append(
        URDFLink(
            name="tip",
            origin_translation=[1.0, 0.0, 0.0],
            origin_orientation=[0.0, 0.0, 0.0],
            joint_type="fixed",
        )
    )
    mask = [False] + [True] * 6 + [False]
    import warnings

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        chain = Chain(links, active_links_mask=mask)
        start = np.zeros(len(links))
        times = []
        for gx, gy in goals:
            t0 = time.perf_counter_ns()
            chain.inverse_kinematics(target_position=[gx, gy, 0.0], initial_position=start)
            times.append(time.perf_counter_ns() - t0)
    return _median_us(times)


def _child_drag(samples: int) -> Figures:
    rig = load_rig("child")
    hand = joint_positions(rig, rig.rest)["hand_l"]
    path = pen_path((hand[0] - 6.0, hand[1] + 14.0), 18.0, samples)
    pose, times, iters = rig.rest, [], []
    for point in path:
        t0 = time.perf_counter_ns()
        result = solve_ik(rig, pose, {"hand_l": point})
        times.append(time.perf_counter_ns() - t0)
        pose = result.pose
        iters.append(result.iterations)
    return {
        "ik_child_drag_us": round(_median_us(times), 2),
        "ik_child_drag_p99_us": round(_p99_us(times), 2),
        "ik_child_drag_iterations": statistics.median(iters),
    }


def bench_cli(quick: bool = False) -> Figures:
    """Process start to exit for ``penpuppet --version`` (target 300 ms)."""
    import subprocess
    import sys

    times = []
    for _ in range(3 if quick else 10):
        t0 = time.perf_counter_ns()
        subprocess.run(
            [sys.executable, "-m", "penpuppet", "--version"], check=True, capture_output=True
        )
        times.append(time.perf_counter_ns() - t0)
    return {"cli_start_ms": round(statistics.median(times) / 1e6, 1)}


def _random_key_set(count: int, seed: int, interpolator: str = "rbf"):
    """``count`` keys of random child poses on a large panel, as a heavy user might bind."""
    from penpuppet.perform.keys import KeySet
    from penpuppet.rig import Pose

    rig = load_rig("child")
    rng = np.random.default_rng(seed)
    side = math.ceil(math.sqrt(count))
    blocks = rng.permutation(side * side)[:count]
    ks = KeySet("bench", side, side, interpolator=interpolator)
    keys = []
    from penpuppet.perform.keys import Key

    for b in blocks:
        values = rig.rest.values + rng.normal(0.0, 0.4, rig.rest.values.size)
        keys.append(Key((int(b % side), int(b // side)), Pose(values)))
    return rig, ks.__class__(ks.name, side, side, tuple(keys), interpolator)


def bench_keys(quick: bool = False) -> Figures:
    from penpuppet.perform.keys import compile_key_set

    figures: Figures = {}
    _, ks100 = _random_key_set(100, seed=1)
    fits = []
    for _ in range(5 if quick else 30):
        t0 = time.perf_counter_ns()
        compile_key_set(ks100)
        fits.append(time.perf_counter_ns() - t0)
    figures["rbf_fit_100keys_ms"] = round(statistics.median(fits) / 1e6, 3)
    _, ks1000 = _random_key_set(1000, seed=2)
    mapper = compile_key_set(ks1000)
    rng = np.random.default_rng(7)
    pts = rng.uniform(0.05, 0.95, size=(200 if quick else 2000, 2))
    evals = []
    for x, y in pts:
        t0 = time.perf_counter_ns()
        mapper(float(x), float(y))
        evals.append(time.perf_counter_ns() - t0)
    figures["rbf_eval_1000keys_us"] = round(_median_us(evals), 2)
    try:
        from scipy.interpolate import RBFInterpolator
    except ImportError:
        figures["scipy_rbf_fit_100keys_ms"] = figures["scipy_rbf_eval_1000keys_us"] = None
        return figures

    # the peer fits the same features (root, then cos and sin of every angle)
    def features(ks):
        v = np.array([k.pose.values for k in ks.keys])
        return np.array([ks.centre(k.block) for k in ks.keys]), np.concatenate(
            (v[:, :2], np.cos(v[:, 2:]), np.sin(v[:, 2:])), axis=1
        )

    p100, f100 = features(ks100)
    fits = []
    for _ in range(5 if quick else 30):
        t0 = time.perf_counter_ns()
        RBFInterpolator(p100, f100, kernel="linear", degree=1)
        fits.append(time.perf_counter_ns() - t0)
    figures["scipy_rbf_fit_100keys_ms"] = round(statistics.median(fits) / 1e6, 3)
    p1000, f1000 = features(ks1000)
    peer = RBFInterpolator(p1000, f1000, kernel="linear", degree=1)
    evals = []
    for x, y in pts[: len(pts) // 4]:
        q = np.array([[x, y]])
        t0 = time.perf_counter_ns()
        peer(q)
        evals.append(time.perf_counter_ns() - t0)
    figures["scipy_rbf_eval_1000keys_us"] = round(_median_us(evals), 2)
    # peer time over ours: above 1, penpuppet is the faster
    figures["rbf_fit_speedup_vs_scipy"] = round(
        figures["scipy_rbf_fit_100keys_ms"] / figures["rbf_fit_100keys_ms"], 2
    )
    figures["rbf_eval_speedup_vs_scipy"] = round(
        figures["scipy_rbf_eval_1000keys_us"] / figures["rbf_eval_1000keys_us"], 2
    )
    return figures


def bench_pipeline(quick: bool = False) -> Figures:
    """One pen sample -> key-set interpolation -> 3-layer composition -> pose, on ``child``."""
    from penpuppet.perform.layers import Composer, Layer, LiveInput
    from penpuppet.perform.takes import DirectTake, PenTake, Samples
    from penpuppet.show.files import load_show

    show = load_show("long-jump")
    walk = load_show("walk")
    stride = walk.key_set("stride")
    swing = walk.layer("limbs").takes[0]
    n = 800
    t = np.arange(n) / 200
    travel = Samples.of(t, 40 * t, 3 * np.sin(t), np.ones(n), np.ones(n))
    layers = [
        Layer("body", show.layer("body").takes, show.layer("body").mask),
        Layer(
            "arms",
            (PenTake("stride", 0.0, swing.samples),),
            frozenset({"hand_l", "elbow_l"}),
            "additive",
            0.5,
        ),
        Layer("travel", (DirectTake("neck", 0.0, travel),), frozenset({"root_x", "root_y"})),
    ]
    composer = Composer(show.rig, (*show.key_sets, stride), layers)
    times = []
    count = 500 if quick else 5000
    for k in range(count):
        x = 0.5 + 0.45 * math.sin(k / 37)
        y = 0.25 + 0.2 * math.sin(k / 23)
        tt = (k % 600) / 200
        t0 = time.perf_counter_ns()
        composer.pose_at(tt, LiveInput("body", x, y, 0.8, key_set="jump"))
        times.append(time.perf_counter_ns() - t0)
    return {"pipeline_us": round(_median_us(times), 2), "pipeline_p99_us": round(_p99_us(times), 2)}


def bench_show(quick: bool = False) -> Figures:
    """Loading a show holding an hour-long 200 Hz take, and that show's memory."""
    import os
    import tempfile
    import tracemalloc

    from penpuppet.perform.takes import PenTake, Samples
    from penpuppet.show.files import load_show, save_show

    show = load_show("walk")
    n = (60 if quick else 3600) * 200
    t = np.arange(n) / 200
    samples = Samples.of(
        t, 0.5 + 0.4 * np.sin(t), 0.5 + 0.1 * np.cos(t), np.full(n, 0.7), np.ones(n)
    )
    long = show.with_take("limbs", PenTake("stride", 4.0, samples))
    with tempfile.TemporaryDirectory() as folder:
        path = os.path.join(folder, "hour.json")
        save_show(long, path)
        times = []
        for _ in range(3):
            t0 = time.perf_counter_ns()
            load_show(path)
            times.append(time.perf_counter_ns() - t0)
        tracemalloc.start()
        loaded = load_show(path)
        current, _ = tracemalloc.get_traced_memory()
        tracemalloc.stop()
        del loaded
    key = "show_load_1min_ms" if quick else "show_load_1h_ms"
    return {
        key: round(statistics.median(times) / 1e6, 1),
        ("show_1min_mb" if quick else "show_1h_mb"): round(current / 2**20, 1),
    }


class _NullPort:
    """Where the SDK writes when only its packet building is measured."""

    is_using = False
    is_open = True
    written = 0

    def clearPort(self) -> None:
        pass

    def writePort(self, packet) -> int:
        self.written += len(packet)
        return len(packet)


def bench_output(quick: bool = False) -> Figures:
    """Pose -> calibration -> safety -> a 16-servo sync write built by the SDK; the output loop's
    timing at 100 Hz; and sync writes through the Feetech emulator against the wire's limit."""
    import scservo_sdk as sdk

    from penpuppet.puppet.feetech.bus import FeetechBackend, FeetechBus
    from penpuppet.puppet.feetech.emulator import FeetechEmulator
    from penpuppet.puppet.model import default_puppet
    from penpuppet.puppet.output import PuppetOutput
    from penpuppet.puppet.safety import Safety

    rig = load_rig("snake")  # 16 joints: 16 channels
    puppet = default_puppet(rig, "feetech")
    index = puppet.drive_index(rig)
    safety = Safety(
        puppet.minimum,
        puppet.maximum,
        np.array([c.max_speed for c in puppet.channels]),
        np.array([c.max_accel for c in puppet.channels]),
        puppet.rest,
        0.01,
    )
    safety.start()
    port, ph = _NullPort(), sdk.PacketHandler(0)
    ids = [c.address for c in puppet.channels]
    rng = np.random.default_rng(5)
    poses = [
        rig.rest.__class__(rig.rest.values + rng.normal(0, 0.3, rig.rest.values.size))
        for _ in range(200)
    ]
    times = []
    for k in range(1000 if quick else 10000):
        pose = poses[k % len(poses)]
        t0 = time.perf_counter_ns()
        cmd = safety.step(puppet.units_for(rig, pose, index))
        goals = np.rint(cmd).astype(int).tolist()
        group = sdk.GroupSyncWrite(port, ph, 42, 2)
        for ident, g in zip(ids, goals, strict=True):
            group.addParam(ident, [sdk.SCS_LOBYTE(g), sdk.SCS_HIBYTE(g)])
        group.txPacket()
        times.append(time.perf_counter_ns() - t0)
    figures: Figures = {"output_frame_us": round(_median_us(times), 2)}

    class Null:
        name, can_read = "null", False

        def open(self) -> None: ...
        def read_present(self):
            return None

        def write(self, units) -> None: ...
        def stop(self) -> None: ...
        def close(self) -> None: ...

    out = PuppetOutput(rig, puppet, Null(), rate_hz=100.0).start()
    end = time.monotonic() + (0.5 if quick else 3.0)
    while time.monotonic() < end:
        out.send(poses[out.frames % len(poses)])
        time.sleep(0.003)
    out.stop()
    figures["output_period_p99_ms"] = round(out.period_error_p99_ms(), 3)

    with FeetechEmulator(ids) as emu:
        bus = FeetechBus(emu.path)
        backend = FeetechBackend(bus, ids)
        backend.open()
        frames = 200 if quick else 2000
        t0 = time.perf_counter()
        for k in range(frames):
            backend.write(np.full(len(ids), 1024.0 + k % 2000))
        last = 1024 + (frames - 1) % 2000
        while emu.goal(ids[-1]) != last and time.perf_counter() - t0 < 30:
            time.sleep(0.0005)
        elapsed = time.perf_counter() - t0
        backend.close()
    wire_bytes = 4 + 4 + 3 * len(ids)  # FF FF ID LEN INSTR ADDR L (ID lo hi)x16 CHK
    wire_limit = 1_000_000 / (10 * wire_bytes)  # 8N1: ten bits a byte at 1 Mbps
    figures["feetech_frames_per_s"] = round(frames / elapsed, 1)
    figures["feetech_rate_ratio"] = round(frames / elapsed / wire_limit, 3)
    return figures


def bench_pen(quick: bool = False) -> Figures:
    """Decoding one report; the One Euro filter's lag on a fast 200 Hz stroke; and a simulated
    200 Hz tablet's report arrival -> pose ready (decode, map, filter, key set, layers)."""
    from penpuppet.pen.filter import PenFilter
    from penpuppet.pen.hid.builder import pen_report, standard_pen
    from penpuppet.pen.hid.decoder import Decoder
    from penpuppet.pen.hid.device import Tablet
    from penpuppet.pen.hid.sim import SimHid, SimTablet
    from penpuppet.pen.mapping import PanelMapping
    from penpuppet.pen.source import to_panel
    from penpuppet.perform.layers import LiveInput
    from penpuppet.show.files import load_show

    decoder = Decoder(standard_pen())
    reports = [
        pen_report(2, (k * 37) % 32767, (k * 91) % 20000, k % 8191, tip=k % 3 == 0)
        for k in range(1000)
    ]
    times = []
    for k in range(2000 if quick else 20000):
        r = reports[k % len(reports)]
        t0 = time.perf_counter_ns()
        decoder.decode(r, 0.0)
        times.append(time.perf_counter_ns() - t0)
    figures: Figures = {"hid_decode_us": round(_median_us(times), 2)}
    # lag: a stroke at 2 panel widths a second, sampled at 200 Hz with the default filter
    f = PenFilter()
    lags = []
    for k in range(400):
        t = k / 200
        x, _, _ = f(2.0 * t, 0.5, 0.5, t)
        if k >= 200:
            lags.append((2.0 * t - x) / 2.0)
    figures["filter_lag_ms"] = round(1000 * statistics.mean(lags), 2)
    # report arrival -> pose ready
    n = 100 if quick else 1000
    stroke = [
        pen_report(2, 16000 + int(12000 * math.sin(k / 30)), 10000, 3000, tip=True)
        for k in range(n)
    ]
    hid = SimHid([SimTablet(b"/dev/hidraw-bench", 0x1234, 0x5678, standard_pen(), stroke)])
    tablet = Tablet(backend=hid).open()
    show = load_show("walk")
    composer = show.composer
    got: list[int] = []
    arrived: list[int] = []
    samples = to_panel(
        tablet.samples(
            running=lambda: len(got) < n, raw=lambda t, d: arrived.append(time.perf_counter_ns())
        ),
        PanelMapping(),
        PenFilter(),
    )
    for s in samples:
        composer.pose_at(1.0, LiveInput("limbs", s.x, s.y, s.pressure, key_set="stride"))
        got.append(time.perf_counter_ns() - arrived[-1])
    figures["live_latency_p99_us"] = round(_p99_us(got), 1)
    figures["live_latency_us"] = round(_median_us(got), 1)
    return figures


def bench_link(quick: bool = False) -> Figures:
    """The firmware's host build behind a pty. ``link_pty_rate_ratio``: target frames streamed as
    fast as the host can, received (every one counted) per second over what 115200 baud could
    carry; a pty has no baud, so this shows the core keeping up with a fast host, not a wire
    (``link_rate_ratio`` is the wire figure, from simavr). ``failsafe_ms``: from the last frame
    to the pulses stopping, with the failsafe set to 500 ms and relax."""
    import os
    import tempfile

    import serial

    from penpuppet.puppet.link import firmware

    if not firmware.available():
        return {"link_pty_rate_ratio": None, "failsafe_ms": None}
    pulses = os.path.join(tempfile.mkdtemp(), "pulses.jsonl")
    try:
        with firmware.running("native", pulses) as (path, _):
            return measure_link(path, pulses, quick)
    except (serial.SerialException, OSError):
        return {"link_pty_rate_ratio": None, "failsafe_ms": None}


def measure_link(path: str, pulses: str, quick: bool) -> Figures:
    import os

    from penpuppet.puppet.link import protocol as lp
    from penpuppet.puppet.link.driver import LinkBus

    bus = LinkBus(path)
    bus.open()
    bus.handshake()
    for ch in range(12):
        bus.command(lp.config_channel(ch, ch + 2, 600, 2400, 0, 1500))
    bus.command(lp.failsafe(500, "relax"))
    before = bus.command(lp.status()).good
    frame = lp.frame(0, lp.set_targets([3000 + ch for ch in range(12)]))
    count = 200 if quick else 2000
    t0 = time.perf_counter()
    for _ in range(count):
        bus.serial.write(frame)
    received = 0
    while received < count and time.perf_counter() - t0 < 10:
        received = bus.command(lp.status()).good - before - 1  # less this STATUS
        before += 1
    elapsed = time.perf_counter() - t0
    wire = 115200 / 10 / len(frame)
    figures: Figures = {
        "link_pty_frames_lost": count - received,
        "link_pty_rate_ratio": round(received / elapsed / wire, 1),
    }
    bus.serial.write(frame)  # the last frame; then the link goes quiet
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
    from penpuppet.puppet.link import firmware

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
    import json
    import os
    import tempfile

    from penpuppet.puppet.link import firmware
    from penpuppet.puppet.link import protocol as lp
    from penpuppet.puppet.link.driver import LinkBus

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
        before = bus.command(lp.status()).good
        with open(profile) as f:
            start = sum(1 for _ in f)  # the lines so far are the set-up's
        bus.serial.write(b"".join(frames))
        need, rows = start + count * size, []
        deadline = time.monotonic() + 60
        while len(rows) < need and time.monotonic() < deadline:
            time.sleep(0.05)
            with open(profile) as f:
                rows = f.readlines()
        applied = bus.command(lp.status()).good - before - 1  # less this STATUS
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
    import json
    import os
    import tempfile

    from penpuppet.puppet.link import firmware
    from penpuppet.puppet.link import protocol as lp
    from penpuppet.puppet.link.driver import LinkBus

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
    import contextlib
    import itertools
    import json
    import os
    import random
    import tempfile

    from penpuppet.puppet.link import firmware
    from penpuppet.puppet.link import protocol as lp
    from penpuppet.puppet.link.driver import LinkBus

    if not firmware.available() or firmware.build("simavr").returncode != 0:
        return dict.fromkeys(
            ("firmware_frame_period_us_max", "status_flood_resets", "firmware_pulse_error_us_max")
        )
    folder = tempfile.mkdtemp()

    def rows(path: str) -> list[dict]:
        with open(path) as f:
            return [json.loads(x) for x in f.read().split("\n")[:-1] if x.strip()]

    def session(want: list[int], seconds: float, noise: bool) -> tuple[list[dict], object]:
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
                    bus.serial.write(lp.frame(3, lp.status()) + noisy)
                time.sleep(0.02)
                got = rows(pulses)
                if got and got[-1]["t_us"] - got[0]["t_us"] >= seconds * 1e6 + 200_000:
                    break
            status = bus.command(lp.status())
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
                after = bus.command(lp.status())
                break
            except Exception:  # still behind the flood: ask again
                time.sleep(0.1)
        bus.close()
    return {
        "firmware_frame_period_us_max": round(period, 3) if period else None,
        "status_flood_resets": after.watchdog_resets if after else None,
        "firmware_pulse_error_us_max": round(error, 4) if error is not None else None,
    }


def bench_gui(quick: bool = False) -> Figures:
    """The app offscreen. ``gui_frame_ms``: the median time to redraw the whole window at
    1280x800 on the bundled walk while it plays (each frame at a new time). ``gui_start_ms``:
    from starting ``penpuppet gui walk --screenshot`` to its first frame, a fresh process."""
    import os
    import subprocess
    import sys
    import tempfile

    os.environ.setdefault("QT_QPA_PLATFORM", "offscreen")
    try:
        from PySide6.QtWidgets import QApplication
    except ImportError:
        return {"gui_frame_ms": None, "gui_start_ms": None}
    from penpuppet.gui.window import make_window
    from penpuppet.show.files import load_show

    app = QApplication.instance() or QApplication([])
    window = make_window(load_show("walk"))
    window.resize(1280, 800)
    window.show()
    app.processEvents()
    window.set_mode("perform")
    times = []
    count = 30 if quick else 200
    for i in range(count):
        window.session.seek(4.0 * i / count)
        t0 = time.perf_counter()
        window.repaint()
        times.append(time.perf_counter() - t0)
    window.close()
    starts = []
    folder = tempfile.mkdtemp()
    for _ in range(1 if quick else 3):
        t0 = time.perf_counter()
        proc = subprocess.Popen(
            [
                sys.executable,
                "-m",
                "penpuppet",
                "gui",
                "walk",
                "--screenshot",
                os.path.join(folder, "start.png"),
            ],
            stderr=subprocess.PIPE,
            text=True,
        )
        for line in proc.stderr:
            if line.startswith("first frame after"):
                starts.append(time.perf_counter() - t0)
                break
        proc.wait()
    return {
        "gui_frame_ms": round(1000 * float(np.median(times)), 2),
        "gui_start_ms": round(1000 * min(starts), 1) if starts else None,
    }


def bench_journal(quick: bool = False) -> Figures:
    """What a crash costs a recording. ``kill9_lost_s_max``: ``live --record`` killed with
    SIGKILL at random moments (at least 10 times), the seconds of take between the kill and
    the last sample the journal kept (target at most 0.25). ``journal_sync_ms``: the longest
    gap between two syncs of a journal to the disk while recording at 200 Hz (a power cut
    loses at most that; target 250)."""
    import json
    import os
    import signal
    import subprocess
    import sys
    import tempfile

    from penpuppet.show.files import load_show
    from penpuppet.show.journal import journal_path, read_journal
    from penpuppet.show.recording import Recorder

    rng = np.random.default_rng(11)
    lost = []
    with tempfile.TemporaryDirectory() as folder:
        trace = os.path.join(folder, "pen.jsonl")
        with open(trace, "w") as f:
            for k in range(4000):  # 20 s at 200 Hz, longer than any run here
                f.write(json.dumps({"t": k / 200, "x": 0.5 + 0.3 * math.sin(k / 40), "y": 0.5}))
                f.write("\n")
        for n in range(3 if quick else 10):
            out = os.path.join(folder, f"take{n}.json")
            proc = subprocess.Popen(
                [sys.executable, "-m", "penpuppet", "live", "--pen", f"trace:{trace}",
                 "--show", "walk", "--record", out],
                stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
            )  # fmt: skip
            journal = journal_path(out)
            deadline = time.monotonic() + 30
            while not journal.exists() and time.monotonic() < deadline:
                time.sleep(0.005)
            time.sleep(float(rng.uniform(0.3, 1.2)))
            killed_at = time.time()
            proc.send_signal(signal.SIGKILL)
            proc.wait()
            contents = read_journal(journal)
            taken = contents.samples.duration if contents.samples is not None else 0.0
            lost.append(killed_at - contents.header["started"] - taken)
        show = load_show("walk")
        gaps = []
        rec = Recorder(
            show, os.path.join(folder, "sync.json"), show.layer("limbs"), start=4.0,
            key_set="stride",
        )  # fmt: skip
        last = rec.journal.synced_at
        t0 = time.monotonic()
        while time.monotonic() - t0 < (1.0 if quick else 3.0):
            rec.add(time.monotonic() - t0, 0.5, 0.5, 0.5, 1)
            time.sleep(0.005)
            if rec.journal.synced_at != last:
                gaps.append(rec.journal.synced_at - last)
                last = rec.journal.synced_at
        rec.finish()
    return {
        "kill9_lost_s_max": round(max(lost), 4),
        "kill9_kills": len(lost),
        "journal_sync_ms": round(1000 * max(gaps), 1) if gaps else None,
    }


def bench_host_safety(quick: bool = False) -> Figures:
    """``unsafe_commands``: contract violations over the property test's largest runs (every
    back-end, random puppets, starts, STOPs, lost inputs, lost outputs and their reconnections
    (Feetech silent, PCA9685 bus errors, the link's firmware frozen) and the link's host quiet
    past the firmware's failsafe, decoded from the wire; target 0), and how many of those
    reconnections (``unsafe_commands_reconnects``) and quiet moments (``_quiet``) they held.
    ``fault_detect_ms``: a frozen firmware (SIGSTOP, native build) to the output loop's lost
    state, on the wall clock, worst of several (target at most 100)."""
    import os
    import signal
    from contextlib import ExitStack

    from penpuppet.puppet import scenario
    from penpuppet.puppet.link import firmware
    from penpuppet.puppet.link.driver import LinkBackend, LinkBus
    from penpuppet.puppet.model import default_puppet
    from penpuppet.puppet.output import PuppetOutput

    frames, seeds = (400, 2) if quick else (2000, 6)
    unsafe = commands = reconnects = quiet = 0
    with ExitStack() as stack:
        port = stack.enter_context(scenario.link_firmware()) if firmware.available() else None
        for kind in scenario.KINDS:
            if kind == "link" and port is None:
                continue
            for seed in range(seeds):
                result = scenario.run(kind, 1000 + seed, frames, port)
                unsafe += len(result.violations)
                commands += result.commands
                reconnects += sum("reconnected after" in e for e in result.events)
                quiet += result.events.count("quiet")
    figures: Figures = {
        "unsafe_commands": unsafe,
        "unsafe_commands_checked": commands,
        "unsafe_commands_reconnects": reconnects,
        "unsafe_commands_quiet": quiet,
    }
    if not firmware.available():
        return {**figures, "fault_detect_ms": None}
    rig = load_rig("child")
    puppet = default_puppet(rig, "link")
    worst = 0.0
    for _ in range(2 if quick else 5):
        with firmware.running("native") as (path, proc):
            out = PuppetOutput(
                rig, puppet, LinkBackend(LinkBus(path), puppet.channels), report=lambda s: None
            ).start()
            time.sleep(0.3)
            os.kill(proc.pid, signal.SIGSTOP)
            t0 = time.monotonic()
            while out.lost_since is None and time.monotonic() - t0 < 2.0:
                time.sleep(0.0005)
            worst = max(worst, 1000 * (time.monotonic() - t0))
            os.kill(proc.pid, signal.SIGCONT)
            out.stop()
    figures["fault_detect_ms"] = round(worst, 1)
    return figures


GROUPS: dict[str, tuple[tuple[str, ...], Callable[[bool], Figures]]] = {
    "ik": (("ik", "ikpy"), bench_ik),
    "keys": (("rbf", "scipy"), bench_keys),
    "pipeline": (("pipeline",), bench_pipeline),
    "show": (("show",), bench_show),
    "output": (("output", "feetech"), bench_output),
    "pen": (("hid", "filter", "live"), bench_pen),
    "link": (("link_pty", "failsafe"), bench_link),
    "firmware": (("firmware", "link_rate", "link_frames"), bench_firmware),
    "firmware_safety": (
        ("firmware_frame_period", "status_flood", "firmware_pulse_error_us"),
        bench_firmware_safety,
    ),
    "cli": (("cli",), bench_cli),
    "journal": (("kill9", "journal"), bench_journal),
    "gui": (("gui",), bench_gui),
    "host_safety": (("unsafe_commands", "fault_detect"), bench_host_safety),
}


def run_bench(only: Iterable[str] | None = None, quick: bool = False) -> Figures:
    prefixes = tuple(only or ())
    figures: Figures = {}
    for prefixes_of_group, fn in GROUPS.values():
        if prefixes and not any(
            p.startswith(q) or q.startswith(p) for p in prefixes_of_group for q in prefixes
        ):
            continue
        for key, value in fn(quick).items():
            if not prefixes or key.startswith(prefixes):
                figures[key] = value
    return figures
