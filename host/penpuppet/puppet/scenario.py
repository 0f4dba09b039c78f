"""Random runs of every back-end, every byte sent checked against the safety contract.

One run: a random puppet (random channels and calibrations), devices that start anywhere (servos
in and out of range, boards that last drove anything), and a random stream of targets (jumps,
far outside the range, NaN) interrupted by random STOPs (then a new connection, perhaps after
someone moved a servo by hand), lost inputs and lost outputs (every Feetech servo silent, the
PCA9685's I2C bus failing, perhaps mid-frame, the link's firmware frozen), each followed by the
reconnection, and for the link a quiet host (no frame past the firmware's own failsafe), every
resumption checked as a start from standing still where the device is. The output loop runs on an
injected clock; what reached each device is decoded from its own wire: the Feetech emulator's
packet log, the simulated PCA9685's bus writes replayed into chips of our own, the link's bytes
parsed frame by frame. The property test draws these runs with hypothesis; ``penpuppet bench``
counts ``unsafe_commands`` over a large one.
"""

from __future__ import annotations

import math
import random
import struct
from collections.abc import Callable, Iterator
from contextlib import ExitStack, contextmanager
from dataclasses import dataclass, field

import numpy as np

from penpuppet.puppet.contract import ContractChecker, Violation, check_feetech
from penpuppet.puppet.model import Channel, Puppet
from penpuppet.puppet.output import PuppetOutput
from penpuppet.rig import Pose, Rig, load_rig
from penpuppet.rig.pose import ANGLES

KINDS = ("sim", "pca9685", "feetech", "link")
INPUT_TIMEOUT = 0.1  # the runs' lost-input failsafe, so a pause costs few frames


@dataclass
class Result:
    kind: str
    frames: int = 0
    runs: int = 0  # connections (a STOP and a new start make two)
    commands: int = 0  # channel commands decoded from the wire and checked
    violations: list[Violation] = field(default_factory=list)
    events: list[str] = field(default_factory=list)


# -- the random puppet and targets --------------------------------------------------------------


def random_puppet(rng: random.Random, kind: str, rig: Rig) -> Puppet:
    n = rng.randint(1, 5)
    joints = rng.sample([j for j in rig.joint_names if j != rig.root], n)
    if kind == "feetech":
        top, span_min, rate = 4095.0, 100.0, 100.0
        speed, accel = (200.0, 3000.0), (1000.0, 25000.0)
        addresses = rng.sample(range(1, 13), n)
    else:
        top, span_min, rate = 2500.0, 100.0, 50.0
        speed, accel = (100.0, 3000.0), (500.0, 30000.0)
        addresses = rng.sample(range(12 if kind == "link" else 32), n)
    bottom = 500.0 if kind != "feetech" else 0.0
    channels = []
    for address, joint in zip(addresses, joints, strict=True):
        lo = rng.uniform(bottom, top - span_min)
        hi = rng.uniform(lo + span_min, top)
        channels.append(
            Channel(
                address,
                joint,
                neutral=rng.uniform(lo, hi),
                units_per_drive=rng.uniform(2.0, 20.0),
                minimum=round(lo, 2),
                maximum=round(hi, 2),
                max_speed=rng.uniform(*speed),
                max_accel=rng.uniform(*accel),
                rest=rng.uniform(lo, hi),
                zero=math.degrees(rig.rest_angles[rig.index[joint]]),
                direction=rng.choice((1, -1)),
            )
        )
    return Puppet(kind if kind != "sim" else "pca9685", tuple(channels), rate)


def targets(rng: random.Random, puppet: Puppet, frames: int) -> Iterator[np.ndarray]:
    """Device units per channel and frame: held, then jumping anywhere (far outside too)."""
    lo, hi = puppet.minimum, puppet.maximum
    span = hi - lo
    now = np.array([rng.uniform(a, b) for a, b in zip(lo, hi, strict=True)])
    for _ in range(frames):
        for k in range(len(now)):
            r = rng.random()
            if r < 0.05:
                now[k] = rng.uniform(lo[k] - 0.5 * span[k], hi[k] + 0.5 * span[k])
            elif r < 0.06:
                now[k] = math.nan
            elif r < 0.5 and math.isfinite(now[k]):
                now[k] += rng.gauss(0.0, 0.02 * span[k])
            elif not math.isfinite(now[k]):
                now[k] = rng.uniform(lo[k], hi[k])
        yield now.copy()


def pose_for(rig: Rig, puppet: Puppet, units: np.ndarray) -> Pose:
    values = rig.rest.values.copy()
    for c, u in zip(puppet.channels, units.tolist(), strict=True):
        values[ANGLES + rig.index[c.drive]] = math.radians(c.to_drive(u))
    return Pose(values)


