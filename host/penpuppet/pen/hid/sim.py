"""A simulated hidapi: tablets that enumerate, open, give their descriptor, take feature and
output reports, and send input reports at their rate; they can be unplugged and plugged back.
It has the hidapi module's interface (``enumerate()``, ``device()``), so the real reader runs
against it unchanged."""

from __future__ import annotations

import threading
import time
from collections.abc import Iterable
from dataclasses import dataclass, field


@dataclass
class SimTablet:
    path: bytes
    vendor_id: int
    product_id: int
    descriptor: bytes
    reports: list[bytes]
    rate_hz: float = 200.0
    name: str = "Simulated pen tablet"
    usage_page: int = 0x0D
    usage: int = 0x02
    plugged: bool = True
    unplug_after: int | None = None  # unplug after sending this many reports
    sent: int = 0
    features: list[bytes] = field(default_factory=list)
    outputs: list[bytes] = field(default_factory=list)
    opened: int = 0


class SimHid:
    def __init__(self, tablets: Iterable[SimTablet], paced: bool = True) -> None:
        self.tablets = {t.path: t for t in tablets}
        self.paced = paced
        self.lock = threading.Lock()

    def enumerate(self, vendor_id: int = 0, product_id: int = 0) -> list[dict]:
        return [
            {
                "path": t.path,
                "vendor_id": t.vendor_id,
                "product_id": t.product_id,
                "serial_number": "",
                "release_number": 0x100,
                "manufacturer_string": "penpuppet",
                "product_string": t.name,
                "usage_page": t.usage_page,
                "usage": t.usage,
                "interface_number": 0,
                "bus_type": 1,
            }
            for t in self.tablets.values()
            if t.plugged and vendor_id in (0, t.vendor_id) and product_id in (0, t.product_id)
        ]

    def device(self) -> SimDevice:
        return SimDevice(self)

    def replug(self, path: bytes) -> None:
        tablet = self.tablets[path]
        tablet.plugged, tablet.unplug_after = True, None


class SimDevice:
    def __init__(self, hid: SimHid) -> None:
        self.hid = hid
        self.tablet: SimTablet | None = None
        self._next = 0.0

    def open_path(self, path: bytes) -> None:
        tablet = self.hid.tablets.get(path)
        if tablet is None or not tablet.plugged:
            raise OSError("open failed")
        tablet.opened += 1
        self.tablet = tablet
        self._next = time.monotonic()

    def _live(self) -> SimTablet:
        if self.tablet is None:
            raise ValueError("not open")
        if not self.tablet.plugged:
            raise OSError("read error")
        return self.tablet

    def get_report_descriptor(self) -> list[int]:
        return list(self._live().descriptor)

    def send_feature_report(self, data: bytes | list[int]) -> int:
        self._live().features.append(bytes(data))
        return len(data)

    def write(self, data: bytes | list[int]) -> int:
        self._live().outputs.append(bytes(data))
        return len(data)

    def set_nonblocking(self, flag: int) -> None:
        pass

    def read(self, max_length: int, timeout_ms: int = 0) -> list[int]:
        tablet = self._live()
        if tablet.unplug_after is not None and tablet.sent >= tablet.unplug_after:
            tablet.plugged = False
            raise OSError("read error")
        if tablet.sent >= len(tablet.reports):
            if timeout_ms:
                time.sleep(timeout_ms / 1000)
            return []
        if self.hid.paced:
            wait = self._next - time.monotonic()
            if wait > timeout_ms / 1000 and timeout_ms:
                time.sleep(timeout_ms / 1000)
                return []
            if wait > 0:
                time.sleep(wait)
            self._next = max(self._next, time.monotonic() - 1) + 1 / tablet.rate_hz
        report = tablet.reports[tablet.sent]
        tablet.sent += 1
        return list(report[:max_length])

    def close(self) -> None:
        self.tablet = None
