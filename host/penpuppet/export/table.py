"""Joint angles as CSV: one row a frame, one column a channel, identical byte for byte on every
run.
"""

from __future__ import annotations

import os
import sys

import numpy as np

from penpuppet.export.framing import (
    MAX_ROWS,
    check_frames,
    frame_count,
    frame_times,
    poses,
)
from penpuppet.fileio import (
    write_atomic,
)
from penpuppet.show.model import Show


def _fixed(v: float) -> str:
    return f"{round(v, 6) + 0.0:.6f}"  # + 0.0: no "-0.000000"


def _single(v: float) -> str:
    """A value that went through the show format's float32 (a take's samples: the root's
    x and y): the digits float32 holds, not its binary noise (278.6, not 278.600006)."""
    text = np.format_float_positional(np.float32(v), unique=True, trim="-")
    return "0" if text in ("-0", "0") else text


def export_csv(show: Show, path: str | os.PathLike[str], fps: float = 50.0) -> int:
    """``t``, one column per joint angle in degrees (named after the joint; the root's is the
    world orientation) with six decimals, then ``root_x``, ``root_y`` in rig units with the
    digits their float32 samples hold. Returns the number of rows. ``-`` as the path writes to
    standard output."""
    check_frames(show, fps, frame_count(show, fps), MAX_ROWS)
    times = frame_times(show, fps)
    names = show.rig.joint_names
    lines = [",".join(("t", *names, "root_x", "root_y"))]
    for t, pose in zip(times, poses(show, times), strict=True):
        angles = np.degrees(pose.angles)
        cells = [
            _fixed(float(t)),
            *(_fixed(float(a)) for a in angles),
            _single(pose.x),
            _single(pose.y),
        ]
        lines.append(",".join(cells))
    text = "\n".join(lines) + "\n"
    if os.fspath(path) == "-":
        sys.stdout.write(text)
        sys.stdout.flush()
    else:
        write_atomic(path, text, writer="a csv export")
    return len(times)