# -- the devices ---------------------------------------------------------------------------------


class _Clock:
    def __init__(self) -> None:
        self.now = 0.0

    def __call__(self) -> float:
        return self.now


def run(
    kind: str,
    seed: int,
    frames: int = 200,
    link_port: str | None = None,
    at_speed: float = 0.5,
) -> Result:
    """One random run of ``kind``; ``link_port``: a running firmware's pty (else one starts);
    ``at_speed``: the share of outages that wait until a channel moves at a fifth of its speed limit
    or more (1: every one, as a check that a stale resumption is caught needs)."""
    rng = random.Random(seed)
    rig = load_rig("child")
    puppet = random_puppet(rng, kind, rig)
    result = Result(kind)
    with ExitStack() as stack:
        if kind == "sim":
            _run_sim(rng, rig, puppet, frames, result)
        elif kind == "pca9685":
            _run_pca9685(rng, rig, puppet, frames, result, at_speed)
        elif kind == "feetech":
            _run_feetech(rng, rig, puppet, frames, result, at_speed)
        elif kind == "link":
            if link_port is None:
                link_port = stack.enter_context(link_firmware())
            _run_link(rng, rig, puppet, frames, link_port, result, at_speed)
        else:
            raise ValueError(f"unknown kind {kind!r} ({', '.join(KINDS)})")
    return result


def _schedule(
    rng: random.Random, frames: int, outages: bool = False, quiet: bool = False
) -> list[str]:
    """What happens at each frame: send, nothing (a lost input), stop (then a new start), with
    ``outages`` the device gone for a while (``gone``: it does not answer) and back, and with
    ``quiet`` the host itself silent for a while (``quiet``: no frame at all, the loop stalled)."""
    out: list[str] = []
    while len(out) < frames:
        r = rng.random()
        if r < 0.01:
            out.append("stop")
        elif r < 0.02:
            out += ["pause"] * rng.randint(1, 12)
        elif outages and r < 0.03:
            out += ["gone"] * rng.randint(10, 80)  # 0.1-0.8 s at 100 Hz: lost, and back
        elif quiet and r < 0.033:
            out.append("quiet")
        else:
            out.append("send")
    return out[:frames]


def _moving(out: PuppetOutput, fraction: float) -> bool:
    """Some channel moves at ``fraction`` of its speed limit or more (a loss that matters)."""
    s = out.safety
    return bool(np.any(np.abs(s.velocity) >= fraction * s.vmax))


def _drive(
    rng: random.Random,
    rig: Rig,
    puppet: Puppet,
    frames: int,
    result: Result,
    start: Callable[[_Clock], PuppetOutput],  # begins a run (and its checking)
    after_tick: Callable[[PuppetOutput], None],  # decodes what this tick sent
    stopped: Callable[[PuppetOutput], None],  # a run ended: check it
    gone: Callable[[bool], None] | None = None,  # the device stops answering, or answers again
    quiet: Callable[[PuppetOutput], float] | None = None,  # the host stalls: for how long (s)
    at_speed: float = 0.5,  # how often an outage waits until a channel moves fast
) -> None:
    clock = _Clock()
    out = start(clock)
    result.runs += 1
    away = False
    plan = _schedule(rng, frames, gone is not None, quiet is not None)
    waits: bool | None = None  # this outage waits for a channel at a fifth of its speed, or more
    for what, units in zip(plan, targets(rng, puppet, frames), strict=True):
        clock.now += out.period
        if what == "gone" and not away and gone is not None:
            if waits is None:
                waits = rng.random() < at_speed
            if waits and not _moving(out, 0.2):
                what = "send"  # not yet: a loss at a standstill tells little
        if gone is not None and (what == "gone") != away:
            away = not away
            gone(away)
            waits = None
        if what == "gone":
            what = "send"
        if what == "quiet":
            assert quiet is not None
            clock.now += quiet(out)
            what = "send"
        if what == "stop":
            out.stop()
            stopped(out)
            out = start(clock)
            result.runs += 1
            continue
        if what == "send":
            out.send(pose_for(rig, puppet, units), clock.now)
        out.tick(clock.now)
        after_tick(out)
        result.frames += 1
    if away and gone is not None:
        gone(False)
    out.stop()
    stopped(out)


def _output(rig: Rig, puppet: Puppet, backend, clock: _Clock, result: Result) -> PuppetOutput:
    return PuppetOutput(
        rig,
        puppet,
        backend,
        clock=clock,
        threaded=False,
        input_timeout=INPUT_TIMEOUT,
        telemetry_every=10,
        report=result.events.append,
    ).start()


