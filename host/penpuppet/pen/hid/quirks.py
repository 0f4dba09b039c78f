"""The few tablets that need more than their descriptor: a small table, and what each entry does.

- ``wacom-tablet-mode``, Wacom (056a), every model: sends feature report ``02 02`` ("tablet
  mode") on opening, so the pen sends its full reports on the vendor page 0xFF0D (mapped to the
  standard pages by ``pen.equivalent_usage``).
- ``xppen-eraser-is-button``, XP-Pen (28bd), every model: the firmware reports the pen's second
  button as Eraser; read it as ``barrel2``.
- ``huion-eraser-is-button``, Huion and Gaomon (256c), every model: as for XP-Pen.
- ``huion-vendor-mode``, Huion HS610 (256c:006d): once string descriptor 200 has been read, the
  tablet sends a 12-byte report 0x08 that its descriptor does not describe. It is decoded with
  the layout hid-uclogic and OpenTabletDriver use (a status byte, X and Y in 24 bits, pressure,
  tilt), scaled by the parameters that string gives (for the HS610: 50800 x 31750, pressure 8191).

Other Huion and Gaomon tablets in vendor mode (the New 1060 Plus, say) are refused with a message
naming the mode: add their parameters here once a recording of them has been checked. Newer XP-Pen
firmware wants output report ``02 b0 04`` before it sends pen reports; which product IDs need it
is in OpenTabletDriver's configurations and not yet here (``output_init`` takes it). The reader does
not read Huion's string descriptor 200 itself (hidapi cannot on hidraw), so those tablets stay in
their firmware mode, which the descriptor describes.
"""

from __future__ import annotations

from dataclasses import dataclass, field

from penpuppet.pen.hid.pen import ReportError, TabletSample

WACOM_VID, XPPEN_VID, HUION_VID = 0x056A, 0x28BD, 0x256C


@dataclass(frozen=True)
class VendorMode:
    """A vendor-mode pen report with a fixed layout (uclogic "v2" format)."""

    report_id: int
    length: int
    max_x: int
    max_y: int
    max_pressure: int

    def decode(self, report: bytes | bytearray, t: float) -> TabletSample:
        if len(report) < self.length:
            raise ReportError(
                f"vendor report 0x{report[0]:02x} is {len(report)} bytes, not {self.length}"
            )
        status = report[1]
        x = int.from_bytes(report[2:4], "little") | report[8] << 16
        y = int.from_bytes(report[4:6], "little") | report[9] << 16
        p = int.from_bytes(report[6:8], "little")
        tilt_x = report[10] - 256 if report[10] > 127 else report[10]
        tilt_y = report[11] - 256 if report[11] > 127 else report[11]
        return TabletSample(
            t,
            min(1.0, x / self.max_x),
            min(1.0, y / self.max_y),
            min(1.0, p / self.max_pressure),
            float(tilt_x),
            float(tilt_y),
            bool(status & 0x01),
            bool(status & 0x80),
            bool(status & 0x02),
            bool(status & 0x04),
        )


@dataclass(frozen=True)
class Quirk:
    name: str
    vendor_id: int
    product_ids: frozenset[int] | None = None  # None: every product of the vendor
    eraser_is_barrel2: bool = False
    feature_init: tuple[bytes, ...] = ()
    output_init: tuple[bytes, ...] = ()
    init_strings: tuple[int, ...] = ()
    vendor_mode: VendorMode | None = None

    def covers(self, vid: int, pid: int) -> bool:
        return vid == self.vendor_id and (self.product_ids is None or pid in self.product_ids)


QUIRKS = (
    Quirk("wacom-tablet-mode", WACOM_VID, feature_init=(b"\x02\x02",)),
    Quirk("xppen-eraser-is-button", XPPEN_VID, eraser_is_barrel2=True),
    Quirk("huion-eraser-is-button", HUION_VID, eraser_is_barrel2=True),
    Quirk(
        "huion-vendor-mode",
        HUION_VID,
        frozenset({0x006D}),
        init_strings=(200,),
        vendor_mode=VendorMode(0x08, 12, 50800, 31750, 8191),
    ),
)


@dataclass(frozen=True)
class Quirks:
    """Everything the table says about one device."""

    names: tuple[str, ...] = ()
    eraser_is_barrel2: bool = False
    feature_init: tuple[bytes, ...] = ()
    output_init: tuple[bytes, ...] = ()
    init_strings: tuple[int, ...] = ()
    vendor_modes: dict[int, VendorMode] = field(default_factory=dict)


def quirks_for(vid: int, pid: int) -> Quirks:
    found = [q for q in QUIRKS if q.covers(vid, pid)]
    return Quirks(
        tuple(q.name for q in found),
        any(q.eraser_is_barrel2 for q in found),
        tuple(r for q in found for r in q.feature_init),
        tuple(r for q in found for r in q.output_init),
        tuple(s for q in found for s in q.init_strings),
        {q.vendor_mode.report_id: q.vendor_mode for q in found if q.vendor_mode},
    )
