"""Recorded pen traces: JSON lines of samples, the headless pen source the tests use.

Each line is an object ``{"t": seconds, "x": 0..1, "y": 0..1, "pressure": 0..1, "buttons": int,
"tilt_x": degrees, "tilt_y": degrees}`` in panel coordinates (``pressure``, ``buttons`` and the
tilts may be left out: 1, 0 and 0). Times must increase; their origin is arbitrary (a take starts
at the first sample). Blank lines are skipped.
"""

from __future__ import annotations

import math
import os
from dataclasses import dataclass

from penpuppet.fileio import FileProblem, is_number, parse_json, read_bytes, shown_path, shown_value


@dataclass(frozen=True)
class PanelSample:
    t: float
    x: float
    y: float
    pressure: float = 1.0
    buttons: int = 0
    tilt_x: float = 0.0
    tilt_y: float = 0.0


TIME_LIMIT = 1e12  # seconds: any origin, a Unix time included
SPAN_LIMIT = 1e7  # seconds from the first sample to the last (a take's own limit)
PANEL_LIMIT = 1e6  # panel coordinates: 0..1 on the panel, anything else is far off it


def read_trace(path: str | os.PathLike[str]) -> list[PanelSample]:
    """Every sample of a trace file; raises FileProblem naming the line of the first bad one."""
    raw = read_bytes(path)
    shown = shown_path(path)
    samples: list[PanelSample] = []
    for n, line in enumerate(raw.split(b"\n"), start=1):
        if not line.strip():
            continue
        where = f"line {n}"
        try:
            text = line.decode("utf-8")
        except UnicodeDecodeError:
            raise FileProblem(shown, where, "not UTF-8 text") from None
        try:
            obj = parse_json(text, shown, where)
        except FileProblem as e:
            raise FileProblem(shown, where, f"not a JSON object ({e.message})") from None
        if not isinstance(obj, dict):
            raise FileProblem(shown, where, "expected an object of t, x, y, pressure, buttons")
        values = {}
        for key, default, limit in (
            ("t", None, TIME_LIMIT),
            ("x", None, PANEL_LIMIT),
            ("y", None, PANEL_LIMIT),
            ("pressure", 1.0, 1.0),
            ("tilt_x", 0.0, 90.0),
            ("tilt_y", 0.0, 90.0),
        ):
            v = obj.get(key, default)
            if not is_number(v, math.inf):
                raise FileProblem(
                    shown, f"{where}: {key}", f"expected a finite number, got {shown_value(v)}"
                )
            if not (0.0 if key == "pressure" else -limit) <= v <= limit:
                lo = 0 if key == "pressure" else -limit
                raise FileProblem(
                    shown, f"{where}: {key}", f"expected {lo:g}..{limit:g}, got {shown_value(v)}"
                )
            values[key] = float(v)
        buttons = obj.get("buttons", 0)
        if isinstance(buttons, bool) or not isinstance(buttons, int) or not 0 <= buttons < 256:
            raise FileProblem(
                shown, f"{where}: buttons", f"expected 0..255, got {shown_value(buttons)}"
            )
        if samples and values["t"] <= samples[-1].t:
            raise FileProblem(shown, f"{where}: t", "times must increase from line to line")
        if samples and values["t"] - samples[0].t > SPAN_LIMIT:
            raise FileProblem(
                shown, f"{where}: t", f"more than {SPAN_LIMIT:g} s after the first sample"
            )
        samples.append(
            PanelSample(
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
        raise FileProblem(shown, None, "the trace holds no samples")
    return samples
