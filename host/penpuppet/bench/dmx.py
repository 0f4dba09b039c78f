"""Network DMX figures: the sACN output's frames as the ``sacn`` package's own receiver takes
them on loopback, in a process of its own (a receiver is another device: it must not share the
sender's interpreter lock), each arrival stamped there (``sacn_rate_hz``, ``sacn_period_p99_ms``
at the puppet's 44 Hz; ``sacn_frames_lost``: sent by the output loop and not taken); and the same
while another process floods the sACN input (``live --sacn-in``) in the output's process with
garbage and data packets as fast as it can (``sacn_in_flood_period_p99_ms``,
``sacn_in_flood_packets``: what the input took or ignored meanwhile)."""

from __future__ import annotations

import json
import subprocess
import sys
import time

import numpy as np

from penpuppet.bench.timing import Figures
from penpuppet.control.sacn_in import DeskOutput, SacnInput, parse_mapping
from penpuppet.puppet import default_puppet, open_output
from penpuppet.puppet.backend import Output
from penpuppet.puppet.figures import period_error_p99_ms
from penpuppet.puppet.output import PuppetOutput
from penpuppet.puppet.pacing import realtime_priority
from penpuppet.rig import Pose, load_rig
from penpuppet.show.files import load_show

RECEIVER = """
import json, os, sys
from penpuppet.puppet.sacn.sim import library_receiver
try:  # woken on time on a busy machine, as the output loop is, where permitted
    os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(10))
except (AttributeError, OSError):
    pass
receiver, sock = library_receiver()
decoded = []
receiver.register_listener("universe", lambda p: decoded.append(p.sequence), universe=1)
receiver.start()
print(sock.port, flush=True)
sys.stdin.readline()
receiver.stop()
print(json.dumps({"arrivals": sock.arrivals, "decoded": len(decoded)}))
"""


FLOOD = """
import socket, sys
from penpuppet.puppet.sacn.driver import SacnBackend
port, seconds = int(sys.argv[1]), float(sys.argv[2])
desk = SacnBackend(1, "127.0.0.1", port, [1], 8, [0.0], [255.0])
s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
import time
end = time.monotonic() + seconds
k = 0
while time.monotonic() < end:
    data = desk._next(bytes([k % 256])) if k % 2 else b"\\xff" * 600
    try:
        s.sendto(data, ("127.0.0.1", port))
    except OSError:
        pass
    k += 1
"""


def bench_sacn(quick: bool = False) -> Figures:
    figures = _played(quick, flood=False)
    del figures["sacn_in_packets"]  # (no input in that run)
    flooded = _played(quick, flood=True)
    figures["sacn_in_flood_period_p99_ms"] = flooded["sacn_period_p99_ms"]
    figures["sacn_in_flood_packets"] = flooded["sacn_in_packets"]
    return figures


def _played(quick: bool, flood: bool) -> Figures:
    """The walk played to ``sacn:1@127.0.0.1`` (a free port) for 1 s (quick) or 5 s, its poses
    offered at 50 Hz as ``play`` offers them; the output loop at the puppet's 44 Hz. ``flood``:
    through ``live``'s desk input, flooded all the while."""
    rig = load_rig("child")
    show = load_show("walk")
    puppet = default_puppet(rig, "sacn")
    receiver = subprocess.Popen(
        [sys.executable, "-c", RECEIVER], stdin=subprocess.PIPE, stdout=subprocess.PIPE, text=True
    )
    seconds = 1.0 if quick else 5.0
    desk: SacnInput | None = None
    flooder: subprocess.Popen[str] | None = None
    try:
        assert receiver.stdout is not None and receiver.stdin is not None
        port = int(receiver.stdout.readline())
        out = open_output(f"sacn:1@127.0.0.1:{port}", rig, puppet=puppet)
        assert isinstance(out, PuppetOutput)
        fed: Output = out
        if flood:
            desk = SacnInput([parse_mapping("1:1=head", rig)], "127.0.0.1", 0).start()
            fed = DeskOutput(out, desk, rig)
            flooder = subprocess.Popen(
                [sys.executable, "-c", FLOOD, str(desk.port), str(seconds + 0.5)], text=True
            )
        with realtime_priority():
            began = time.monotonic()
            while (now := time.monotonic()) - began < seconds:
                pose: Pose = show.composer.pose_at((now - began) % show.duration)
                fed.send(pose, now)
                time.sleep(0.02)
            fed.stop()
        time.sleep(0.2)  # the last frames on their way
        taken = json.loads(receiver.communicate("\n", timeout=10)[0])
    finally:
        for child in (receiver, flooder):
            if child is not None and child.poll() is None:
                child.kill()
                child.wait()
        if desk is not None:
            desk.close()
    if out.error:
        raise RuntimeError(f"the sacn output failed: {out.error}")
    arrivals = np.array(taken["arrivals"][: out.frames])  # (the stream's end not counted)
    intervals = np.diff(arrivals)
    return {
        "sacn_rate_hz": round(float(len(intervals) / (arrivals[-1] - arrivals[0])), 2),
        "sacn_period_p99_ms": round(period_error_p99_ms(intervals, 1.0 / puppet.rate_hz), 3),
        "sacn_frames_lost": out.frames - len(arrivals),
        "sacn_frames_decoded": int(taken["decoded"]),
        "sacn_in_packets": desk.taken + desk.ignored if desk is not None else 0,
    }
