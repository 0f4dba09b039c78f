"""The random runs of ``feetech``: the emulator's packet log replayed into control tables of our
own, every goal checked; outages are every servo going silent (their power failing)."""

from __future__ import annotations

import random
import time
from dataclasses import dataclass, field

from penpuppet.puppet.contract import ContractChecker
from penpuppet.puppet.feetech.backend import FeetechBackend
from penpuppet.puppet.feetech.bus import FeetechBus
from penpuppet.puppet.feetech.contract import check_feetech
from penpuppet.puppet.feetech.sim import FeetechEmulator
from penpuppet.puppet.model import Puppet
from penpuppet.puppet.output import PuppetOutput
from penpuppet.puppet.scenario.drive import Clock, Result, drive, start_output
from penpuppet.rig import Rig


@dataclass
class _Connection:
    """Where the servos stood when the output last opened, and its first packet in the log."""

    present: list[float] = field(default_factory=list)
    first: int = 0


def run_feetech(
    rng: random.Random, rig: Rig, puppet: Puppet, frames: int, result: Result, at_speed: float
) -> None:
    ids = [c.address for c in puppet.channels]
    period = 1.0 / puppet.rate_hz
    now = _Connection()
    with FeetechEmulator(ids, record=True, time_scale=50.0) as emu:

        def hands() -> None:  # servos left anywhere, in range or up to 300 steps out
            for c in puppet.channels:
                if rng.random() < 0.6:
                    where = rng.uniform(c.minimum - 300.0, c.maximum + 300.0)
                    emu.move_by_hand(c.address, min(max(where, 0.0), 4095.0))

        def start(clock: Clock) -> PuppetOutput:
            hands()
            now.present = [float(emu.present(i)) for i in ids]
            now.first = len(emu.log or [])
            backend = FeetechBackend(FeetechBus(emu.path), ids, puppet.channels, clock=clock)
            return start_output(rig, puppet, backend, clock, result)

        def gone(away: bool) -> None:  # the servos' power fails, and comes back
            emu.faults.silent = set(ids) if away else set()

        def stopped(out: PuppetOutput) -> None:
            deadline = time.monotonic() + 2.0
            while time.monotonic() < deadline and any(
                emu.servo(i).get("torque_enable") for i in ids
            ):
                time.sleep(0.002)  # the broadcast torque-off on its way
            packets = list(emu.log or [])[now.first :]
            checker = ContractChecker.for_puppet(puppet, period, 1.0)
            check_feetech(checker, packets, "sts3215", now.present)
            result.commands += checker.commands
            result.violations += checker.violations

        drive(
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
