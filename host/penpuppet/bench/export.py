"""Export figures: how many seconds of show a second of exporting makes, at 640x360 and 25 fps."""

from __future__ import annotations

import os
import tempfile
import time

from penpuppet.bench.timing import Figures
from penpuppet.export import export_gif, export_mp4, ffmpeg_path
from penpuppet.show.files import load_show

SHOW = "shadow-play"  # the longest bundled show (6.4 s), joints and bones in every colour


def bench_export(quick: bool = False) -> Figures:
    show = load_show(SHOW)
    figures: Figures = {}
    with tempfile.TemporaryDirectory() as folder:
        runs = [("gif", export_gif)]
        try:
            ffmpeg_path()
            runs.append(("mp4", export_mp4))
        except RuntimeError:  # no ffmpeg: the figure is reported as missing
            figures["export_mp4_realtime_x"] = None
        for kind, export in runs:
            best = float("inf")
            for _ in range(1 if quick else 3):
                t0 = time.perf_counter()
                export(show, os.path.join(folder, f"bench.{kind}"), 25.0, (640, 360))
                best = min(best, time.perf_counter() - t0)
            figures[f"export_{kind}_realtime_x"] = round(show.duration / best, 2)
    return figures
