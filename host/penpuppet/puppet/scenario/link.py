"""The random runs of ``link``: the host's frames to the firmware (its native build, behind a
pty) parsed tick by tick; outages freeze the firmware, quiet moments let its failsafe act."""

from __future__ import annotations

import math
import os
import random
import signal
import struct
import subprocess
import time
from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import dataclass, field

import numpy as np

from penpuppet.puppet.contract import ContractChecker
from penpuppet.puppet.link import firmware
from penpuppet.puppet.link import protocol as lp
from penpuppet.puppet.link.driver import LinkBackend, LinkBus
from penpuppet.puppet.model import Puppet
from penpuppet.puppet.output import PuppetOutput
from penpuppet.puppet.scenario.drive import Clock, Result, drive, start_output
from penpuppet.rig import Rig

QUIET_S = 0.6  # a host stall longer than the firmware's failsafe (500 ms: relax)
_FIRMWARES: dict[str, subprocess.Popen[str]] = {}  # pty -> the firmware's process


@dataclass
class _Wire:
    """What the host wrote, decoded frame by frame against the current connection's checker."""

    written: bytearray = field(default_factory=bytearray)  # not yet decoded
    frozen: bool = False  # the firmware's process is stopped (SIGSTOP)
    checker: ContractChecker | None = None  # the current connection's (from its start)
    parser: lp.Parser = field(default_factory=lp.Parser)

    def checking(self) -> ContractChecker:
        assert self.checker is not None, "no connection started"
        return self.checker


def run_link(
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
    period = 1.0 / puppet.rate_hz
    state = _Wire()
    by_address = {c.address: k for k, c in enumerate(puppet.channels)}
    proc = _FIRMWARES.get(port)

    class TappedBus(LinkBus):
        """The driver's own bus, with every byte it writes kept for decoding."""

        def open(self) -> None:
            super().open()
            serial = self.serial_port()
            write = serial.write

            def tapped(data: bytes) -> int | None:
                state.written.extend(data)
                return write(data)

            serial.write = tapped

    def decode() -> None:
        checker = state.checking()
        for f in state.parser.feed(bytes(state.written)):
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
                slot = by_address.get(ch)
                if slot is None:
                    continue
                c = puppet.channels[slot]
                if lo < c.minimum - 0.5 or hi > c.maximum + 0.5 or speed > c.max_speed + 0.5:
                    checker.bad(slot, f"configured {lo}..{hi} at {speed}/s beyond the calibration")
        state.written.clear()

    def start(clock: Clock) -> PuppetOutput:
        checker = ContractChecker.for_puppet(puppet, period, 0.5)
        checker.begin(checker.rest)  # the link cannot say: a run starts from rest
        state.checker, state.parser = checker, lp.Parser()
        backend = LinkBackend(TappedBus(port), puppet.channels)
        return start_output(rig, puppet, backend, clock, result)

    def freeze(on: bool) -> None:
        if proc is not None and on != state.frozen:
            os.kill(proc.pid, signal.SIGSTOP if on else signal.SIGCONT)
            state.frozen = on

    def gone(away: bool) -> None:
        freeze(away)

    def after_tick(out: PuppetOutput) -> None:
        if state.frozen:
            if out.lost_since is None:
                time.sleep(period)  # the driver's heartbeat runs on the wall clock
            else:
                freeze(False)  # found frozen: it goes on, and the output reconnects
        decode()

    def quiet(out: PuppetOutput) -> float:
        decode()
        time.sleep(QUIET_S)  # no frame: the firmware's failsafe relaxes the servos
        state.checking().begin(None)  # they stand where the last targets left them
        result.events.append("quiet")
        return QUIET_S

    def stopped(out: PuppetOutput) -> None:
        freeze(False)
        decode()
        checker = state.checking()
        result.commands += checker.commands
        result.violations += checker.violations

    drive(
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
    with firmware.running("native") as (path, proc):
        _FIRMWARES[path] = proc
        try:
            yield path
        finally:
            _FIRMWARES.pop(path, None)
