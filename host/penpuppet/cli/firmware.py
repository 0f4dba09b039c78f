"""The commands on penpuppet's own firmware: ``sim link`` (it, behind a pty) and ``flash``.

Handlers import what they use when they run, so that ``--help`` stays fast.
"""

from __future__ import annotations

# imports inside functions: each waits for the command that needs it, so --help stays fast
import argparse
import sys
from pathlib import Path

from penpuppet.cli.args import UsageError


def setup_sim_link(p: argparse.ArgumentParser) -> None:
    p.add_argument(
        "--engine",
        choices=("simavr", "native"),
        default="simavr",
        help="simavr: the real ELF on a simulated ATmega328P (default); native: the same "
        "firmware built for this machine",
    )
    p.add_argument("--pulses", metavar="FILE", help="write every pulse as a JSON line")
    p.add_argument(
        "--hang-at",
        type=int,
        metavar="MS",
        help="simavr: hang the firmware's main loop after MS simulated milliseconds, "
        "interrupts still running (the watchdog must stop the pulses and reset it)",
    )
    p.set_defaults(func=cmd_sim_link)


def firmware_folder() -> Path:
    from penpuppet.puppet.link import firmware

    if not firmware.available():
        raise UsageError(
            "the firmware sources are not next to this penpuppet (they come with "
            "its repository: firmware/)"
        )
    return firmware.FOLDER


def cmd_sim_link(args: argparse.Namespace) -> int:
    import os

    from penpuppet.puppet.link import firmware

    firmware_folder()
    built = firmware.build(args.engine)
    if built.returncode != 0:
        hint = (
            " (the simavr engine needs gcc-avr, avr-libc and libsimavr-dev; --engine native "
            "needs only gcc)"
            if args.engine == "simavr"
            else ""
        )
        raise UsageError(
            f"building the firmware failed: {built.stderr.strip() or built.stdout}{hint}"
        )
    if args.hang_at is not None and (args.engine != "simavr" or args.hang_at <= 0):
        raise UsageError(
            "--hang-at needs the simavr engine (it hangs the simulated chip) and a time above 0"
        )
    argv = firmware.argv(args.engine, args.pulses, hang_at_ms=args.hang_at)
    sys.stdout.flush()
    os.execv(argv[0], argv)
    return 0  # not reached


def setup_flash(p: argparse.ArgumentParser) -> None:
    from penpuppet.puppet.link.firmware import BOARDS  # (it loads puppet/, and numpy with it)

    p.add_argument("--port", required=True, help="the board's serial port, e.g. /dev/ttyACM0")
    p.add_argument("--board", choices=tuple(BOARDS), default="uno")
    p.add_argument("--dry-run", action="store_true", help="print the avrdude command only")
    p.set_defaults(func=cmd_flash)


def cmd_flash(args: argparse.Namespace) -> int:
    import shutil

    from penpuppet.puppet.link import firmware

    firmware_folder()
    built = firmware.build_avr()
    if built.returncode != 0:
        raise UsageError(
            "building the firmware failed (it needs gcc-avr and avr-libc): "
            f"{built.stderr.strip() or built.stdout}"
        )
    if args.dry_run:
        print(" ".join(firmware.avrdude_argv(args.port, args.board)))
        return 0
    if shutil.which("avrdude") is None:
        raise UsageError("flashing needs avrdude (Debian package avrdude)")
    if not firmware.flash(args.port, args.board):
        raise UsageError(
            f"avrdude failed on {args.port}: check the port and the board "
            f"(--board {args.board}; an older Nano wants --board nano-old)"
        )
    print(f"flashed {firmware.HEX.name} to the {args.board} on {args.port}")
    return 0
