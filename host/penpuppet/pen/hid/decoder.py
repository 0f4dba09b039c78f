"""One tablet's reports -> pen samples: its descriptor, plus the quirks table.

``Decoder.decode`` never raises on what a device or a file sends: a truncated report, an unknown
Report ID or garbage gives None and is counted (``problems``), so a reader keeps going.
"""

from __future__ import annotations

from collections import Counter

from penpuppet.pen.hid.descriptor import DescriptorError, parse
from penpuppet.pen.hid.pen import PenLayout, ReportError, TabletSample, pen_layouts
from penpuppet.pen.hid.quirks import Quirks, quirks_for


class NoPen(ValueError):
    """A descriptor with no pen this version can read; the message says why."""


class Decoder:
    def __init__(
        self,
        descriptor: bytes | bytearray | list[int],
        vid: int = 0,
        pid: int = 0,
        vendor_mode: bool = False,
    ) -> None:
        try:
            self.descriptor = parse(descriptor)
        except DescriptorError as e:
            raise NoPen(f"the report descriptor cannot be read: {e}") from None
        self.quirks: Quirks = quirks_for(vid, pid)
        self.layouts: dict[int, PenLayout] = pen_layouts(
            self.descriptor, self.quirks.eraser_is_barrel2
        )
        self.vendor = self.quirks.vendor_modes if (vendor_mode or not self.layouts) else {}
        self.problems: Counter[str] = Counter()
        if not self.layouts and not self.vendor:
            declared = ", ".join(f"0x{i:02x}" for i in self.descriptor.input_ids) or "none"
            why = f"{vid:04x}:{pid:04x} declares no pen (input reports: {declared})"
            if vid == 0x256C:
                why += (
                    "; this Huion/Gaomon interface looks like its vendor mode, which this "
                    "version knows only for the models in its quirks table"
                )
            raise NoPen(why)

    def decode(self, report: bytes | bytearray | list[int], t: float = 0.0) -> TabletSample | None:
        data = bytes(report)
        if not data:
            self.problems["empty report"] += 1
            return None
        rid = data[0] if self.descriptor.numbered else 0
        vendor = self.vendor.get(rid)
        try:
            if vendor is not None:
                return vendor.decode(data, t)
            layout = self.layouts.get(rid)
            if layout is None:
                self.problems[f"report 0x{rid:02x} is not a pen report"] += 1
                return None
            return layout.decode(data, t)
        except (ReportError, IndexError) as e:
            self.problems[str(e)] += 1
            return None

    @property
    def max_report_length(self) -> int:
        lengths = [lay.length for lay in self.layouts.values()]
        lengths += [v.length for v in self.vendor.values()]
        return max([*lengths, 64])
