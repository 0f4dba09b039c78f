"""The random runs of ``pca9685``: the simulated boards' bus writes replayed into chips of our
own, every pulse checked; outages are the I2C bus failing, perhaps in the middle of a frame."""

from __future__ import annotations

import errno
import math
import random
from dataclasses import dataclass

import numpy as np

from penpuppet.puppet.contract import ContractChecker, Violation
from penpuppet.puppet.model import Puppet
from penpuppet.puppet.output import PuppetOutput
from penpuppet.puppet.pca9685.driver import MIN_GAP_US, PCA9685Backend
from penpuppet.puppet.pca9685.registers import FULL, LED0_ON_L
from penpuppet.puppet.pca9685.sim import SimBus, SimChip
from penpuppet.puppet.scenario.drive import Clock, Result, drive, start_output
from penpuppet.rig import Rig


class FailingBus(SimBus):
    """The boards' bus, failing while ``down`` (after ``passing`` more transactions, so an
    outage may begin in the middle of a frame's writes): an I2C error, then back."""

    down = False
    passing = 0

    def _chip(self, addr: int) -> SimChip:
        if self.down and not self.closed:
            if self.passing <= 0:
                raise OSError(errno.EIO, "injected: the I2C bus fails")
            self.passing -= 1
        return super()._chip(addr)


@dataclass
class _Run:
    bus: FailingBus | None = None  # the current connection's (from its start)
    checker: ContractChecker | None = None  # and its checker
    seen: int = 0  # the bus's writes replayed so far
    recoveries: int = 0  # the output's reconnections seen

    def current(self) -> tuple[FailingBus, ContractChecker]:
        assert self.bus is not None and self.checker is not None, "no connection started"
        return self.bus, self.checker


def run_pca9685(
    rng: random.Random, rig: Rig, puppet: Puppet, frames: int, result: Result, at_speed: float
) -> None:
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
    state = _Run()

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
        for addr, reg, data in log[state.seen :]:
            shadow.write_i2c_block_data(addr, reg, list(data))
            for r in range(reg, reg + len(data)):
                if LED0_ON_L <= r < LED0_ON_L + 64:
                    written.add(16 * addresses.index(addr) + (r - LED0_ON_L) // 4)
        state.seen = len(log)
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

    def start(clock: Clock) -> PuppetOutput:
        bus = FailingBus(addresses, chips=chips)
        bus.log = []
        state.bus, state.seen, state.recoveries = bus, 0, 0
        checker = ContractChecker.for_puppet(puppet, period, 1e6 / (50.0 * 4096.0) * 1.1)
        where = standing()  # a last pulse outside the range says nothing: from rest
        known = np.isfinite(where) & (where >= checker.lo) & (where <= checker.hi)
        checker.begin(np.where(known, where, checker.rest))
        state.checker = checker
        backend = PCA9685Backend(
            bus,
            addresses,
            channels,
            longest_us=max(c.maximum for c in puppet.channels),
        )
        out = start_output(rig, puppet, backend, clock, result)
        replay(bus)
        return out

    def after_tick(out: PuppetOutput) -> None:
        bus, checker = state.current()
        if out.recoveries > state.recoveries:
            # reconnected: every output stands still where its board drove it last
            state.recoveries = out.recoveries
            where = standing()
            known = np.isfinite(where) & (where >= checker.lo) & (where <= checker.hi)
            checker.begin(np.where(known, where, checker.position))
        written = replay(bus)
        us = pulses()
        # what this tick sent (a board cut off by a bus error holds its pulse: nothing sent)
        on = [k for k in range(len(us)) if math.isfinite(us[k]) and channels[k] in written]
        checker.command(us, on)

    def stopped(out: PuppetOutput) -> None:
        bus, checker = state.current()
        replay(bus)
        if np.isfinite(pulses()).any() and out.lost is None:  # (lost: it cannot be reached)
            result.violations.append(Violation(-1, result.frames, "outputs pulse after STOP"))
        result.commands += checker.commands
        result.violations += checker.violations

    def gone(away: bool) -> None:
        bus, _ = state.current()
        bus.down, bus.passing = away, rng.randint(0, 3)

    drive(rng, rig, puppet, frames, result, start, after_tick, stopped, gone, at_speed=at_speed)


def _copy_chip(chip: SimChip) -> SimChip:
    twin = SimChip(chip.oscillator)
    twin.regs[:] = chip.regs
    return twin
