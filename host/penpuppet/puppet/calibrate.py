"""Guided calibration, one channel at a time (``penpuppet calibrate``); each output's descriptor
says which of the two ways fits its devices.

By hand, for devices that say where they are (Feetech servos), as LeRobot does: torque off, the
puppeteer holds each joint at its centre (its drawn pose) and presses Enter, then moves it
through its whole range while the devices are read, and presses Enter again. The range becomes
the channel's limits and is written into the device's own limits too (a servo's angle limits),
so it clamps even without penpuppet. PWM servos cannot report where they are, so each channel is
nudged instead (+ and - by 10 us, ++ and -- by 50 us, =N to jump), to its centre and then to
each end of its travel.
"""

from __future__ import annotations

import threading
import time
from collections.abc import Callable
from dataclasses import replace

import numpy as np

from penpuppet.puppet.backend import Ask, Backend, Readable
from penpuppet.puppet.errors import OutputError
from penpuppet.puppet.model import Channel, Puppet

MIN_TRAVEL = 20  # steps: a range smaller than this was not really moved through
PWM_HARD = (500.0, 2500.0)  # microseconds no hobby servo is sent beyond, even while calibrating


class CalibrationError(Exception):
    pass


def _range_while(
    bus: Readable,
    ident: int,
    centre: int,
    ask: Ask,
    prompt: str,
    period: float,
) -> tuple[int, int]:
    """The lowest and highest position servo ``ident`` reaches until the prompt is answered.
    A read that gets no answer is tried again at the next period (a busy bus, a slow
    adapter); a servo silent for a whole second ends the calibration, said."""
    seen = [centre, centre]
    done = threading.Event()
    lost: list[OutputError] = []

    def watch() -> None:
        silent_since = None
        while not done.is_set():
            try:
                pos = bus.read_position(ident)
            except OutputError as e:
                now = time.monotonic()
                silent_since = silent_since or now
                if now - silent_since > 1.0:
                    lost.append(e)
                    return
            else:
                silent_since = None
                seen[0], seen[1] = min(seen[0], pos), max(seen[1], pos)
            time.sleep(period)

    watcher = threading.Thread(target=watch, daemon=True)
    watcher.start()
    try:
        ask(prompt)
    finally:
        done.set()
        watcher.join()
    if lost:
        raise CalibrationError(f"{lost[0]}: the servo stopped answering while it was moved")
    return seen[0], seen[1]


def calibrate_by_hand(puppet: Puppet, bus: Readable, ask: Ask, period: float = 0.02) -> Puppet:
    ids = [c.address for c in puppet.channels]
    bus.open()
    try:
        bus.check(ids)
        bus.set_torque(ids, False)
        channels = []
        for ch in puppet.channels:
            name = f"servo {ch.address} ({ch.drive})"
            ask(f"{name}: hold it at its centre, the drawn pose, then press Enter")
            centre = bus.read_position(ch.address)
            low, high = _range_while(
                bus,
                ch.address,
                centre,
                ask,
                f"{name}: move it through its whole range and back, then press Enter",
                period,
            )
            if high - low < MIN_TRAVEL or not low < centre < high:
                raise CalibrationError(
                    f"{name} moved only from {low} to {high} around {centre}: move it through "
                    "its range, past its centre both ways"
                )
            bus.write_limits(ch.address, low, high)
            channels.append(
                replace(
                    ch,
                    neutral=float(centre),
                    minimum=float(low),
                    maximum=float(high),
                    rest=float(centre),
                )
            )
        return replace(puppet, channels=tuple(channels))
    finally:
        bus.close()


def _nudge(ask: Ask, prompt: str, value: float, write: Callable[[float], None]) -> float:
    steps = {"+": 10.0, "++": 50.0, "-": -10.0, "--": -50.0}
    write(value)
    while True:
        line = ask(f"{prompt} at {value:.0f} us (+ - ++ -- =N, Enter accepts): ").strip()
        if not line:
            return value
        if line in steps:
            value += steps[line]
        elif line.startswith("="):
            try:
                value = float(line[1:])
            except ValueError:
                continue
        else:
            continue
        value = min(max(value, PWM_HARD[0]), PWM_HARD[1])
        write(value)


def calibrate_by_nudges(puppet: Puppet, backend: Backend, ask: Ask) -> Puppet:
    backend.open()
    pulses = [c.neutral for c in puppet.channels]  # the others hold their centres meanwhile
    try:
        channels: list[Channel] = []
        for k, ch in enumerate(puppet.channels):

            def write(us: float, k: int = k) -> None:
                pulses[k] = us
                backend.write(np.array(pulses))

            name = f"channel {ch.address} ({ch.drive})"
            centre = _nudge(ask, f"{name}: its centre, the drawn pose,", ch.neutral, write)
            one = _nudge(ask, f"{name}: one end of its travel,", centre, write)
            other = _nudge(ask, f"{name}: the other end,", centre, write)
            write(centre)
            low, high = sorted((one, other))
            if not low < centre < high:
                raise CalibrationError(
                    f"{name}: the centre {centre:.0f} us must lie between the "
                    f"ends {low:.0f} and {high:.0f} us"
                )
            direction = ch.direction if one <= other else -ch.direction
            channels.append(
                replace(
                    ch, neutral=centre, minimum=low, maximum=high, rest=centre, direction=direction
                )
            )
        return replace(puppet, channels=tuple(channels))
    finally:
        backend.stop()
        backend.close()
