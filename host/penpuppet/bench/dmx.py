"""Network DMX figures: the sACN output's frames as the ``sacn`` package's own receiver takes
them on loopback, in a process of its own (a receiver is another device: it must not share the
sender's interpreter lock), each arrival stamped there (``sacn_rate_hz``, ``sacn_period_p99_ms``
at the puppet's 44 Hz; ``sacn_frames_lost``: sent by the output loop and not taken)."""

from __future__ import annotations

import json
import subprocess
import sys
import time

import numpy as np

from penpuppet.bench.timing import Figures
from penpuppet.puppet import default_puppet, open_output
from penpuppet.puppet.figures import period_error_p99_ms
from penpuppet.puppet.output import PuppetOutput, realtime_priority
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


def bench_sacn(quick: bool = False) -> Figures:
    """The walk played to ``sacn:1@127.0.0.1`` (a free port) for 1 s (quick) or 5 s, its poses
    offered at 50 Hz as ``play`` offers them; the output loop at the puppet's 44 Hz."""
    rig = load_rig("child")
    show = load_show("walk")
    puppet = default_puppet(rig, "sacn")
    receiver = subprocess.Popen(
        [sys.executable, "-c", RECEIVER], stdin=subprocess.PIPE, stdout=subprocess.PIPE, text=True
    )
    try:
        assert receiver.stdout is not None and receiver.stdin is not None
        port = int(receiver.stdout.readline())
        out = open_output(f"sacn:1@127.0.0.1:{port}", rig, puppet=puppet)
        assert isinstance(out, PuppetOutput)
        seconds = 1.0 if quick else 5.0
        with realtime_priority():
            began = time.monotonic()
            while (now := time.monotonic()) - began < seconds:
                pose: Pose = show.composer.pose_at((now - began) % show.duration)
                out.send(pose, now)
                time.sleep(0.02)
            out.stop()
        time.sleep(0.2)  # the last frames on their way
        taken = json.loads(receiver.communicate("\n", timeout=10)[0])
    finally:
        if receiver.poll() is None:
            receiver.kill()
            receiver.wait()
    if out.error:
        raise RuntimeError(f"the sacn output failed: {out.error}")
    arrivals = np.array(taken["arrivals"][: out.frames])  # (the stream's end not counted)
    intervals = np.diff(arrivals)
    return {
        "sacn_rate_hz": round(float(len(intervals) / (arrivals[-1] - arrivals[0])), 2),
        "sacn_period_p99_ms": round(period_error_p99_ms(intervals, 1.0 / puppet.rate_hz), 3),
        "sacn_frames_lost": out.frames - len(arrivals),
        "sacn_frames_decoded": int(taken["decoded"]),
    }
