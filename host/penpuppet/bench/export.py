"""Export figures: how many seconds of show a second of exporting makes, at 640x360 and 25 fps.

``export_gif_realtime_x`` and ``export_mp4_realtime_x`` (MP4: H.264 by the bundled ffmpeg,
x264's ``veryfast`` preset at its default quality, CRF 23) are the best of three runs by the
wall clock; ``export_gif_cpu_ms`` and ``export_mp4_cpu_ms`` the CPU time of the best-timed run
(the exporter's and ffmpeg's together), which load on a shared machine changes less. Measured
in a fresh interpreter, as ``penpuppet export`` runs: the app's figures load Qt into this one.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import tempfile
import time

from penpuppet.bench.timing import Figures
from penpuppet.export import export_gif, export_mp4, ffmpeg_path
from penpuppet.show.files import load_show

SHOW = "shadow-play"  # the longest bundled show (6.4 s), joints and bones in every colour


def bench_export(quick: bool = False) -> Figures:
    runs = "1" if quick else "3"
    child = subprocess.run(
        [sys.executable, "-m", "penpuppet.bench.export", runs],
        capture_output=True,
        text=True,
        check=False,
    )
    if child.returncode != 0:
        raise RuntimeError(f"the export figures failed: {child.stderr.strip()[-300:]}")
    figures: Figures = json.loads(child.stdout)
    return figures


def measure(runs: int) -> Figures:
    show = load_show(SHOW)
    figures: Figures = {}
    with tempfile.TemporaryDirectory() as folder:
        kinds = [("gif", export_gif)]
        try:
            ffmpeg_path()
            kinds.append(("mp4", export_mp4))
        except RuntimeError:  # no ffmpeg: the figures are reported as missing
            figures["export_mp4_realtime_x"] = figures["export_mp4_cpu_ms"] = None
        for kind, export in kinds:
            best, cpu = float("inf"), 0.0
            for _ in range(runs):
                c0, t0 = os.times(), time.perf_counter()
                export(show, os.path.join(folder, f"bench.{kind}"), 25.0, (640, 360))
                wall, c1 = time.perf_counter() - t0, os.times()
                if wall < best:
                    best = wall
                    cpu = sum(c1[:4]) - sum(c0[:4])  # user and system, ours and ffmpeg's
            figures[f"export_{kind}_realtime_x"] = round(show.duration / best, 2)
            figures[f"export_{kind}_cpu_ms"] = round(1000 * cpu)
    return figures


if __name__ == "__main__":  # bench_export's fresh interpreter
    print(json.dumps(measure(int(sys.argv[1]))))
