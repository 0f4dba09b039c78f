"""What every random run shares: the random puppet and its targets, the schedule of STOPs,
pauses, outages and quiet moments, and the loop that drives an output through them on an
injected clock (the runs themselves: ``scenario/<kind>.py``)."""

from __future__ import annotations

import math
import random
from collections.abc import Callable, Iterator
from dataclasses import dataclass, field

import numpy as np

from penpuppet.puppet.backend import Backend
from penpuppet.puppet.contract import Violation
from penpuppet.puppet.model import Channel, Puppet
from penpuppet.puppet.output import PuppetOutput
from penpuppet.rig import Pose, Rig
from penpuppet.rig.pose import ANGLES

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


class Clock:
    def __init__(self) -> None:
        self.now = 0.0

    def __call__(self) -> float:
        return self.now


def schedule(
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


def moving(out: PuppetOutput, fraction: float) -> bool:
    """Some channel moves at ``fraction`` of its speed limit or more (a loss that matters)."""
    s = out.safety
    return bool(np.any(np.abs(s.velocity) >= fraction * s.vmax))


def drive(
    rng: random.Random,
    rig: Rig,
    puppet: Puppet,
    frames: int,
    result: Result,
    start: Callable[[Clock], PuppetOutput],  # begins a run (and its checking)
    after_tick: Callable[[PuppetOutput], None],  # decodes what this tick sent
    stopped: Callable[[PuppetOutput], None],  # a run ended: check it
    gone: Callable[[bool], None] | None = None,  # the device stops answering, or answers again
    quiet: Callable[[PuppetOutput], float] | None = None,  # the host stalls: for how long (s)
    at_speed: float = 0.5,  # how often an outage waits until a channel moves fast
) -> None:
    clock = Clock()
    out = start(clock)
    result.runs += 1
    away = False
    plan = schedule(rng, frames, gone is not None, quiet is not None)
    waits: bool | None = None  # this outage waits for a channel at a fifth of its speed, or more
    for what, units in zip(plan, targets(rng, puppet, frames), strict=True):
        clock.now += out.period
        if what == "gone" and not away and gone is not None:
            if waits is None:
                waits = rng.random() < at_speed
            if waits and not moving(out, 0.2):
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


def start_output(
    rig: Rig, puppet: Puppet, backend: Backend, clock: Clock, result: Result
) -> PuppetOutput:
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
