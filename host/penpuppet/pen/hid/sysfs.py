"""The hidraw devices Linux lists in sysfs, and which of them are pen tablets.

sysfs gives every user each device's report descriptor and ids without opening the device, so
this says which ``/dev/hidraw*`` are tablets even where their nodes cannot be opened (what
``penpuppet doctor`` needs to say that the udev rules are missing). Everything is read under a
``root`` folder (``/`` on a real system) so that tests can lay out a machine of their own.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

from penpuppet.pen.hid.decoder import Decoder, NoPen

HIDRAW_CLASS = "sys/class/hidraw"


@dataclass(frozen=True)
class HidrawNode:
    node: str  # /dev/hidrawN
    name: str  # the device's own name (HID_NAME), or ""
    vendor_id: int
    product_id: int
    pen: str | None  # None: a pen this version reads; else why not (NoPen's message)

    @property
    def ids(self) -> str:
        return f"{self.vendor_id:04x}:{self.product_id:04x}"


def _uevent(path: Path) -> dict[str, str]:
    try:
        text = path.read_text(errors="replace")
    except OSError:
        return {}
    return dict(line.split("=", 1) for line in text.splitlines() if "=" in line)


def hidraw_nodes(root: Path = Path("/")) -> list[HidrawNode]:
    """Every hidraw device sysfs lists under ``root``, in node order (hidraw2 before hidraw10)."""
    folder = root / HIDRAW_CLASS
    try:
        names = [p.name for p in folder.iterdir() if p.name.startswith("hidraw")]
    except OSError:
        return []
    found = []
    for name in sorted(names, key=lambda n: (len(n), n)):
        device = folder / name / "device"
        event = _uevent(device / "uevent")
        try:  # HID_ID=BUS:VENDOR:PRODUCT, each in hex
            _, vendor, product = (int(v, 16) for v in event.get("HID_ID", "").split(":"))
        except ValueError:
            vendor = product = 0
        try:
            descriptor = (device / "report_descriptor").read_bytes()
        except OSError as e:
            why: str | None = f"its report descriptor cannot be read: {e.strerror}"
        else:
            try:
                Decoder(descriptor, vendor, product)
                why = None
            except NoPen as e:
                why = str(e)
        found.append(HidrawNode(f"/dev/{name}", event.get("HID_NAME", ""), vendor, product, why))
    return found
