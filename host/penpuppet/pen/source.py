"""Pen sources for ``live``: a trace file, a hid-recorder file, or a tablet, all ending as panel
samples (``trace.PenSample``: t, x, y, pressure, buttons) through the show's pen settings.

The show's ``pen`` object (all optional): ``filter`` (One Euro ``mincutoff``, ``beta``,
``dcutoff``, or null for none), ``area``, ``keep_aspect`` and ``hover`` (see ``mapping``).
"""

from __future__ import annotations

from collections.abc import Iterable, Iterator, Mapping
from typing import Any

from penpuppet.pen.filter import DEFAULTS, PenFilter
from penpuppet.pen.hid.pen import PenSample as HidSample
from penpuppet.pen.mapping import PanelMapping
from penpuppet.pen.trace import PenSample

BUTTON_BITS = {"tip": 0, "barrel": 1, "barrel2": 2, "eraser": 3}


def check_settings(data: Any, where: str = "$.pen") -> list[tuple[str, str]]:
    """Problems with a show's ``pen`` object: (JSON path, message)."""
    from penpuppet.rig.files import _is_number

    problems: list[tuple[str, str]] = []
    if data is None:
        return problems
    if not isinstance(data, dict):
        return [(where, "expected an object")]
    for key in data:
        if key not in ("filter", "area", "keep_aspect", "hover"):
            problems.append((f"{where}.{key}", "unknown key"))
    f = data.get("filter", {})
    if f is not None:
        if not isinstance(f, dict):
            problems.append((f"{where}.filter", "expected an object or null"))
        else:
            for key, value in f.items():
                if key not in DEFAULTS:
                    problems.append((f"{where}.filter.{key}", "unknown key"))
                elif not _is_number(value, 1e6) or value < 0:
                    problems.append((f"{where}.filter.{key}", "expected a number, 0 to 1e6"))
    try:
        mapping_from(data, 1.0, 1.0)
    except (ValueError, TypeError) as e:
        problems.append((where, str(e)))
    return problems


def mapping_from(
    settings: Mapping[str, Any] | None, tablet_aspect: float, panel_aspect: float
) -> PanelMapping:
    s = settings or {}
    area = tuple(s.get("area", (0.0, 0.0, 1.0, 1.0)))
    if len(area) != 4:
        raise ValueError("area is [x0, y0, x1, y1]")
    return PanelMapping(
        area,
        bool(s.get("keep_aspect", True)),
        s.get("hover", "follow"),
        tablet_aspect,
        panel_aspect,
    )


def filter_from(settings: Mapping[str, Any] | None) -> PenFilter | None:
    s = settings or {}
    if "filter" in s and s["filter"] is None:
        return None
    return PenFilter(**{**DEFAULTS, **(s.get("filter") or {})})


def to_panel(
    samples: Iterable[HidSample], mapping: PanelMapping, pen_filter: PenFilter | None
) -> Iterator[PenSample]:
    """Tablet samples -> panel samples: only those that drive the panel, mapped and filtered."""
    for s in samples:
        if not mapping.drives(s.in_range, s.tip):
            if pen_filter is not None:
                pen_filter.reset()  # a new stroke starts fresh
            continue
        x, y = mapping(s.x, s.y)
        p = s.pressure
        if pen_filter is not None:
            x, y, p = pen_filter(x, y, p, s.t)
        buttons = sum(1 << bit for name, bit in BUTTON_BITS.items() if getattr(s, name))
        yield PenSample(s.t, x, y, min(1.0, max(0.0, p)), buttons, s.tilt_x, s.tilt_y)


def tablet_aspect(decoder) -> float:
    """Width over height of the surface, from the physical (else logical) ranges of X and Y."""
    for layout in decoder.layouts.values():
        fx, fy = layout.fields["x"], layout.fields["y"]
        w, h = fx.physical_max - fx.physical_min, fy.physical_max - fy.physical_min
        if w > 0 and h > 0:
            return w / h
    for mode in decoder.vendor.values():
        return mode.max_x / mode.max_y
    return 16 / 10
