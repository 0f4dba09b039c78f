"""The random runs of ``sacn`` and ``artnet``: the frames sent to the output's simulated twin on
loopback, decoded there from the wire (8- or 16-bit slots) and checked; outages are the network
refusing the frames (no route), and a run after a STOP or an outage begins from the values the
receiver holds."""

from __future__ import annotations

import errno
import math
import random
from dataclasses import dataclass

import numpy as np

from penpuppet.puppet.artnet.driver import ArtnetBackend
from penpuppet.puppet.artnet.sim import ArtnetReceiver
from penpuppet.puppet.contract import ContractChecker, Violation
from penpuppet.puppet.dmx.receiver import LoopbackReceiver
from penpuppet.puppet.dmx.slots import forget, read_values, widths
from penpuppet.puppet.dmx.udp import UdpSender
from penpuppet.puppet.errors import OutputError, OutputLost
from penpuppet.puppet.model import Channel, Puppet
from penpuppet.puppet.output import PuppetOutput
from penpuppet.puppet.sacn.driver import SacnBackend
from penpuppet.puppet.sacn.sim import SacnReceiver
from penpuppet.puppet.scenario.drive import Clock, Result, drive, start_output
from penpuppet.rig import Rig

ARRIVAL_S = (
    5.0  # the most a frame may take on loopback before the run fails (a bound, not a figure)
)


class FailingSender(UdpSender):
    """The network, refusing every frame while ``down`` (no route), then back."""

    down = False

    def open(self, probe: bytes | None = None) -> None:
        if self.down:
            raise OutputError(f"{self.spec}: injected: no route")
        super().open(probe)

    def send(self, data: bytes | bytearray) -> None:
        if self.down and self.sock is not None:
            raise OutputLost(self.problem(OSError(errno.ENETUNREACH, "injected: no route")))
        super().send(data)


def random_dmx_puppet(rng: random.Random, kind: str, rig: Rig) -> Puppet:
    """Its channels 8 or 16 bits, all alike or (one run in three) each its own."""
    bits = rng.choice((8, 16))
    mixed = rng.random() < 1 / 3
    n = rng.randint(1, 5)
    joints = rng.sample([j for j in rig.joint_names if j != rig.root], n)
    grid = 2 if mixed or bits == 16 else 1  # slots between channel starts
    starts = sorted(rng.sample(range(1, 512 // grid), n))
    channels = []
    for start, joint in zip(starts, joints, strict=True):
        own = rng.choice((8, 16)) if mixed else bits
        top = (1 << own) - 1
        span_min = 0.1 * top
        lo = rng.uniform(0, top - span_min)
        hi = rng.uniform(lo + span_min, top)
        channels.append(
            Channel(
                start * grid - (grid - 1),
                joint,
                neutral=rng.uniform(lo, hi),
                units_per_drive=rng.uniform(0.5, 2.0) * top / 180.0,
                minimum=round(lo, 2),
                maximum=round(hi, 2),
                max_speed=rng.uniform(0.05, 1.5) * top,
                max_accel=rng.uniform(0.3, 12.0) * top,
                rest=rng.uniform(lo, hi),
                zero=math.degrees(rig.rest_angles[rig.index[joint]]),
                direction=rng.choice((1, -1)),
                bits=own if mixed and own != bits else None,
            )
        )
    return Puppet(kind, tuple(channels), 44.0, {"bits": bits})


@dataclass
class _Run:
    backend: SacnBackend | ArtnetBackend | None = None
    checker: ContractChecker | None = None
    sent: int = 0  # datagrams sent over the run (every connection's)
    counted: int = 0  # of the current connection's sender
    recoveries: int = 0  # the output's reconnections seen
    down: bool = False


def run_dmx(
    rng: random.Random, rig: Rig, puppet: Puppet, frames: int, result: Result, at_speed: float
) -> None:
    kind = puppet.backend
    addresses = [c.address for c in puppet.channels]
    bits = widths(puppet)
    universe = rng.randint(1, 200)
    receiver: LoopbackReceiver = SacnReceiver() if kind == "sacn" else ArtnetReceiver()
    state = _Run()
    for name in ("sacn", "artnet"):  # a port used before: nothing of that run is held there
        forget((name, "127.0.0.1", receiver.port, universe))

    def arrived() -> np.ndarray:
        """The frames sent so far, arrived: the values of the last."""
        assert state.backend is not None
        sender = state.backend.sender
        state.sent += sender.sent - state.counted
        state.counted = sender.sent
        if not receiver.wait(lambda r: r.datagrams >= state.sent, ARRIVAL_S):
            raise RuntimeError(f"{kind}: frames sent did not arrive on loopback")
        return np.array(read_values(receiver.state(universe).slots, addresses, bits), float)

    def start(clock: Clock) -> PuppetOutput:
        backend: SacnBackend | ArtnetBackend
        lo, hi = puppet.minimum.tolist(), puppet.maximum.tolist()
        if kind == "sacn":
            backend = SacnBackend(universe, "127.0.0.1", receiver.port, addresses, bits, lo, hi)
        else:
            backend = ArtnetBackend("127.0.0.1", universe, receiver.port, addresses, bits, lo, hi)
        sender = FailingSender(backend.sender.spec, "127.0.0.1", receiver.port)
        sender.down = state.down
        backend.sender = sender
        checker = ContractChecker.for_puppet(puppet, 1.0 / puppet.rate_hz, 1.0)
        # the receiver holds what the last connection sent it: a new one begins there
        checker.begin(None if state.checker is None else state.checker.position)
        state.backend, state.checker, state.counted, state.recoveries = backend, checker, 0, 0
        return start_output(rig, puppet, backend, clock, result)

    def after_tick(out: PuppetOutput) -> None:
        assert state.checker is not None
        if out.recoveries > state.recoveries:
            # reconnected: the receiver held the last frame that came, standing still
            state.recoveries = out.recoveries
            state.checker.begin(state.checker.position)
        before = state.sent
        values = arrived()
        if state.sent > before:  # a frame went (none while the network refuses them)
            state.checker.command(values)

    def stopped(out: PuppetOutput) -> None:
        checker = state.checker
        assert checker is not None
        last = checker.position
        values = arrived()
        held = receiver.state(universe)
        if held.frames and not np.allclose(values, last, atol=0.5):
            result.violations.append(Violation(-1, result.frames, "the values moved at STOP"))
        if kind == "sacn" and held.frames and out.lost is None and not held.terminated:
            result.violations.append(Violation(-1, result.frames, "no stream end at STOP"))
        result.commands += checker.commands
        result.violations += checker.violations
        checker.violations = []
        checker.commands = 0

    def gone(away: bool) -> None:
        state.down = away
        assert state.backend is not None and isinstance(state.backend.sender, FailingSender)
        state.backend.sender.down = away

    try:
        drive(rng, rig, puppet, frames, result, start, after_tick, stopped, gone, at_speed=at_speed)
    finally:
        receiver.close()
