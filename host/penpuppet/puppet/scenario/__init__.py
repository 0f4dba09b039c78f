"""Random runs of every back-end, every byte sent checked against the safety contract.

One run: a random puppet (random channels and calibrations), devices that start anywhere (servos
in and out of range, boards that last drove anything), and a random stream of targets (jumps,
far outside the range, NaN) interrupted by random STOPs (then a new connection, perhaps after
someone moved a servo by hand), lost inputs and lost outputs (every Feetech servo silent, the
PCA9685's I2C bus failing, perhaps mid-frame, the link's firmware frozen, the network refusing
sACN and Art-Net frames), each followed by the
reconnection, and for the link a quiet host (no frame past the firmware's own failsafe), every
resumption checked as a start from standing still where the device is. The output loop runs on an
injected clock; what reached each device is decoded from its own wire: the Feetech emulator's
packet log, the simulated PCA9685's bus writes replayed into chips of our own, the link's bytes
parsed frame by frame, the DMX frames decoded by the outputs' loopback twins. The property
test draws these runs with hypothesis; ``penpuppet bench`` counts ``unsafe_commands`` over a
large one.
"""

from __future__ import annotations

import random
from contextlib import ExitStack

from penpuppet.puppet.scenario.dmx import random_dmx_puppet, run_dmx
from penpuppet.puppet.scenario.drive import Result, random_puppet
from penpuppet.puppet.scenario.feetech import run_feetech
from penpuppet.puppet.scenario.link import link_firmware, run_link
from penpuppet.puppet.scenario.pca9685 import run_pca9685
from penpuppet.puppet.scenario.sim import run_sim
from penpuppet.rig import load_rig

KINDS = ("sim", "pca9685", "feetech", "link", "sacn", "artnet")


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
    dmx = kind in ("sacn", "artnet")
    puppet = random_dmx_puppet(rng, kind, rig) if dmx else random_puppet(rng, kind, rig)
    result = Result(kind)
    with ExitStack() as stack:
        if kind == "sim":
            run_sim(rng, rig, puppet, frames, result)
        elif kind == "pca9685":
            run_pca9685(rng, rig, puppet, frames, result, at_speed)
        elif kind == "feetech":
            run_feetech(rng, rig, puppet, frames, result, at_speed)
        elif kind == "link":
            if link_port is None:
                link_port = stack.enter_context(link_firmware())
            run_link(rng, rig, puppet, frames, link_port, result, at_speed)
        elif dmx:
            run_dmx(rng, rig, puppet, frames, result, at_speed)
        else:
            raise ValueError(f"unknown kind {kind!r} ({', '.join(KINDS)})")
    return result