def _run_sim(rng: random.Random, rig: Rig, puppet: Puppet, frames: int, result: Result) -> None:
    """``sim`` has no channels: it must take every finite pose as sent, and nothing else."""
    from penpuppet.puppet.sim import SimOutput

    out = SimOutput(rig)
    result.runs = 1
    for what, units in zip(_schedule(rng, frames), targets(rng, puppet, frames), strict=True):
        pose = pose_for(rig, puppet, units)
        if what == "stop":
            out.stop()
            try:
                out.send(pose)
                result.violations.append(Violation(0, result.frames, "took a pose after STOP"))
            except RuntimeError:
                pass
            out = SimOutput(rig)
            result.runs += 1
            continue
        if what != "send":
            continue
        try:
            out.send(pose, result.frames * 0.02)
        except ValueError:
            if pose.is_finite():
                result.violations.append(Violation(0, result.frames, "refused a finite pose"))
        else:
            if not pose.is_finite() or out.last is not pose:
                result.violations.append(Violation(0, result.frames, "took a bad pose"))
        result.commands += 1
        result.frames += 1


# PCA9685 ---------------------------------------------------------------------------------------


def _run_pca9685(
    rng: random.Random, rig: Rig, puppet: Puppet, frames: int, result: Result, at_speed: float
) -> None:
    import errno

    from penpuppet.puppet.pca9685 import FULL, LED0_ON_L, MIN_GAP_US, PCA9685Backend
    from penpuppet.puppet.pca9685_sim import SimBus

    class FailingBus(SimBus):
        """The boards' bus, failing while ``down`` (after ``passing`` more transactions, so an
        outage may begin in the middle of a frame's writes): an I2C error, then back."""

        down = False
        passing = 0

        def _chip(self, addr: int):  # a SimChip
            if self.down and not self.closed:
                if self.passing <= 0:
                    raise OSError(errno.EIO, "injected: the I2C bus fails")
                self.passing -= 1
            return super()._chip(addr)

    addresses = [0x40, 0x41]
    chips = SimBus(addresses).chips
    channels = [c.address for c in puppet.channels]
    for c in puppet.channels:  # another program (or a last run) left pulses on some outputs
        if rng.random() < 0.5:
            chip, n = chips[addresses[c.address // 16]], c.address % 16
            count = rng.randint(100, 500)
            chip.regs[LED0_ON_L + 4 * n : LED0_ON_L + 4 * n + 4] = bytes(
                [0, 0, count & 0xFF, count >> 8 | (FULL if rng.random() < 0.7 else 0)]
            )
    shadow = SimBus(addresses)  # the chips as rebuilt from the writes alone
    shadow.chips = {a: _copy_chip(chips[a]) for a in addresses}
    period = 1.0 / puppet.rate_hz
    state: dict[str, object] = {}

    def pulses() -> np.ndarray:
        out = []
        for a in channels:
            chip = shadow.chips[addresses[a // 16]]
            us = chip.pulse_us(a % 16)
            if us and us + MIN_GAP_US > 1e6 / chip.frequency:
                result.violations.append(
                    Violation(a, result.frames, f"a {us:.0f} us pulse without room in the period")
                )
            out.append(us if us else math.nan)
        return np.array(out)

    def replay(bus: SimBus) -> set[int]:
        """The bus's new writes into the shadow; the channels whose pulse registers they set."""
        log = bus.log or []
        written: set[int] = set()
        for addr, reg, data in log[state.get("seen", 0) :]:
            shadow.write_i2c_block_data(addr, reg, list(data))
            for r in range(reg, reg + len(data)):
                if LED0_ON_L <= r < LED0_ON_L + 64:
                    written.add(16 * addresses.index(addr) + (r - LED0_ON_L) // 4)
        state["seen"] = len(log)
        return written

    def standing() -> np.ndarray:
        """Where the shadow says each output stands: its last pulse (kept while full-off)."""
        last = []
        for a in channels:
            chip = shadow.chips[addresses[a // 16]]
            base = LED0_ON_L + 4 * (a % 16)
            regs = chip.regs
            counts = (
                (regs[base + 2] | (regs[base + 3] & 0x0F) << 8)
                - (regs[base] | (regs[base + 1] & 0x0F) << 8)
            ) % 4096
            last.append(counts * 1e6 / (chip.frequency * 4096.0) if counts else math.nan)
        return np.array(last)

    def start(clock: _Clock) -> PuppetOutput:
        bus = FailingBus(addresses, chips=chips)
        bus.log = []
        state["bus"], state["seen"], state["recoveries"] = bus, 0, 0
        checker = ContractChecker.for_puppet(puppet, period, 1e6 / (50.0 * 4096.0) * 1.1)
        where = standing()  # a last pulse outside the range says nothing: from rest
        known = np.isfinite(where) & (where >= checker.lo) & (where <= checker.hi)
        checker.begin(np.where(known, where, checker.rest))
        state["checker"] = checker
        backend = PCA9685Backend(
            bus,
            addresses,
            channels,
            longest_us=max(c.maximum for c in puppet.channels),
        )
        out = _output(rig, puppet, backend, clock, result)
        replay(bus)
        return out

    def after_tick(out: PuppetOutput) -> None:
        checker: ContractChecker = state["checker"]  # type: ignore[assignment]
        if out.recoveries > state["recoveries"]:  # type: ignore[operator]
            # reconnected: every output stands still where its board drove it last
            state["recoveries"] = out.recoveries
            where = standing()
            known = np.isfinite(where) & (where >= checker.lo) & (where <= checker.hi)
            checker.begin(np.where(known, where, checker._pos))
        written = replay(state["bus"])  # type: ignore[arg-type]
        us = pulses()
        # what this tick sent (a board cut off by a bus error holds its pulse: nothing sent)
        on = [k for k in range(len(us)) if math.isfinite(us[k]) and channels[k] in written]
        checker.command(us, on)

    def stopped(out: PuppetOutput) -> None:
        replay(state["bus"])  # type: ignore[arg-type]
        checker: ContractChecker = state["checker"]  # type: ignore[assignment]
        if np.isfinite(pulses()).any() and out.lost is None:  # (lost: it cannot be reached)
            result.violations.append(Violation(-1, result.frames, "outputs pulse after STOP"))
        result.commands += checker.commands
        result.violations += checker.violations

    def gone(away: bool) -> None:
        bus: FailingBus = state["bus"]  # type: ignore[assignment]
        bus.down, bus.passing = away, rng.randint(0, 3)

    _drive(rng, rig, puppet, frames, result, start, after_tick, stopped, gone, at_speed=at_speed)


def _copy_chip(chip):
    from penpuppet.puppet.pca9685_sim import SimChip

    twin = SimChip(chip.oscillator)
    twin.regs[:] = chip.regs
    return twin


# Feetech ---------------------------------------------------------------------------------------


def _run_feetech(
    rng: random.Random, rig: Rig, puppet: Puppet, frames: int, result: Result, at_speed: float
) -> None:
    from penpuppet.puppet.feetech.bus import FeetechBackend, FeetechBus
    from penpuppet.puppet.feetech.emulator import FeetechEmulator

    ids = [c.address for c in puppet.channels]
    period = 1.0 / puppet.rate_hz
    state: dict[str, object] = {}
    with FeetechEmulator(ids, record=True, time_scale=50.0) as emu:

        def hands() -> None:  # servos left anywhere, in range or up to 300 steps out
            for c in puppet.channels:
                if rng.random() < 0.6:
                    where = rng.uniform(c.minimum - 300.0, c.maximum + 300.0)
                    emu.move_by_hand(c.address, min(max(where, 0.0), 4095.0))

        def start(clock: _Clock) -> PuppetOutput:
            hands()
            state["present"] = [float(emu.present(i)) for i in ids]
            state["from"] = len(emu.log or [])
            backend = FeetechBackend(FeetechBus(emu.path), ids, puppet.channels, clock=clock)
            return _output(rig, puppet, backend, clock, result)

        def gone(away: bool) -> None:  # the servos' power fails, and comes back
            emu.faults.silent = set(ids) if away else set()

        def stopped(out: PuppetOutput) -> None:
            import time

            deadline = time.monotonic() + 2.0
            while time.monotonic() < deadline and any(
                emu.servo(i).get("torque_enable") for i in ids
            ):
                time.sleep(0.002)  # the broadcast torque-off on its way
            packets = list(emu.log or [])[state["from"] :]  # type: ignore[misc]
            checker = ContractChecker.for_puppet(puppet, period, 1.0)
            check_feetech(checker, packets, "sts3215", state["present"])  # type: ignore[arg-type]
            result.commands += checker.commands
            result.violations += checker.violations

        _drive(
            rng,
            rig,
            puppet,
            frames,
            result,
            start,
            lambda out: None,
            stopped,
            gone,
            at_speed=at_speed,
        )


# link ------------------------------------------------------------------------------------------

QUIET_S = 0.6  # a host stall longer than the firmware's failsafe (500 ms: relax)
_FIRMWARES: dict[str, object] = {}  # pty -> the firmware's process (subprocess.Popen)


def _run_link(
    rng: random.Random,
    rig: Rig,
    puppet: Puppet,
    frames: int,
    port: str,
    result: Result,
    at_speed: float,
) -> None:
    """The host's frames to the firmware, parsed tick by tick. Outages freeze the firmware's
    process (SIGSTOP) until the driver finds it frozen, then let it go on (SIGCONT): the output
    reconnects, configuring it again. A quiet host (no frame for QUIET_S) lets the firmware's
    own failsafe relax the servos; the next targets resume them. After either the channels
    stand still where the last targets left them."""
    import os
    import signal
    import time

    from penpuppet.puppet.link import protocol as lp
    from penpuppet.puppet.link.driver import LinkBackend, LinkBus

    period = 1.0 / puppet.rate_hz
    state: dict[str, object] = {"wire": bytearray(), "frozen": False}
    by_address = {c.address: k for k, c in enumerate(puppet.channels)}
    proc = _FIRMWARES.get(port)

    class TappedBus(LinkBus):
        """The driver's own bus, with every byte it writes kept for decoding."""

        def open(self) -> None:
            super().open()
            write = self.serial.write
            wire: bytearray = state["wire"]  # type: ignore[assignment]

            def tapped(data: bytes) -> int | None:
                wire.extend(data)
                return write(data)

            self.serial.write = tapped

    def decode() -> None:
        checker: ContractChecker = state["checker"]  # type: ignore[assignment]
        parser: lp.Parser = state["parser"]  # type: ignore[assignment]
        wire: bytearray = state["wire"]  # type: ignore[assignment]
        for f in parser.feed(bytes(wire)):
            if f.command == lp.IDENTIFY:  # a (re)connection: standing where it was left
                checker.begin(None)
            elif f.command == lp.SET_TARGETS:
                count = f.payload[1]
                half = np.frombuffer(f.payload[2 : 2 + 2 * count], dtype="<u2")
                values = np.full(len(puppet.channels), math.nan)
                for address, k in by_address.items():
                    values[k] = half[address] / 2.0
                checker.command(values)
            elif f.command == lp.CONFIG_CHANNEL and len(f.payload) == 11:
                _, ch, _pin, lo, hi, speed, _rest = struct.unpack("<BBBHHHH", f.payload)
                k = by_address.get(ch)
                if k is None:
                    continue
                c = puppet.channels[k]
                if lo < c.minimum - 0.5 or hi > c.maximum + 0.5 or speed > c.max_speed + 0.5:
                    checker.bad(k, f"configured {lo}..{hi} at {speed}/s beyond the calibration")
        wire.clear()

    def start(clock: _Clock) -> PuppetOutput:
        checker = ContractChecker.for_puppet(puppet, period, 0.5)
        checker.begin(checker.rest)  # the link cannot say: a run starts from rest
        state["checker"], state["parser"] = checker, lp.Parser()
        backend = LinkBackend(TappedBus(port), puppet.channels)
        return _output(rig, puppet, backend, clock, result)

    def freeze(on: bool) -> None:
        if proc is not None and on != state["frozen"]:
            os.kill(proc.pid, signal.SIGSTOP if on else signal.SIGCONT)  # type: ignore[attr-defined]
            state["frozen"] = on

    def gone(away: bool) -> None:
        freeze(away)

    def after_tick(out: PuppetOutput) -> None:
        if state["frozen"]:
            if out.lost_since is None:
                time.sleep(period)  # the driver's heartbeat runs on the wall clock
            else:
                freeze(False)  # found frozen: it goes on, and the output reconnects
        decode()

    def quiet(out: PuppetOutput) -> float:
        decode()
        time.sleep(QUIET_S)  # no frame: the firmware's failsafe relaxes the servos
        checker: ContractChecker = state["checker"]  # type: ignore[assignment]
        checker.begin(None)  # they stand where the last targets left them
        result.events.append("quiet")
        return QUIET_S

    def stopped(out: PuppetOutput) -> None:
        freeze(False)
        decode()
        checker: ContractChecker = state["checker"]  # type: ignore[assignment]
        result.commands += checker.commands
        result.violations += checker.violations

    _drive(
        rng,
        rig,
        puppet,
        frames,
        result,
        start,
        after_tick,
        stopped,
        gone if proc is not None else None,
        quiet,
        at_speed=at_speed,
    )


@contextmanager
def link_firmware() -> Iterator[str]:
    """The firmware's native build behind a pty, for many runs."""
    from penpuppet.puppet.link import firmware

    with firmware.running("native") as (path, proc):
        _FIRMWARES[path] = proc
        try:
            yield path
        finally:
            _FIRMWARES.pop(path, None)
