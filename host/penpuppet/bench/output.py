"""Output and safety figures: pose -> calibration -> safety -> a Feetech sync write, the output
loop's timing, the Feetech emulator against the wire, and the host's safety contract (unsafe
commands over random faults, a frozen firmware detected)."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from collections.abc import Sequence
from contextlib import ExitStack

import numpy as np
import scservo_sdk as sdk

from penpuppet.bench.timing import Figures, median_us
from penpuppet.puppet import default_puppet, scenario
from penpuppet.puppet.feetech.backend import FeetechBackend
from penpuppet.puppet.feetech.bus import FeetechBus
from penpuppet.puppet.feetech.sim import FeetechEmulator
from penpuppet.puppet.link import firmware
from penpuppet.puppet.link.driver import LinkBackend, LinkBus
from penpuppet.puppet.model import Puppet
from penpuppet.puppet.output import PuppetOutput
from penpuppet.puppet.pacing import realtime_priority
from penpuppet.puppet.safety import Safety
from penpuppet.rig import Pose, Rig, load_rig


class _NullPort:
    """Where the SDK writes when only its packet building is measured."""

    is_using = False
    is_open = True
    written = 0

    def clearPort(self) -> None:
        pass

    def writePort(self, packet: list[int]) -> int:
        self.written += len(packet)
        return len(packet)


def bench_output(quick: bool = False) -> Figures:
    """Pose -> calibration -> safety -> a 16-servo sync write built by the SDK; the output loop's
    timing at 100 Hz; and sync writes through the Feetech emulator against the wire's limit."""
    rig = load_rig("snake")  # 16 joints: 16 channels
    puppet = default_puppet(rig, "feetech")
    index = puppet.drive_index(rig)
    safety = Safety.for_puppet(puppet, 0.01)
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
    figures: Figures = {"output_frame_us": round(median_us(times), 2)}

    figures["output_period_p99_ms"] = _loop_timing(rig, puppet, poses, quick, loaded=False)
    figures["output_period_p99_loaded_ms"] = _loop_timing(rig, puppet, poses, quick, loaded=True)

    with FeetechEmulator(ids) as emu:
        bus = FeetechBus(emu.path)
        backend = FeetechBackend(bus, ids)
        backend.open()
        frames = 200 if quick else 2000
        began = time.perf_counter()
        for k in range(frames):
            backend.write(np.full(len(ids), 1024.0 + k % 2000))
        last = 1024 + (frames - 1) % 2000
        while emu.goal(ids[-1]) != last and time.perf_counter() - began < 30:
            time.sleep(0.0005)
        elapsed = time.perf_counter() - began
        backend.close()
    wire_bytes = 4 + 4 + 3 * len(ids)  # FF FF ID LEN INSTR ADDR L (ID lo hi)x16 CHK
    wire_limit = 1_000_000 / (10 * wire_bytes)  # 8N1: ten bits a byte at 1 Mbps
    figures["feetech_frames_per_s"] = round(frames / elapsed, 1)
    figures["feetech_rate_ratio"] = round(frames / elapsed / wire_limit, 3)
    return figures


class NullBackend:
    """Takes every command and says nothing: the output loop's own timing, alone."""

    name, can_read, present_is_hint, unit = "null", False, False, 0.0

    def __init__(self) -> None:
        self.events: list[str] = []
        self.safe_state: dict[int, str] = {}

    def open(self) -> None: ...
    def read_present(self) -> None:
        return None

    def write(self, units: np.ndarray) -> None: ...
    def stop(self) -> None: ...
    def close(self) -> None: ...
    def telemetry(self) -> dict[int, dict[str, float]]:
        return {}

    def faults(self) -> list[str]:
        return []

    def readings(self) -> list[str]:
        return []


def _loop_timing(
    rig: Rig, puppet: Puppet, poses: Sequence[Pose], quick: bool, loaded: bool
) -> float:
    """The output loop's p99 lateness at 100 Hz, poses offered every 3 ms; ``loaded``: with a
    busy process on every core beside it (as a test suite or a renderer would be)."""
    hogs = []
    if loaded:
        cores = len(os.sched_getaffinity(0))
        hogs = [subprocess.Popen([sys.executable, "-c", "while True: pass"]) for _ in range(cores)]
        time.sleep(0.2)  # the hogs running before the loop starts
    try:
        out = PuppetOutput(rig, puppet, NullBackend(), rate_hz=100.0, report=lambda s: None)
        with realtime_priority():  # the feeder as live and play run it
            out.start()
            end = time.monotonic() + (0.5 if quick else 3.0)
            while time.monotonic() < end:
                out.send(poses[out.frames % len(poses)])
                time.sleep(0.003)
            out.stop()
    finally:
        for hog in hogs:
            hog.kill()
            hog.wait()
    if out.error:
        raise RuntimeError(f"the output loop failed: {out.error}")
    return round(out.period_error_p99_ms(), 3)


def bench_host_safety(quick: bool = False) -> Figures:
    """``unsafe_commands``: contract violations over the property test's largest runs (every
    back-end, random puppets, starts, STOPs, lost inputs, lost outputs and their reconnections
    (Feetech silent, PCA9685 bus errors, the link's firmware frozen) and the link's host quiet
    past the firmware's failsafe, decoded from the wire; target 0), and how many of those
    reconnections (``unsafe_commands_reconnects``) and quiet moments (``_quiet``) they held.
    ``fault_detect_ms``: a frozen firmware (SIGSTOP, native build) to the output loop's lost
    state, on the wall clock, worst of several (target at most 100)."""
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
