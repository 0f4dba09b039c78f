"""``penpuppet doctor``: the set-up checked (see ``checks``), what to fix said, in one screen.

The handler imports the checks when it runs, so that ``--help`` stays fast.
"""

from __future__ import annotations

# imports inside functions: each waits for the command that needs it, so --help stays fast
import argparse
import json
import sys
from typing import TYPE_CHECKING, TextIO

if TYPE_CHECKING:
    from penpuppet.cli.checks import Check
    from penpuppet.cli.machine import Machine


def setup_doctor(p: argparse.ArgumentParser) -> None:
    p.description = (
        "Checks what the commands need of this machine: the udev rules, access to the pen "
        "tablets (hidraw), serial ports and their group, the I2C bus, avrdude and the AVR "
        "toolchain (flash), simavr (sim link), ffmpeg (MP4 export), the sacn and artnet "
        "outputs' libraries and a route for sACN multicast, PySide6 and a display (gui). Each "
        "line is ok, warn or fail, with the command that fixes it. Exit 0 when "
        "nothing fails, 1 otherwise. Only reads: it opens no device (opening a serial port "
        "resets an Arduino), installs nothing."
    )
    p.epilog = "example: penpuppet doctor --json"
    p.add_argument(
        "--json",
        action="store_true",
        help="one JSON object (checks: name, status, found, fix, details), for scripts",
    )
    p.set_defaults(func=cmd_doctor)


def cmd_doctor(args: argparse.Namespace) -> int:
    from penpuppet.cli.machine import Machine

    return doctor(Machine.here(), args.json, sys.stdout)


def doctor(machine: Machine, as_json: bool, out: TextIO) -> int:
    """The report on ``machine`` written to ``out``; 1 if a check failed, else 0."""
    from penpuppet.cli.checks import FAIL, WARN, run_checks

    checks = run_checks(machine)
    failed = sum(c.status == FAIL for c in checks)
    warned = sum(c.status == WARN for c in checks)
    if as_json:
        body = {
            "checks": [
                {
                    "name": c.name,
                    "status": c.status,
                    "found": c.found,
                    "fix": c.fix,
                    "details": list(c.details),
                }
                for c in checks
            ],
            "failed": failed,
            "warnings": warned,
        }
        out.write(json.dumps(body, indent=2) + "\n")
    else:
        _print(checks, out)
        out.write(f"{len(checks) - failed - warned} ok, {warned} to look at, {failed} failing\n")
    return 1 if failed else 0


def _print(checks: list[Check], out: TextIO) -> None:
    width = max(len(c.name) for c in checks)
    indent = " " * (6 + width + 2)
    for c in checks:
        out.write(f"{c.status:4}  {c.name:{width}}  {c.found}\n")
        for line in c.details:
            out.write(f"{indent}  {line}\n")
        if c.fix:
            out.write(f"{indent}fix: {c.fix}\n")
