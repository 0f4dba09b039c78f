"""Pen to wire: a simulated tablet's 200 Hz report read -> decode, filter, panel, key set, layers
-> the output loop -> safety -> the command's bytes written to the Feetech emulator's pty and to
the native firmware's pty (the first write after the command was handed to the back-end that
carries goals: a SYNC_WRITE of goal positions, a SET_TARGETS frame; never a heartbeat), each
device in a process of its own.
What a puppeteer feels; the figures are the 99th and 50th percentiles over the poses sent, with
the composition's own share (report's sample to pose) and the machine's load average beside
them: the machine is shared, and the figures swing with it."""

from __future__ import annotations

import contextlib
import math
import os
import subprocess
import sys
import time
from collections.abc import Iterator
from pathlib import Path

import numpy as np
import serial

from penpuppet.bench.timing import Figures
from penpuppet.pen.filter import PenFilter
from penpuppet.pen.hid.builder import pen_report, standard_pen
from penpuppet.pen.hid.device import Tablet
from penpuppet.pen.hid.sim import SimHid, SimTablet
from penpuppet.pen.mapping import PanelMapping
from penpuppet.pen.source import to_panel
from penpuppet.perform.layers import Composer, LiveInput
from penpuppet.puppet import default_puppet, open_output
from penpuppet.puppet.feetech.protocol import SYNC_WRITE
from penpuppet.puppet.feetech.tables import STS3215
from penpuppet.puppet.link import firmware
from penpuppet.puppet.link import protocol as link_protocol
from penpuppet.puppet.output import PuppetOutput
from penpuppet.puppet.pacing import realtime_priority
from penpuppet.show.files import load_show
from penpuppet.show.model import Show

DEVICE_PRIORITY = 5  # SCHED_FIFO for a simulated device, below the host's threads (10)


def _apart(pid: int) -> None:
    """A device process at real-time priority where permitted, each of its threads: a real
    device runs on its own hardware, so a busy host never starves it (a starved emulator
    answers no heartbeat, and the output is lost and reconnects: no latency of the host's)."""
    for task in Path(f"/proc/{pid}/task").glob("*"):
        with contextlib.suppress(AttributeError, OSError, ValueError):
            os.sched_setscheduler(int(task.name), os.SCHED_FIFO, os.sched_param(DEVICE_PRIORITY))


@contextlib.contextmanager
def _device(kind: str, ids: list[int]) -> Iterator[str]:
    """The device in a process of its own, as a real one is apart from the host (in this
    process its thread would take turns with the feeder for the interpreter's lock)."""
    if kind == "feetech":
        argv = [sys.executable, "-m", "penpuppet", "sim", "feetech"]
        argv += ["--ids", ",".join(str(i) for i in ids)]
        with subprocess.Popen(argv, stdout=subprocess.PIPE, text=True) as proc:
            try:
                assert proc.stdout is not None  # stdout=PIPE
                line = proc.stdout.readline().strip()
                if not line.startswith("pty: "):
                    raise RuntimeError(f"the Feetech emulator did not start: {line!r}")
                _apart(proc.pid)
                yield f"feetech:{line.split(' ', 1)[1]}"
            finally:
                proc.terminate()
    else:
        with firmware.running("native") as (path, proc):
            _apart(proc.pid)
            yield f"link:{path}"


GOAL_POSITION = STS3215.registers["goal_position"][0]


def bench_e2e(quick: bool = False) -> Figures:
    show = load_show("walk")
    composer = show.composer
    figures: Figures = {}
    kinds = ["feetech"] + (["link"] if firmware.available() else [])
    reports = 200 if quick else 800  # at 200 Hz
    stroke = [
        pen_report(2, 16000 + int(12000 * math.sin(k / 30)), 10000, 3000, tip=True)
        for k in range(reports)
    ]
    composing: list[float] = []
    for kind in kinds:
        lat = _pen_to_wire(kind, show, composer, stroke, composing)
        for q in (99, 50):
            figures[f"e2e_latency_p{q}_us_{kind}"] = (
                round(float(np.percentile(lat, q)) * 1e6, 1) if lat else None
            )
    for q in (99, 50):
        measured = [figures[f"e2e_latency_p{q}_us_{kind}"] for kind in kinds]
        known = [v for v in measured if v is not None]
        figures[f"e2e_latency_p{q}_us"] = max(known) if known else None
    figures["e2e_compose_p50_us"] = round(float(np.percentile(composing, 50)) * 1e6, 1)
    figures["e2e_compose_p99_us"] = round(float(np.percentile(composing, 99)) * 1e6, 1)
    figures["e2e_load_1min"] = round(os.getloadavg()[0], 2)
    return figures


def _carries_goals(kind: str, data: bytes) -> bool:
    """Whether a write is a frame's command: the goals' SYNC_WRITE, the link's SET_TARGETS."""
    if kind == "feetech":
        return len(data) > 5 and data[4] == SYNC_WRITE and data[5] == GOAL_POSITION
    return len(data) > 2 and data[2] == link_protocol.SET_TARGETS


def _pen_to_wire(
    kind: str, show: Show, composer: Composer, stroke: list[bytes], composing: list[float]
) -> list[float]:
    """Each sent pose's time, in seconds, from its report's arrival to its command's bytes on
    the port, over every pose the output loop sent; each composition's time into
    ``composing``."""
    puppet = default_puppet(show.rig, kind)
    writes: list[float] = []
    plain_write = serial.Serial.write

    # the time each write of goals to a port returned: their bytes on the pty
    def timed_write(port: serial.Serial, data: bytes) -> int | None:
        n = plain_write(port, data)
        if _carries_goals(kind, bytes(data)):
            writes.append(time.monotonic())
        return n

    serial.Serial.write = timed_write  # every port the back-ends open is a pyserial one
    try:
        with _device(kind, [c.address for c in puppet.channels]) as spec:
            out = open_output(spec, show.rig, None, puppet)
            assert isinstance(out, PuppetOutput)  # feetech and link: the output loop
            hid = SimHid([SimTablet(b"/dev/hidraw-e2e", 0x1234, 0x5678, standard_pen(), stroke)])
            tablet = Tablet(backend=hid).open()
            arrived: list[float] = []
            samples = to_panel(
                tablet.samples(
                    running=lambda: len(arrived) < len(stroke),
                    raw=lambda t, d: arrived.append(time.monotonic()),
                ),
                PanelMapping(),
                PenFilter(),
            )
            try:
                with realtime_priority():  # the feeder as live runs it
                    for s in samples:
                        began = time.monotonic()
                        pose = composer.pose_at(
                            1.0, LiveInput("limbs", s.x, s.y, s.pressure, key_set="stride")
                        )
                        composing.append(time.monotonic() - began)
                        out.send(pose, arrived[-1])
            finally:
                out.stop()
                tablet.close()
    finally:
        serial.Serial.write = plain_write
    wire = np.array(writes)
    lat = []
    for came, handed in list(out.sends):
        k = int(np.searchsorted(wire, handed))
        if k < len(wire):
            lat.append(wire[k] - came)
    return lat
