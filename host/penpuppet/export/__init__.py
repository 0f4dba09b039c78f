"""Exports of a show: joint angles as CSV, and the rendered character as GIF, MP4 or PNGs.

Frames are sampled at ``k / fps`` for k = 0 .. floor(duration * fps), from the composed show, so
every export of a show is the same: the CSV is identical byte for byte on every run. One module
a format (``table``, ``gif``, ``png``, ``mp4``) over the frames they share (``framing``); this
module is the package's interface.
"""

from penpuppet.export.framing import (
    MAX_FRAMES,
    MAX_ROWS,
    Frames,
    Progress,
    check_frames,
    frame_count,
    frame_times,
    frames,
    poses,
    progress_bar,
    view_frame,
)
from penpuppet.export.gif import export_gif, gif_palette, gif_timing
from penpuppet.export.mp4 import export_mp4, ffmpeg_path, ffmpeg_reason
from penpuppet.export.png import FRAME_MARK, FRAMES_TEMP, export_png
from penpuppet.export.table import export_csv

FORMATS = ("csv", "gif", "mp4", "png")

__all__ = [
    "FORMATS",
    "FRAMES_TEMP",
    "FRAME_MARK",
    "MAX_FRAMES",
    "MAX_ROWS",
    "Frames",
    "Progress",
    "check_frames",
    "export_csv",
    "export_gif",
    "export_mp4",
    "export_png",
    "ffmpeg_path",
    "ffmpeg_reason",
    "frame_count",
    "frame_times",
    "frames",
    "gif_palette",
    "gif_timing",
    "poses",
    "progress_bar",
    "view_frame",
]
