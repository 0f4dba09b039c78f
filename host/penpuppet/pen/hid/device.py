"""Live tablets through hidapi: find them, open them (quirks applied), read stamped samples, and
reconnect after an unplug.

On Linux the ``hidraw`` module of the hidapi package is used, so the system cursor keeps working
(its libusb ``hid`` module would detach the kernel driver); elsewhere ``hid``.
"""

from __future__ import annotations

import sys
import time
from collections.abc import Callable, Iterator
from typing import Any, Protocol

from penpuppet.fileio.devices import HIDRAW, open_problem
from penpuppet.pen.hid.decoder import Decoder
from penpuppet.pen.hid.pen import TabletSample

DIGITIZER_PAGES = {0x0D, 0xFF0D, 0xFF00, 0xFF0A}  # the standard page and the vendors' pen pages
RECONNECT_S = 0.5


class TabletError(Exception):
    """A tablet that cannot be found or opened; the message says what to do."""


class HidDevice(Protocol):
    """What we use of an open hidapi device (hidapi ships no types; ``sim.SimDevice`` is one)."""

    def open_path(self, path: bytes) -> None: ...
    def get_report_descriptor(self) -> list[int]: ...
    def send_feature_report(self, data: bytes | list[int]) -> int: ...
    def write(self, data: bytes | list[int]) -> int: ...
    def read(self, max_length: int, timeout_ms: int = 0) -> list[int]: ...
    def close(self) -> None: ...


class HidBackend(Protocol):
    """hidapi's module (``hidraw`` or ``hid``), or ``sim.SimHid``: the devices, described by
    hidapi's own dicts (path, vendor_id, product_id, product_string, usage_page...)."""

    def enumerate(self, vendor_id: int = 0, product_id: int = 0) -> list[dict[str, Any]]: ...
    def device(self) -> HidDevice: ...


def hid_module() -> HidBackend:
    try:  # hidapi's module for this system, loaded only when a tablet is opened
        if sys.platform.startswith("linux"):
            import hidraw as module
        else:
            import hid as module  # elsewhere hidapi's own module
    except ImportError:
        raise TabletError(
            "reading tablets needs hidapi 0.14.0.post4 or later "
            "(pip install 'hidapi>=0.14.0.post4')"
        ) from None
    return module


def digitizers(backend: HidBackend) -> list[dict[str, Any]]:
    return [d for d in backend.enumerate() if d.get("usage_page") in DIGITIZER_PAGES]


def _explain(path: bytes | str, error: Exception, known: dict[str, Any] | None) -> str:
    """Why the tablet at ``path`` did not open (hidapi says only "open failed"); ``known``:
    hidapi's description of that path where it lists one (a HID device, maybe not a pen)."""
    p = path.decode() if isinstance(path, bytes) else str(path)
    if known is not None and known.get("usage_page") not in DIGITIZER_PAGES:
        what = known.get("product_string") or "a HID device"
        ids = f"{known.get('vendor_id', 0):04x}:{known.get('product_id', 0):04x}"
        return f"{p} is {what} ({ids}), not a pen tablet (penpuppet devices lists the tablets)"
    if not p.startswith("/"):  # hidapi's own kind of path (a USB bus address): no file to see
        return f"cannot open the tablet {p}: {error}"
    return open_problem(p, HIDRAW, error)


class Tablet:
    def __init__(
        self,
        path: bytes | str | None = None,
        backend: HidBackend | None = None,
        clock: Callable[[], float] = time.monotonic,
        status: Callable[[str], None] = lambda s: None,
    ) -> None:
        self.backend = backend if backend is not None else hid_module()
        self.want = path.encode() if isinstance(path, str) else path
        self.clock, self.status = clock, status
        self.device: HidDevice | None = None
        self.info: dict[str, Any] = {}
        self.decoder: Decoder | None = None
        self.reconnects = 0

    def open(self) -> Tablet:
        listed = self.backend.enumerate()
        found = [d for d in listed if d.get("usage_page") in DIGITIZER_PAGES]
        known: dict[str, Any] | None = None
        if self.want is not None:
            found = [d for d in found if d["path"] == self.want]
            if not found:  # not listed as a pen (a collection of it may be): tried as given
                known = next((d for d in listed if d["path"] == self.want), None)
                found = [{"path": self.want, "vendor_id": 0, "product_id": 0, "product_string": ""}]
        elif self.info:  # reconnecting: the same model
            found = [
                d
                for d in found
                if (d["vendor_id"], d["product_id"])
                == (self.info["vendor_id"], self.info["product_id"])
            ]
        if not found:
            raise TabletError("no pen tablet found (penpuppet devices lists what is connected)")
        info = found[0]
        device = self.backend.device()
        try:
            device.open_path(info["path"])
            descriptor = bytes(device.get_report_descriptor())
        except OSError as e:
            raise TabletError(_explain(info["path"], e, known)) from None
        decoder = Decoder(descriptor, info.get("vendor_id", 0), info.get("product_id", 0))
        for report in decoder.quirks.feature_init:
            device.send_feature_report(report)
        for report in decoder.quirks.output_init:
            device.write(report)
        self.device, self.info, self.decoder = device, info, decoder
        return self

    def close(self) -> None:
        if self.device is not None:
            try:
                self.device.close()
            finally:
                self.device = None

    def samples(
        self,
        running: Callable[[], bool] = lambda: True,
        raw: Callable[[float, bytes], None] | None = None,
    ) -> Iterator[TabletSample]:
        """Samples as they come; an unplugged tablet is waited for and reopened."""
        while running():
            if self.device is None:
                try:
                    self.open()
                    self.reconnects += 1
                    self.status(f"tablet back: {self.info.get('product_string', '')}")
                except TabletError:
                    time.sleep(RECONNECT_S)
                    continue
            assert self.device is not None and self.decoder is not None  # open() set both
            try:
                data = self.device.read(self.decoder.max_report_length, 50)
            except OSError:
                self.status("tablet unplugged: waiting for it to come back")
                self.close()
                continue
            if not data:
                continue
            t = self.clock()
            if raw is not None:
                raw(t, bytes(data))
            sample = self.decoder.decode(data, t)
            if sample is not None:
                yield sample
