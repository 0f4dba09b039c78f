"""Recorded pen traces: JSON lines of samples, the headless pen source the tests use.

Each line is an object ``{"t": seconds, "x": 0..1, "y": 0..1, "pressure": 0..1, "buttons": int,
"tilt_x": degrees, "tilt_y": degrees}`` in panel coordinates (``pressure``, ``buttons`` and the
tilts may be left out: 1, 0 and 0). Times must increase; their origin is arbitrary (a take starts
at the first sample). Blank lines are skipped.
"""

from __future__ import annotations

import json
import math
import os
from dataclasses import dataclass

from penpuppet.fileio import FileProblem, read_bytes


@dataclass(frozen=True)
class PenSample:
    t: float
    x: float
    y: float
    pressure: float = 1.0
    buttons: int = 0
    tilt_x: float = 0.0
    tilt_y: float = 0.0


def read_trace(path: str | os.PathLike[str]) -> list[PenSample]:
    """Every sample of a trace file; raises FileProblem naming the line of the first bad one."""
    raw = read_bytes(path)
    samples: list[PenSample] = []
    for n, line in enumerate(raw.split(b"\n"), start=1):
        if not line.strip():
            continue
        where = f"line {n}"
        try:
            obj = json.loads(line)
        except (json.JSONDecodeError, UnicodeDecodeError):
            raise FileProblem(path, where, "not a JSON object") from None
        if not isinstance(obj, dict):
            raise FileProblem(path, where, "expected an object of t, x, y, pressure, buttons")
        values = {}
        for key, default in (
            ("t", None),
            ("x", None),
            ("y", None),
            ("pressure", 1.0),
            ("tilt_x", 0.0),
            ("tilt_y", 0.0),
        ):
            v = obj.get(key, default)
            if isinstance(v, bool) or not isinstance(v, int | float) or not math.isfinite(v):
                raise FileProblem(path, f"{where}: {key}", f"expected a finite number, got {v!r}")
            values[key] = float(v)
        buttons = obj.get("buttons", 0)
        if isinstance(buttons, bool) or not isinstance(buttons, int) or not 0 <= buttons < 256:
            raise FileProblem(path, f"{where}: buttons", f"expected 0..255, got {buttons!r}")
        if not 0.0 <= values["pressure"] <= 1.0:
            raise FileProblem(
                path, f"{where}: pressure", f"expected 0..1, got {values['pressure']}"
            )
        if samples and values["t"] <= samples[-1].t:
            raise FileProblem(path, f"{where}: t", "times must increase from line to line")
        for key in ("tilt_x", "tilt_y"):
            if abs(values[key]) > 90:
                raise FileProblem(path, f"{where}: {key}", f"expected -90..90, got {values[key]}")
        samples.append(
            PenSample(
                values["t"],
                values["x"],
                values["y"],
                values["pressure"],
                buttons,
                values["tilt_x"],
                values["tilt_y"],
            )
        )
    if not samples:
        raise FileProblem(path, None, "the trace holds no samples")
    return samples
