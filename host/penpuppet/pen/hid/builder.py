"""Report descriptors built from the HID specification (Usage Tables 1.4, the Digitizer page):
a standard pen for the simulated tablet, the tests and the benchmark."""

from __future__ import annotations


def _item(prefix: int, value: int, size: int) -> bytes:
    code = {0: 0, 1: 1, 2: 2, 4: 3}[size]
    return bytes([prefix | code]) + value.to_bytes(size, "little", signed=value < 0)


def usage_page(p: int) -> bytes:
    return _item(0x04, p, 2 if p > 0xFF else 1)


def usage(u: int) -> bytes:
    return _item(0x08, u, 2 if u > 0xFF else 1)


def logical(lo: int, hi: int) -> bytes:
    def size(v: int) -> int:
        return 1 if -128 <= v <= 127 else (2 if -32768 <= v <= 32767 else 4)

    return _item(0x14, lo, size(lo)) + _item(0x24, hi, size(hi))


def report(size: int, count: int) -> bytes:
    return _item(0x74, size, 1) + _item(0x94, count, 1)


INPUT_VAR, INPUT_CONST = bytes([0x81, 0x02]), bytes([0x81, 0x03])


def standard_pen(
    report_id: int = 2,
    max_x: int = 32767,
    max_y: int = 20000,
    max_pressure: int = 8191,
    tilt: bool = True,
) -> bytes:
    """A Digitizer/Pen application: Tip, Barrel, Eraser, Invert, In Range (5 bits + 3 padding),
    X and Y (16 bits), Tip Pressure (16 bits), and optionally X and Y Tilt (signed 8 bits, in
    degrees)."""
    d = usage_page(0x0D) + usage(0x02) + bytes([0xA1, 0x01])  # Pen, Application
    d += bytes([0x85, report_id]) + usage(0x20) + bytes([0xA1, 0x00])  # Stylus, Physical
    for u in (0x42, 0x44, 0x45, 0x3C, 0x32):
        d += usage(u)
    d += logical(0, 1) + report(1, 5) + INPUT_VAR + report(1, 3) + INPUT_CONST
    d += bytes([0xA4])  # Push
    d += usage_page(0x01) + usage(0x30) + logical(0, max_x) + report(16, 1) + INPUT_VAR
    d += usage(0x31) + logical(0, max_y) + INPUT_VAR
    d += bytes([0xB4])  # Pop
    d += usage(0x30) + logical(0, max_pressure) + report(16, 1) + INPUT_VAR
    if tilt:
        d += usage(0x3D) + usage(0x3E) + logical(-127, 127)
        d += _item(0x64, 0x14, 1) + _item(0x54, 0, 1)  # degrees
        d += report(8, 2) + INPUT_VAR
    d += bytes([0xC0, 0xC0])
    return d


def pen_report(
    report_id: int,
    x: int,
    y: int,
    pressure: int = 0,
    tip: bool = False,
    in_range: bool = True,
    barrel: bool = False,
    tilt: tuple[int, int] | None = (0, 0),
) -> bytes:
    """A report for ``standard_pen``."""
    bits = int(tip) | int(barrel) << 1 | int(in_range) << 4
    out = bytes([report_id, bits]) + x.to_bytes(2, "little") + y.to_bytes(2, "little")
    out += pressure.to_bytes(2, "little")
    if tilt is not None:
        out += bytes([tilt[0] & 0xFF, tilt[1] & 0xFF])
    return out
