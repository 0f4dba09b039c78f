"""The pen in a HID descriptor, and its reports decoded into samples.

Pen fields are found by usage, in whatever collection the firmware put them: a Digitizer or Pen
application, a Mouse application carrying Tip Pressure (XP-Pen Star 06, VEIKK A30: its buttons
then stand for tip, barrel and second barrel, and there is no In Range), or Wacom's vendor page
0xFF0D, mapped as the kernel's ``wacom_equivalent_usage`` does (0xFF0D:00UU is Digitizer UU,
0xFF0D:01UU Generic Desktop UU). No per-device code for devices that follow the standard.

A sample has ``x``, ``y`` in [0, 1] over the logical range, ``pressure`` in [0, 1], ``tilt_x`` and
``tilt_y`` in degrees (0 where absent; converted from the declared unit where it is degrees,
taken as degrees otherwise), the ``tip``, ``in_range``, ``barrel``, ``barrel2``, ``eraser`` and
``invert`` switches, and the host timestamp ``t`` (monotonic seconds) given with the report.
"""

from __future__ import annotations

from dataclasses import dataclass

from penpuppet.pen.hid.descriptor import Field, ReportDescriptor

DIGITIZER, DESKTOP, BUTTON, WACOM = 0x0D, 0x01, 0x09, 0xFF0D

TIP, IN_RANGE, BARREL, BARREL2, ERASER, INVERT = 0x42, 0x32, 0x44, 0x5A, 0x45, 0x3C
PRESSURE, X_TILT, Y_TILT = 0x30, 0x3D, 0x3E
X, Y = 0x30, 0x31

ROLES = {
    (DIGITIZER, TIP): "tip",
    (DIGITIZER, IN_RANGE): "in_range",
    (DIGITIZER, BARREL): "barrel",
    (DIGITIZER, BARREL2): "barrel2",
    (DIGITIZER, ERASER): "eraser",
    (DIGITIZER, INVERT): "invert",
    (DIGITIZER, PRESSURE): "pressure",
    (DIGITIZER, X_TILT): "tilt_x",
    (DIGITIZER, Y_TILT): "tilt_y",
    (DESKTOP, X): "x",
    (DESKTOP, Y): "y",
}
MOUSE_BUTTONS = {1: "tip", 2: "barrel", 3: "barrel2"}
PEN_APPLICATIONS = {(DIGITIZER << 16) | 0x01, (DIGITIZER << 16) | 0x02, (WACOM << 16) | 0x01}
MOUSE_APPLICATION = (DESKTOP << 16) | 0x02
DEGREES_UNIT = 0x14  # English rotation system, degrees


class ReportError(ValueError):
    """A report that cannot be a pen sample (too short, or of another report)."""


@dataclass(frozen=True)
class TabletSample:
    t: float
    x: float
    y: float
    pressure: float
    tilt_x: float = 0.0
    tilt_y: float = 0.0
    tip: bool = False
    in_range: bool = True
    barrel: bool = False
    barrel2: bool = False
    eraser: bool = False
    invert: bool = False

    def as_dict(self) -> dict[str, float | bool]:
        return dict(self.__dict__)


def equivalent_usage(usage: int) -> tuple[int, int]:
    """(page, id), with Wacom's vendor usages mapped to the standard pages."""
    page, ident = usage >> 16, usage & 0xFFFF
    if page == WACOM:
        sub, low = ident >> 8, ident & 0xFF
        if sub == 0x00:
            return DIGITIZER, low
        if sub == 0x01:
            return DESKTOP, low
    return page, ident


@dataclass(frozen=True)
class PenLayout:
    """Where each pen value sits in one input report."""

    report_id: int
    length: int  # bytes, the Report ID included
    fields: dict[str, Field]
    mouse_style: bool
    eraser_is_barrel2: bool = False

    @property
    def _extract(self) -> tuple[tuple[str, int, int, int], ...]:
        """Per field: role, bit offset, mask, and the sign bit (0 for an unsigned field)."""
        cached = self.__dict__.get("_extract_cache")
        if cached is None:
            cached = tuple(
                (role, f.bit, (1 << f.size) - 1, 1 << (f.size - 1) if f.logical_min < 0 else 0)
                for role, f in self.fields.items()
            )
            object.__setattr__(self, "_extract_cache", cached)
        return cached

    def raw(self, report: bytes | bytearray) -> dict[str, int]:
        """The raw value of each field, from a whole report (Report ID byte included): the
        report read as one little-endian number, each field shifted and masked out of it."""
        if len(report) < self.length:
            raise ReportError(
                f"report 0x{self.report_id:02x} is {len(report)} bytes; its "
                f"descriptor declares {self.length}"
            )
        start = 1 if self.report_id else 0
        whole = int.from_bytes(report[start : self.length], "little")
        out = {}
        for role, bit, mask, sign in self._extract:
            v = (whole >> bit) & mask
            out[role] = v - (sign << 1) if sign and v & sign else v
        return out

    def decode(self, report: bytes | bytearray, t: float = 0.0) -> TabletSample:
        raw = self.raw(report)
        f = self.fields

        def norm(role: str) -> float:
            field = f.get(role)
            if field is None:
                return 0.0
            span = field.logical_max - field.logical_min
            return min(1.0, max(0.0, (raw[role] - field.logical_min) / span)) if span else 0.0

        def tilt(role: str) -> float:
            field = f.get(role)
            if field is None:
                return 0.0
            value = float(raw[role])
            if field.unit & 0xFF == DEGREES_UNIT:
                value *= 10.0**field.unit_exp
            return min(90.0, max(-90.0, value))  # a pen leans at most flat on the surface

        def on(role: str) -> bool:
            return bool(raw.get(role, 0))

        eraser, barrel2 = on("eraser"), on("barrel2")
        if self.eraser_is_barrel2:  # XP-Pen and Huion report the 2nd button as Eraser
            barrel2, eraser = barrel2 or eraser, False
        return TabletSample(
            t,
            norm("x"),
            norm("y"),
            norm("pressure"),
            tilt("tilt_x"),
            tilt("tilt_y"),
            on("tip"),
            on("in_range") if "in_range" in f else True,
            on("barrel"),
            barrel2,
            eraser,
            on("invert"),
        )


def pen_layouts(desc: ReportDescriptor, eraser_is_barrel2: bool = False) -> dict[int, PenLayout]:
    """Every input report of the descriptor that carries a pen: X, Y and a tip or pressure."""
    layouts = {}
    for rid in desc.input_ids:
        fields: dict[str, Field] = {}
        mouse_style = False
        for f in desc.inputs(rid):
            if f.is_constant or not f.is_variable or not 0 < f.size <= 32:
                continue  # a pen's values are at most 32 bits: anything wider is not one
            page, ident = equivalent_usage(f.usage)
            in_pen = f.application in PEN_APPLICATIONS
            if f.application == MOUSE_APPLICATION and page == BUTTON and ident in MOUSE_BUTTONS:
                fields.setdefault(MOUSE_BUTTONS[ident], f)
                mouse_style = True
                continue
            role = ROLES.get((page, ident))
            if role and (in_pen or f.application == MOUSE_APPLICATION):
                fields.setdefault(role, f)
        has_position = "x" in fields and "y" in fields
        if not has_position or not ("tip" in fields or "pressure" in fields):
            continue
        if mouse_style and "pressure" not in fields:
            continue  # a real mouse, not a pen dressed as one
        layouts[rid] = PenLayout(
            rid,
            desc.report_bytes("input", rid),
            fields,
            mouse_style and "in_range" not in fields,
            eraser_is_barrel2,
        )
    return layouts
