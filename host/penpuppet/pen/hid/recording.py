"""hid-recorder files (the hid-tools text format), read and written.

``# comment``, ``D: <index>`` (a device), ``R: <len> <hex...>`` its report descriptor,
``N: <name>``, ``P: <phys>``, ``I: <bus> <vid> <pid>`` (hex), and ``E: <sec>.<usec> <len> <hex...>``
one input report with its time. A file may hold several devices; events belong to the last ``D:``.
"""

from __future__ import annotations

import os
from dataclasses import dataclass, field

from penpuppet.fileio import FileProblem, read_bytes, write_atomic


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


def _hex(path: str | os.PathLike[str], where: str, parts: list[str]) -> bytes:
    try:
        length, data = int(parts[0]), bytes.fromhex("".join(parts[1:]))
    except (ValueError, IndexError):
        raise FileProblem(path, where, "expected a length and hex bytes") from None
    if len(data) != length:
        raise FileProblem(path, where, f"says {length} bytes but holds {len(data)}")
    return data


def read_recording(path: str | os.PathLike[str]) -> list[RecordedDevice]:
    try:
        text = read_bytes(path).decode("utf-8")
    except UnicodeDecodeError:
        raise FileProblem(path, None, "not a text file") from None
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
            current = RecordedDevice(index=int(parts[0]) if parts else len(devices))
            devices.append(current)
            continue
        if current is None:
            current = RecordedDevice()
            devices.append(current)
        if tag == "R":
            current.descriptor = _hex(path, where, parts)
        elif tag == "N":
            current.name = rest.strip()
        elif tag == "P":
            current.phys = rest.strip()
        elif tag == "I":
            try:
                current.bus, current.vendor_id, current.product_id = (int(p, 16) for p in parts[:3])
            except ValueError:
                raise FileProblem(path, where, "expected I: <bus> <vid> <pid> in hex") from None
        elif tag == "E":
            try:
                t = float(parts[0])
            except (ValueError, IndexError):
                raise FileProblem(path, where, "expected E: <seconds> <len> <hex...>") from None
            current.events.append((t, _hex(path, where, parts[1:])))
        else:
            raise FileProblem(path, where, f"unknown line type {tag!r}")
    if not devices or not any(d.descriptor for d in devices):
        raise FileProblem(path, None, "no report descriptor (R: line) in this recording")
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
