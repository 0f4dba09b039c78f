"""Show file and recording figures: loading an hour-long take, its memory, and what a crash
costs a recording (``live --record`` killed, the journal's syncs)."""

from __future__ import annotations

import json
import math
import os
import signal
import subprocess
import sys
import tempfile
import time
import tracemalloc

import numpy as np

from penpuppet.bench.timing import Figures, median_ms, time_each
from penpuppet.perform.takes import PenTake, Samples
from penpuppet.show.files import load_show, save_show
from penpuppet.show.journal import journal_path, read_journal
from penpuppet.show.recording import Recorder


def bench_show(quick: bool = False) -> Figures:
    """Loading a show holding an hour-long 200 Hz take, and that show's memory."""
    show = load_show("walk")
    n = (60 if quick else 3600) * 200
    t = np.arange(n) / 200
    samples = Samples.of(
        t, 0.5 + 0.4 * np.sin(t), 0.5 + 0.1 * np.cos(t), np.full(n, 0.7), np.ones(n)
    )
    long = show.with_take("limbs", PenTake("stride", 4.0, samples))
    with tempfile.TemporaryDirectory() as folder:
        path = os.path.join(folder, "hour.json")
        save_show(long, path)
        times = time_each(load_show, [(path,)] * 3)
        tracemalloc.start()
        loaded = load_show(path)
        current, _ = tracemalloc.get_traced_memory()
        tracemalloc.stop()
        del loaded
    key = "show_load_1min_ms" if quick else "show_load_1h_ms"
    return {
        key: round(median_ms(times), 1),
        ("show_1min_mb" if quick else "show_1h_mb"): round(current / 2**20, 1),
    }


def bench_journal(quick: bool = False) -> Figures:
    """What a crash costs a recording. ``kill9_lost_s_max``: ``live --record`` killed with
    SIGKILL at random moments (at least 10 times), the seconds of take between the kill and
    the last sample the journal kept (target at most 0.25). ``journal_sync_ms``: the longest
    gap between two syncs of a journal to the disk while recording at 200 Hz (a power cut
    loses at most that; target 250)."""
    rng = np.random.default_rng(11)
    lost = []
    with tempfile.TemporaryDirectory() as folder:
        trace = os.path.join(folder, "pen.jsonl")
        with open(trace, "w") as f:
            for k in range(4000):  # 20 s at 200 Hz, longer than any run here
                f.write(json.dumps({"t": k / 200, "x": 0.5 + 0.3 * math.sin(k / 40), "y": 0.5}))
                f.write("\n")
        for n in range(3 if quick else 10):
            out = os.path.join(folder, f"take{n}.json")
            proc = subprocess.Popen(
                [sys.executable, "-m", "penpuppet", "live", "--pen", f"trace:{trace}",
                 "--show", "walk", "--record", out],
                stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
            )  # fmt: skip
            journal = journal_path(out)
            deadline = time.monotonic() + 30
            while not journal.exists() and time.monotonic() < deadline:
                time.sleep(0.005)
            time.sleep(float(rng.uniform(0.3, 1.2)))
            killed_at = time.time()
            proc.send_signal(signal.SIGKILL)
            proc.wait()
            contents = read_journal(journal)
            assert contents.header is not None  # the kill comes long after the header is written
            taken = contents.samples.duration if contents.samples is not None else 0.0
            lost.append(killed_at - contents.header["started"] - taken)
        show = load_show("walk")
        gaps = []
        rec = Recorder(
            show, os.path.join(folder, "sync.json"), show.layer("limbs"), start=4.0,
            key_set="stride",
        )  # fmt: skip
        last = rec.journal.synced_at
        t0 = time.monotonic()
        while time.monotonic() - t0 < (1.0 if quick else 3.0):
            rec.add(time.monotonic() - t0, 0.5, 0.5, 0.5, 1)
            time.sleep(0.005)
            if rec.journal.synced_at != last:
                gaps.append(rec.journal.synced_at - last)
                last = rec.journal.synced_at
        rec.finish()
    return {
        "kill9_lost_s_max": round(max(lost), 4),
        "kill9_kills": len(lost),
        "journal_sync_ms": round(1000 * max(gaps), 1) if gaps else None,
    }
