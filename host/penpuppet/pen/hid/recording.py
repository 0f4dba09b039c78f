"""hid-recorder files (the hid-tools text format), read and written.

``# comment``, ``D: <index>`` (a device), ``R: <len> <hex...>`` its report descriptor,
``N: <name>``, ``P: <phys>``, ``I: <bus> <vid> <pid>`` (hex), and ``E: <sec>.<usec> <len> <hex...>``
one input report with its time. A file may hold several devices (hid-recorder lists every one's
header first, then a ``D:`` line before each run of one device's events): events belong to the
device the last ``D:`` line named.
"""

from __future__ import annotations

import math
import os
import time
from collections.abc import Callable, Iterable
from dataclasses import dataclass, field
from typing import Any

from penpuppet.fileio import FileProblem, read_bytes, shown_path, write_atomic
from penpuppet.pen.hid.decoder import Decoder, NoPen


@dataclass
class RecordedDevice:
    index: int = 0
    name: str = ""
    phys: str = ""
    bus: int = 0
    vendor_id: int = 0
    product_id: int = 0
    descriptor: bytes = b""
    events: list[tuple[float, bytes]] = field(default_factory=list)


MAX_REPORT = 4096  # bytes in a descriptor or a report (hidapi's own bound on descriptors)
TIME_LIMIT = 1e12  # seconds


def _hex(path: str, where: str, parts: list[str]) -> bytes:
    try:
        length = _whole(parts[0], 10, MAX_REPORT)
        data = bytes.fromhex("".join(parts[1:]))
    except (ValueError, IndexError):
        raise FileProblem(
            path, where, f"expected a length (0 to {MAX_REPORT}) and hex bytes"
        ) from None
    if len(data) != length:
        raise FileProblem(path, where, f"says {length} bytes but holds {len(data)}")
    return data


def _whole(text: str, base: int, top: int) -> int:
    """A whole number from 0 to ``top``; ValueError otherwise (and for hundreds of digits)."""
    if not text or len(text) > 12 or not text.isascii() or not text.isalnum():
        raise ValueError(text)
    v = int(text, base)
    if not 0 <= v <= top:
        raise ValueError(text)
    return v


def read_recording(path: str | os.PathLike[str]) -> list[RecordedDevice]:
    shown = shown_path(path)
    try:
        text = read_bytes(path).decode("utf-8")
    except UnicodeDecodeError:
        raise FileProblem(shown, None, "not a text file") from None
    devices: list[RecordedDevice] = []
    current: RecordedDevice | None = None
    for n, line in enumerate(text.splitlines(), start=1):
        line = line.strip()
        if not line or line.startswith("#"):
            continue
        tag, _, rest = line.partition(":")
        parts = rest.split()
        where = f"line {n}"
        if tag == "D":
            try:
                index = _whole(parts[0], 10, 255) if parts else len(devices)
            except ValueError:
                raise FileProblem(shown, where, "expected D: <device number, 0 to 255>") from None
            if len(parts) > 1:
                raise FileProblem(shown, where, "expected D: <device number, 0 to 255>")
            # hid-recorder gives every device's header first (D: 0, R:, N:, ...; D: 1, ...),
            # then a D: line before the events of whichever device sent them: a number seen
            # before means that device again, not a new one
            known = [d for d in devices if d.index == index]
            if known:
                current = known[0]
            else:
                current = RecordedDevice(index=index)
                devices.append(current)
            continue
        if current is None:
            current = RecordedDevice()
            devices.append(current)
        if tag == "R":
            current.descriptor = _hex(shown, where, parts)
        elif tag == "N":
            current.name = rest.strip()
        elif tag == "P":
            current.phys = rest.strip()
        elif tag == "I":
            try:
                if len(parts) < 3:
                    raise ValueError(rest)
                current.bus, current.vendor_id, current.product_id = (
                    _whole(p, 16, 0xFFFF) for p in parts[:3]
                )
            except ValueError:
                raise FileProblem(
                    shown, where, "expected I: <bus> <vid> <pid> in hex, each 0 to ffff"
                ) from None
        elif tag == "E":
            try:
                t = float(parts[0]) if len(parts[0]) <= 40 else math.nan
            except (ValueError, IndexError):
                raise FileProblem(shown, where, "expected E: <seconds> <len> <hex...>") from None
            if not (math.isfinite(t) and abs(t) <= TIME_LIMIT):
                raise FileProblem(
                    shown, where, f"expected a time in seconds (finite, within {TIME_LIMIT:g})"
                )
            current.events.append((t, _hex(shown, where, parts[1:])))
        else:
            tag = tag if len(tag) <= 20 else tag[:20] + "..."
            raise FileProblem(shown, where, f"unknown line type {tag!r}")
    if not devices or not any(d.descriptor for d in devices):
        raise FileProblem(shown, None, "no report descriptor (R: line) in this recording")
    return devices


def format_recording(device: RecordedDevice) -> str:
    lines = ["# penpuppet pen record: hid-recorder format", f"D: {device.index}"]
    d = device.descriptor
    lines.append(f"R: {len(d)} " + " ".join(f"{b:02x}" for b in d))
    lines.append(f"N: {device.name}")
    lines.append(f"P: {device.phys}")
    lines.append(f"I: {device.bus:x} {device.vendor_id:04x} {device.product_id:04x}")
    for t, data in device.events:
        lines.append(f"E: {t:.6f} {len(data)} " + " ".join(f"{b:02x}" for b in data))
    return "\n".join(lines) + "\n"


def write_recording(device: RecordedDevice, path: str | os.PathLike[str]) -> None:
    write_atomic(path, format_recording(device))


def pen_device(devices: Iterable[RecordedDevice], where: str) -> RecordedDevice:
    """The recorded device that has a pen (the first, if several do)."""
    problems = []
    for d in devices:
        try:
            Decoder(d.descriptor, d.vendor_id, d.product_id)
            return d
        except NoPen as e:
            problems.append(str(e))
    raise NoPen(f"{where}: no recorded device has a pen: " + "; ".join(problems))


def record_tablet(
    tablet: Any, seconds: float | None = None, clock: Callable[[], float] = time.monotonic
) -> RecordedDevice:
    """An open tablet's reports (a ``device.Tablet``), timed from the start, until ``seconds``
    have passed or Ctrl-C (which ends the recording, not the program); it is closed after."""
    info = tablet.info
    events: list[tuple[float, bytes]] = []
    t0 = clock()
    try:
        for _ in tablet.samples(
            lambda: seconds is None or clock() - t0 < seconds,
            raw=lambda t, data: events.append((t - t0, data)),
        ):
            pass
    except KeyboardInterrupt:
        pass
    finally:
        tablet.close()
    return RecordedDevice(
        0,
        info.get("product_string") or "",
        "",
        3,
        info.get("vendor_id", 0),
        info.get("product_id", 0),
        bytes(tablet.decoder.descriptor.data),
        events,
    )
