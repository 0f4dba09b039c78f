"""The commands on penpuppet's own firmware: ``sim link`` (it, behind a pty) and ``flash``.

Handlers import what they use when they run, so that ``--help`` stays fast.
"""

from __future__ import annotations

# imports inside functions: each waits for the command that needs it, so --help stays fast
import argparse
import os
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


def setup_image(p: argparse.ArgumentParser) -> None:
    from penpuppet.cli.args import SHOW_HELP, add_puppet, positive

    p.description = (
        "Makes a show into a show image (firmware/SHOWIMAGE.md) for the controller to play on "
        "its own: the show's link channels, a tick (20 ms) apart, reduced to linear keys within "
        "--tolerance. Prints each channel's keys and error, and the image's size; writes it "
        "with -o. Given an image file instead of a show, checks it and says what it holds."
    )
    p.epilog = "example: penpuppet image walk -o walk.ppsi --tolerance 0.5 --loop"
    p.add_argument(
        "source",
        metavar="SHOW",
        help=f"{SHOW_HELP}; or a show image file, to check it",
    )
    p.add_argument("-o", "--output", metavar="FILE", help="write the image here")
    p.add_argument(
        "--tolerance",
        type=positive,
        default=0.5,
        metavar="DEG",
        help="the largest error a tick may have, in degrees (rig units for the root's travel; "
        "default 0.5)",
    )
    p.add_argument("--loop", action="store_true", help="the show loops (default: it plays once)")
    add_puppet(p, "for the channels' ranges and speeds (default: the show's link puppet)")
    p.set_defaults(func=cmd_image)


def cmd_image(args: argparse.Namespace) -> int:
    from penpuppet.fileio import read_bytes, write_atomic
    from penpuppet.standalone.image import (
        MAGIC,
        MAX_LENGTH,
        ImageError,
        decode,
        describe,
        validate,
    )

    if os.path.isfile(args.source):
        with open(args.source, "rb") as f:
            head = f.read(len(MAGIC))
        if head == MAGIC:
            data = read_bytes(args.source, limit=MAX_LENGTH)
            try:
                image = decode(data)
            except ImageError as e:
                raise UsageError(f"{args.source}: {e}") from None
            if args.output:
                raise UsageError(f"{args.source} is an image already: -o writes images of shows")
            print(f"{args.source}: {len(data)} bytes, " + "\n".join(describe(image)))
            return 0
    from penpuppet.cli.args import puppet_arg, show_arg
    from penpuppet.puppet.files import puppet_for
    from penpuppet.standalone.build import build_image

    if args.output:
        from penpuppet.fileio import check_writable

        check_writable(args.output)
    show = show_arg(args.source)
    puppet = puppet_arg(args, show.rig) or puppet_for(show.rig, "link", show.puppet)
    if puppet.backend != "link":
        raise UsageError(
            f"--puppet {args.puppet} is for {puppet.backend}: an image needs a link puppet"
        )
    try:
        report = build_image(show, puppet, args.tolerance, loop=args.loop)
    except ImageError as e:
        raise UsageError(f"{args.source}: {e}") from None
    print("\n".join(report.lines()))
    if args.output:
        write_atomic(args.output, report.data, validate, writer="a show image")
        print(f"wrote {args.output}")
    return 0
