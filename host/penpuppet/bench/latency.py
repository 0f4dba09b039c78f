"""Pen to wire: a simulated tablet's 200 Hz report read -> decode, filter, panel, key set, layers
-> the output loop -> safety -> the command's bytes written to the Feetech emulator's pty and to
the native firmware's pty (the port's first write after the command was handed to the back-end),
each device in a process of its own.
What a puppeteer feels; the figure is the 99th percentile over the poses sent."""

from __future__ import annotations

import contextlib
import math
import subprocess
import sys
import time
from collections.abc import Iterator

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
from penpuppet.puppet.link import firmware
from penpuppet.puppet.output import PuppetOutput, realtime_priority
from penpuppet.show.files import load_show
from penpuppet.show.model import Show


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
                yield f"feetech:{line.split(' ', 1)[1]}"
            finally:
                proc.terminate()
    else:
        with firmware.running("native") as (path, _):
            yield f"link:{path}"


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
    for kind in kinds:
        p99 = _pen_to_wire(kind, show, composer, stroke)
        figures[f"e2e_latency_p99_us_{kind}"] = None if p99 is None else round(p99, 1)
    measured = [v for k, v in figures.items() if v is not None]
    figures["e2e_latency_p99_us"] = max(measured) if measured else None
    return figures


def _pen_to_wire(kind: str, show: Show, composer: Composer, stroke: list[bytes]) -> float | None:
    """The 99th percentile, in microseconds, of a report's arrival to its pose's bytes on the
    port, over every pose the output loop sent."""
    puppet = default_puppet(show.rig, kind)
    writes: list[float] = []
    plain_write = serial.Serial.write

    # the time each write to a port returned: bytes on the pty
    def timed_write(port: serial.Serial, data: bytes) -> int | None:
        n = plain_write(port, data)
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
                        pose = composer.pose_at(
                            1.0, LiveInput("limbs", s.x, s.y, s.pressure, key_set="stride")
                        )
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
    return float(np.percentile(lat, 99) * 1e6) if lat else None
