"""Capture: the puppet moved by hand, torque off, recorded as a take (hardware -> animation).

Each channel's present position becomes its drive (a joint angle, or the root's x or y) through the
calibration, sampled at the puppet's rate into a channel take, journaled like any recording. The
take goes where ``perform.placement`` puts it (the caller may place it and pass the layer).
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from pathlib import Path

import numpy as np

from penpuppet.perform.layers import Layer
from penpuppet.perform.placement import place
from penpuppet.puppet.backend import Readable
from penpuppet.puppet.errors import OutputError
from penpuppet.puppet.model import Puppet
from penpuppet.show.journal import Lock
from penpuppet.show.model import Show
from penpuppet.show.recording import Recorder

MAX_MISSED = 10  # samples lost in a row before the capture gives up (the bus is gone)


def capture(
    show: Show,
    path: str | Path,
    puppet: Puppet,
    bus: Readable,
    *,
    layer: Layer | None = None,
    start: float | None = None,
    seconds: float | None = None,
    clock: Callable[[], float] = time.monotonic,
    sleep: Callable[[float], None] = time.sleep,
    running: Callable[[], bool] = lambda: True,
    lock: Lock | None = None,
) -> Show:
    ids = [c.address for c in puppet.channels]
    names = tuple(c.drive for c in puppet.channels)
    if len(set(names)) != len(names):
        raise ValueError("capture needs one channel per drive")
    if layer is None:  # no layer chosen: placed by the rule, as the caller would
        layer = place(show.rig, show.key_sets, show.layers, captured=names).layer
    bus.open()
    bus.check(ids)
    bus.set_torque(ids, False)
    rec = Recorder(
        show.with_layer(layer),
        path,
        layer,
        start=show.duration if start is None else start,
        channels=names,
        clock=clock,
        lock=lock,
    )
    scale = np.array([1.0 if n in ("root_x", "root_y") else math.pi / 180.0 for n in names])
    t0 = clock()
    period = 1.0 / puppet.rate_hz
    missed = 0
    try:
        while running() and (seconds is None or clock() - t0 <= seconds):
            try:
                got = bus.read_positions(ids)
            except OutputError:  # one sample lost (after the bus's retries): the next one comes
                missed += 1
                if missed > MAX_MISSED:
                    raise
            else:
                missed = 0
                drive = [c.to_drive(float(got[c.address])) for c in puppet.channels]
                rec.add_values(clock() - t0, (np.array(drive) * scale).tolist())
            sleep(max(0.0, period - (clock() - t0) % period))
    except KeyboardInterrupt:
        pass
    finally:
        bus.close()
    return rec.finish()
