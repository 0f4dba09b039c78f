"""Live tablets through hidapi: find them, open them (quirks applied), read stamped samples, and
reconnect after an unplug.

On Linux the ``hidraw`` module of the hidapi package is used, so the system cursor keeps working
(its libusb ``hid`` module would detach the kernel driver); elsewhere ``hid``.
"""

from __future__ import annotations

import os
import sys
import time
from collections.abc import Callable, Iterator
from typing import Any, Protocol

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


def _explain(path: bytes | str, error: Exception) -> str:
    p = path.decode() if isinstance(path, bytes) else str(path)
    if p.startswith("/dev/") and os.path.exists(p) and not os.access(p, os.R_OK | os.W_OK):
        return (
            f"no permission for {p}: copy hardware/99-penpuppet.rules to /etc/udev/rules.d/, "
            "reload udev (sudo udevadm control --reload-rules && sudo udevadm trigger) and "
            "plug the tablet in again"
        )
    return f"cannot open {p}: {error}"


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
        found = digitizers(self.backend)
        if self.want is not None:
            found = [d for d in found if d["path"] == self.want] or [
                {"path": self.want, "vendor_id": 0, "product_id": 0, "product_string": ""}
            ]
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
            raise TabletError(_explain(info["path"], e)) from None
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
