"""The commands on pens: ``devices`` (tablets, and serial ports), ``pen decode`` and
``pen record``.

Handlers import what they use when they run, so that ``--help`` stays fast.
"""

from __future__ import annotations

# imports inside functions: each waits for the command that needs it, so --help stays fast
import argparse
import json
import sys
from typing import Any

from penpuppet.cli.args import UsageError, add_seconds, add_written


def setup_devices(p: argparse.ArgumentParser) -> None:
    p.description = (
        "Lists the pen tablets hidapi sees, with whether this user may open each, and the "
        "serial ports (Feetech adapters, Arduino boards). `penpuppet doctor` says what to fix "
        "when one is missing or cannot be opened."
    )
    p.epilog = "example: penpuppet devices --json"
    p.add_argument("--json", action="store_true", help="one JSON object, for scripts")
    p.set_defaults(func=cmd_devices)


def cmd_devices(args: argparse.Namespace) -> int:
    import os

    from penpuppet.pen.hid.device import TabletError, digitizers, hid_module

    tablets: list[dict[str, Any]] = []
    tablet_error = None
    try:
        found = digitizers(hid_module())
    except TabletError as e:
        tablet_error, found = str(e), []
    for d in found:
        path = d["path"].decode() if isinstance(d["path"], bytes) else str(d["path"])
        usable = not path.startswith("/dev/") or os.access(path, os.R_OK | os.W_OK)
        tablets.append(
            {
                "id": f"{d['vendor_id']:04x}:{d['product_id']:04x}",
                "product": d.get("product_string") or "",
                "path": path,
                "usage": f"{d['usage_page']:04x}:{d['usage']:02x}",
                "access": usable,
            }
        )
    ports: list[dict[str, Any]] = []
    port_error = None
    try:
        from serial.tools import list_ports
    except ImportError:
        port_error = "pyserial is not installed"
    else:
        for p in sorted(list_ports.comports(), key=lambda p: p.device):
            ports.append({"device": p.device, "description": p.description, "hwid": p.hwid})
    if args.json:
        print(
            json.dumps(
                {
                    "tablets": tablets,
                    "tablets_error": tablet_error,
                    "serial_ports": ports,
                    "serial_ports_error": port_error,
                },
                indent=2,
            )
        )
        return 0
    if tablet_error:
        print(f"pen tablets: {tablet_error}")
    elif not tablets:
        print("pen tablets: none found")
    else:
        print(f"pen tablets ({len(tablets)}):")
        _table(
            ["id", "product", "path", "usage", "access"],
            [
                [t["id"], t["product"] or "?", t["path"], t["usage"],
                 "yes" if t["access"] else "no: install hardware/99-penpuppet.rules, replug"]
                for t in tablets
            ],
        )  # fmt: skip
    if port_error:
        print(f"serial ports: {port_error}")
    elif not ports:
        print("serial ports: none found")
    else:
        print(f"serial ports ({len(ports)}):")
        _table(["port", "description", "hardware id"], [list(p.values()) for p in ports])
    return 0


def _table(headings: list[str], rows: list[list[str]]) -> None:
    """Columns under their headings, two spaces apart, indented by two."""
    widths = [max(len(str(c)) for c in col) for col in zip(headings, *rows, strict=False)]
    for row in (headings, *rows):
        print("  " + "  ".join(str(c).ljust(w) for c, w in zip(row, widths, strict=True)).rstrip())


def setup_pen_decode(p: argparse.ArgumentParser) -> None:
    p.description = (
        "Prints the pen samples of a hid-recorder file (hid-tools' format, as `pen record` "
        "writes it) as JSON lines, one a sample. A file of several devices (a tablet is "
        "often several) is read for the one whose descriptor has a pen."
    )
    p.epilog = "example: penpuppet pen decode tablet.hid --device 1"
    p.add_argument("file", help="a hid-recorder file")
    p.add_argument(
        "--device",
        type=int,
        metavar="N",
        help="the recorded device to decode, as the file numbers them (D: N) (default: the pen)",
    )
    p.set_defaults(func=cmd_pen_decode)


def cmd_pen_decode(args: argparse.Namespace) -> int:
    from penpuppet.pen.hid.decoder import Decoder, NoPen
    from penpuppet.pen.hid.recording import pen_device, read_recording

    devices = read_recording(args.file)
    if args.device is not None:
        if not 0 <= args.device < len(devices):
            raise UsageError(f"{args.file}: --device {args.device}: it holds {len(devices)}")
        device = devices[args.device]
    else:
        device = pen_device(devices, args.file)
    try:
        decoder = Decoder(device.descriptor, device.vendor_id, device.product_id)
    except NoPen as e:
        raise UsageError(f"{args.file}: {e}") from None
    count = 0
    for t, data in device.events:
        sample = decoder.decode(data, t)
        if sample is not None:
            print(json.dumps(sample.as_dict()))
            count += 1
    for problem, n in decoder.problems.items():
        print(f"penpuppet: {args.file}: {n} report(s) skipped: {problem}", file=sys.stderr)
    if device.events and not count:
        raise UsageError(f"{args.file}: none of its {len(device.events)} reports is a pen sample")
    return 0


def setup_pen_record(p: argparse.ArgumentParser) -> None:
    p.description = (
        "Records a tablet's reports, with its report descriptor, to a hid-recorder file that "
        "`pen decode` and `live --pen hidrec:FILE` read back. Ctrl-C (or --seconds) stops."
    )
    p.epilog = "example: penpuppet pen record -o tablet.hid --seconds 10"
    add_written(p, "the hid-recorder file to write")
    p.add_argument("--device", metavar="PATH", help="the hidraw path (default: the first tablet)")
    add_seconds(p)
    p.set_defaults(func=cmd_pen_record)


def cmd_pen_record(args: argparse.Namespace) -> int:
    from penpuppet.fileio import check_writable
    from penpuppet.pen.hid.device import Tablet, TabletError
    from penpuppet.pen.hid.recording import record_tablet, write_recording

    check_writable(args.output, probe=True)  # before the performance, not after it
    try:
        tablet = Tablet(args.device).open()
    except TabletError as e:
        raise UsageError(str(e)) from None
    name = tablet.info.get("product_string") or "the tablet"
    print(f"recording {name}; Ctrl-C stops", file=sys.stderr)
    device = record_tablet(tablet, args.seconds)
    write_recording(device, args.output)
    print(f"wrote {args.output} ({len(device.events)} reports)")
    return 0
