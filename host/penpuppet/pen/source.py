"""Pen sources for ``live``: a trace file, a hid-recorder file, or a tablet, all ending as panel
samples (``trace.PanelSample``: t, x, y, pressure, buttons) through the show's pen settings.

The show's ``pen`` object (all optional), read into PenSettings: ``filter`` (One Euro
``mincutoff``, ``beta``, ``dcutoff``, or null for none), ``area``, ``keep_aspect`` and ``hover``
(see ``mapping``).
"""

from __future__ import annotations

from collections.abc import Callable, Iterable, Iterator, Mapping
from dataclasses import asdict, dataclass
from typing import Any

from penpuppet.fileio import Checker, is_number
from penpuppet.pen.filter import DEFAULTS, PenFilter
from penpuppet.pen.hid.decoder import Decoder
from penpuppet.pen.hid.device import Tablet
from penpuppet.pen.hid.pen import TabletSample
from penpuppet.pen.hid.recording import pen_device, read_recording
from penpuppet.pen.mapping import PanelMapping
from penpuppet.pen.trace import PanelSample, read_trace

BUTTON_BITS = {"tip": 0, "barrel": 1, "barrel2": 2, "eraser": 3}


FULL_AREA = (0.0, 0.0, 1.0, 1.0)


@dataclass(frozen=True)
class FilterSettings:
    """The One Euro filter's settings (the show's ``pen.filter``): cutoffs in Hz."""

    mincutoff: float = DEFAULTS["mincutoff"]
    beta: float = DEFAULTS["beta"]
    dcutoff: float = DEFAULTS["dcutoff"]


@dataclass(frozen=True)
class PenSettings:
    """A show's ``pen`` object (``host/docs/formats.md``): how a tablet drives the panel.
    ``filter`` is None for no filter; ``area``, ``keep_aspect`` and ``hover`` are the panel
    mapping's (see ``mapping``)."""

    filter: FilterSettings | None = FilterSettings()
    area: tuple[float, float, float, float] = FULL_AREA
    keep_aspect: bool = True
    hover: str = "follow"


def settings_from(check: Checker, data: Any, where: str = "$.pen") -> PenSettings | None:
    """A show's ``pen`` object (None when it has none, or ``data`` is not valid: then every
    problem is in ``check``, at its JSON path)."""
    if data is None:
        return None
    if not isinstance(data, dict):
        check.add(where, "expected an object")
        return None
    before = len(check.problems)
    for key in data:
        if key not in ("filter", "area", "keep_aspect", "hover"):
            check.add(f"{where}.{key}", "unknown key")
    f = data.get("filter", {})
    if f is not None:
        if not isinstance(f, dict):
            check.add(f"{where}.filter", "expected an object or null")
        else:
            for key, value in f.items():
                if key not in DEFAULTS:
                    check.add(f"{where}.filter.{key}", "unknown key")
                elif not is_number(value, 1e6) or value < 0:
                    check.add(f"{where}.filter.{key}", "expected a number, 0 to 1e6")
    try:
        mapping = _mapping(data, 1.0, 1.0)
    except (ValueError, TypeError) as e:
        check.add(where, str(e))
        return None
    if len(check.problems) > before:
        return None
    x0, y0, x1, y1 = (float(v) for v in mapping.area)
    return PenSettings(
        None if f is None else FilterSettings(**{k: float(v) for k, v in f.items()}),
        (x0, y0, x1, y1),
        mapping.keep_aspect,
        mapping.hover,
    )


def settings_to_dict(settings: PenSettings) -> dict[str, Any]:
    """A show's ``pen`` object: the settings that are not at their defaults."""
    out: dict[str, Any] = {}
    if settings.filter is None:
        out["filter"] = None
    elif settings.filter != FilterSettings():
        given = asdict(settings.filter)
        out["filter"] = {k: v for k, v in given.items() if v != DEFAULTS[k]}
    if settings.area != FULL_AREA:
        out["area"] = list(settings.area)
    if not settings.keep_aspect:
        out["keep_aspect"] = False
    if settings.hover != "follow":
        out["hover"] = settings.hover
    return out


def _mapping(s: Mapping[str, Any], tablet_aspect: float, panel_aspect: float) -> PanelMapping:
    area = tuple(s.get("area", FULL_AREA))
    if len(area) != 4:
        raise ValueError("area is [x0, y0, x1, y1]")
    return PanelMapping(
        area,
        bool(s.get("keep_aspect", True)),
        s.get("hover", "follow"),
        tablet_aspect,
        panel_aspect,
    )


def mapping_from(
    settings: PenSettings | None, tablet_aspect: float, panel_aspect: float
) -> PanelMapping:
    s = settings or PenSettings()
    return PanelMapping(s.area, s.keep_aspect, s.hover, tablet_aspect, panel_aspect)


def filter_from(settings: PenSettings | None) -> PenFilter | None:
    s = settings or PenSettings()
    if s.filter is None:
        return None
    return PenFilter(s.filter.mincutoff, s.filter.beta, s.filter.dcutoff)


def to_panel(
    samples: Iterable[TabletSample], mapping: PanelMapping, pen_filter: PenFilter | None
) -> Iterator[PanelSample]:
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
        yield PanelSample(s.t, x, y, min(1.0, max(0.0, p)), buttons, s.tilt_x, s.tilt_y)


def tablet_aspect(decoder: Decoder) -> float:
    """Width over height of the surface, from the physical (else logical) ranges of X and Y."""
    for layout in decoder.layouts.values():
        fx, fy = layout.fields["x"], layout.fields["y"]
        w, h = fx.physical_max - fx.physical_min, fy.physical_max - fy.physical_min
        if w > 0 and h > 0:
            return w / h
    for mode in decoder.vendor.values():
        return mode.max_x / mode.max_y
    return 16 / 10


class UnknownSource(ValueError):
    """A pen source named in none of the ways ``pen_source`` reads."""


def pen_source(
    spec: str,
    settings: PenSettings | None,
    panel_aspect: float,
    fast: bool = False,
    say: Callable[[str], None] = lambda text: None,
) -> tuple[Iterable[PanelSample], bool]:
    """The samples ``live`` performs from, and whether to pace them by their times.

    ``spec``: trace:FILE (JSON lines), hidrec:FILE (a recording) or hid / hid:PATH (a tablet,
    which paces itself); ``settings``: the show's pen settings; ``fast``: do not pace a file.
    Raises UnknownSource, NoPen, or (for a tablet) TabletError."""
    kind, _, where = spec.partition(":")
    if kind == "trace" and where:
        return read_trace(where), not fast
    if kind not in ("hidrec", "hid") or (kind == "hidrec" and not where):
        raise UnknownSource(f"{spec}: expected trace:FILE, hidrec:FILE, hid or hid:PATH")
    if kind == "hidrec":
        device = pen_device(read_recording(where), where)
        decoder = Decoder(device.descriptor, device.vendor_id, device.product_id)
        hid_samples: Iterable[TabletSample] = (
            s for t, data in device.events if (s := decoder.decode(data, t)) is not None
        )
        realtime = not fast
    else:
        tablet = Tablet(where or None, status=say).open()
        assert tablet.decoder is not None  # an open tablet has its decoder
        decoder = tablet.decoder
        say(f"reading {tablet.info.get('product_string') or 'the tablet'}; Ctrl-C stops")
        hid_samples = tablet.samples()
        realtime = False  # a live tablet paces itself
    mapping = mapping_from(settings, tablet_aspect(decoder), panel_aspect)
    return to_panel(hid_samples, mapping, filter_from(settings)), realtime
