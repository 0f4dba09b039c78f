"""The commands on penpuppet's own firmware: ``sim link`` (it, behind a pty) and ``flash``.

Handlers import what they use when they run, so that ``--help`` stays fast.
"""

from __future__ import annotations

# imports inside functions: each waits for the command that needs it, so --help stays fast
import argparse
import contextlib
import os
import sys
from pathlib import Path
from typing import TYPE_CHECKING

from penpuppet.cli.args import UsageError

if TYPE_CHECKING:
    from penpuppet.standalone.image import ShowImage


def setup_sim_link(p: argparse.ArgumentParser) -> None:
    p.description = (
        "Runs penpuppet's own firmware behind a pseudo-terminal: the AVR build on a simulated "
        "ATmega328P (simavr), or the same code built for this machine. It prints pty: PATH; "
        "drive it with --output link:PATH. Ctrl-C stops."
    )
    p.epilog = "example: penpuppet sim link --pulses pulses.jsonl"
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
    add_show_image(p, "play on its own from power-up, as one flashed with it does")
    p.add_argument(
        "--trigger",
        action="append",
        default=[],
        type=trigger,
        metavar="PIN@MS",
        help="pull trigger pin PIN (2..19; 14..19 are A0..A5) low for 100 ms at MS "
        "milliseconds, as a button would (repeatable)",
    )
    p.add_argument(
        "--eeprom",
        metavar="FILE",
        help="keep the chip's 1 KB EEPROM (an uploaded image: penpuppet upload) in FILE, from "
        "run to run as a chip keeps it across resets",
    )
    p.set_defaults(func=cmd_sim_link)


def trigger(text: str) -> tuple[int, int]:
    pin, at, ms = text.partition("@")
    try:
        pair = (int(pin), int(ms))
    except ValueError:
        pair = (0, -1)
    if not at or not 2 <= pair[0] <= 19 or pair[1] < 0:
        raise argparse.ArgumentTypeError(f"expected PIN@MS, a pin 2..19 and milliseconds: {text!r}")
    return pair


def add_show_image(p: argparse.ArgumentParser, what: str) -> None:
    """``--show`` (a show image file, or a show made into one) and the options that make it."""
    from penpuppet.cli.args import SHOW_HELP

    p.add_argument(
        "--show",
        dest="show_image",
        metavar="SHOW",
        help=f"{SHOW_HELP}, made into a show image; or a show image file (penpuppet image): "
        f"to {what}",
    )
    add_image_options(p, "with --show SHOW: ")


def add_image_options(p: argparse.ArgumentParser, prefix: str = "") -> None:
    """``--loop``, ``--tolerance`` and ``--puppet``: how a show is made into an image."""
    from penpuppet.cli.args import add_puppet, positive

    p.add_argument("--loop", action="store_true", help=f"{prefix}the show loops")
    p.add_argument(
        "--tolerance",
        type=positive,
        metavar="DEG",
        help=f"{prefix}the largest error a tick may have, in degrees (rig units for the "
        "root's travel; default 0.5)",
    )
    add_puppet(p, f"{prefix}for the channels' ranges and speeds (default: the show's link puppet)")


def read_image(path: str) -> tuple[bytes, ShowImage] | None:
    """The show image file ``path``: its bytes, and what they hold; None if it is not one."""
    from penpuppet.fileio import read_bytes
    from penpuppet.standalone.image import MAGIC, MAX_LENGTH, ImageError, decode

    if not os.path.isfile(path):
        return None
    with open(path, "rb") as f:
        if f.read(len(MAGIC)) != MAGIC and not path.endswith(".ppsi"):
            return None  # a show (a .ppsi file is read as an image, whatever it holds)
    data = read_bytes(path, limit=MAX_LENGTH)
    try:
        return data, decode(data)
    except ImageError as e:
        raise UsageError(f"{path}: {e}") from None


def show_image(args: argparse.Namespace, source: str) -> tuple[bytes, list[str]]:
    """The image of ``source``: an image file as it is, or a show made into one (with the
    lines that say how)."""
    read = read_image(source)
    if read is not None:
        made = [
            o
            for o, v in (
                ("--loop", args.loop),
                ("--tolerance", args.tolerance),
                ("--puppet", args.puppet),
            )
            if v
        ]
        if made:
            raise UsageError(
                f"{source} is a show image already: {', '.join(made)} "
                + ("makes" if len(made) == 1 else "make")
                + " a show into one"
            )
        return read[0], []
    from penpuppet.cli.args import puppet_arg, show_arg
    from penpuppet.puppet.files import puppet_for
    from penpuppet.standalone.build import DEFAULT_TOLERANCE, build_image
    from penpuppet.standalone.image import ImageError

    show = show_arg(source)
    puppet = puppet_arg(args, show.rig) or puppet_for(show.rig, "link", show.puppet)
    if puppet.backend != "link":
        raise UsageError(
            f"--puppet {args.puppet} is for {puppet.backend}: an image needs a link puppet"
        )
    try:
        report = build_image(show, puppet, args.tolerance or DEFAULT_TOLERANCE, loop=args.loop)
    except ImageError as e:
        raise UsageError(f"{source}: {e}") from None
    return report.data, report.lines()


def firmware_folder() -> Path:
    from penpuppet.puppet.link import firmware

    if not firmware.available():
        raise UsageError(
            "the firmware sources are not next to this penpuppet (they come with "
            "its repository: firmware/)"
        )
    return firmware.FOLDER


def cmd_sim_link(args: argparse.Namespace) -> int:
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
    if not args.show_image:
        argv = firmware.argv(
            args.engine,
            args.pulses,
            hang_at_ms=args.hang_at,
            triggers=args.trigger,
            eeprom=args.eeprom,
        )
        _say_what_runs(args)
        sys.stdout.flush()
        os.execv(argv[0], argv)
    return sim_link_with_show(args)


def sim_link_with_show(args: argparse.Namespace) -> int:
    """The firmware with a show image: the simavr engine's ELF built with it in its flash (in
    a folder of its own, removed once the firmware has started), the native engine given the
    file."""
    import shutil
    import subprocess
    import tempfile

    from penpuppet.puppet.link import firmware

    data, lines = show_image(args, args.show_image)
    for line in lines[:1]:
        print(f"penpuppet: {args.show_image}: {line}", file=sys.stderr)
    with tempfile.TemporaryDirectory(prefix="penpuppet-sim-") as folder:
        image = Path(folder) / "show.ppsi"
        image.write_bytes(data)
        elf = None
        if args.engine == "simavr":
            built = firmware.build_avr(Path(folder), image)
            if built.returncode != 0:
                raise UsageError(f"building the firmware failed: {built.stderr.strip()}")
            elf = Path(folder) / "penpuppet.elf"
        argv = firmware.argv(
            args.engine,
            args.pulses,
            hang_at_ms=args.hang_at,
            elf=elf,
            image=image if elf is None else None,
            triggers=args.trigger,
            eeprom=args.eeprom,
        )
        _say_what_runs(args)
        sys.stdout.flush()
        proc = subprocess.Popen(argv, stdout=subprocess.PIPE, text=True, preexec_fn=_die_with_us)
        try:
            assert proc.stdout is not None  # stdout=PIPE
            first = proc.stdout.readline()  # "pty: PATH": the firmware has read its image
            sys.stdout.write(first)
            sys.stdout.flush()
            shutil.rmtree(folder, ignore_errors=True)  # nothing left behind, even by a kill -9
            for line in proc.stdout:
                sys.stdout.write(line)
                sys.stdout.flush()
            return proc.wait()
        except KeyboardInterrupt:
            proc.terminate()
            proc.wait(timeout=10)
            return 0


def _die_with_us() -> None:
    """In the child, before it runs: a SIGTERM when its parent dies (Linux), so that a killed
    ``sim link --show`` takes its firmware with it."""
    import ctypes
    import signal

    with contextlib.suppress(OSError, AttributeError):
        ctypes.CDLL(None, use_errno=True).prctl(1, signal.SIGTERM)  # PR_SET_PDEATHSIG


def _say_what_runs(args: argparse.Namespace) -> None:
    """One line on stderr, as ``sim feetech`` says what it emulates."""
    from penpuppet.puppet.link import firmware

    said = firmware.describe(args.engine, args.pulses, args.hang_at, args.show_image)
    print(f"{said}; Ctrl-C stops", file=sys.stderr, flush=True)


def setup_flash(p: argparse.ArgumentParser) -> None:
    from penpuppet.puppet.link.firmware import BOARDS  # (it loads puppet/, and numpy with it)

    p.description = (
        "Builds the firmware for the ATmega328P (gcc-avr, avr-libc) and writes it to an "
        "Arduino Uno or Nano through its bootloader with avrdude, over the board's USB serial "
        "port. `penpuppet doctor` says whether the tools are there."
    )
    p.epilog = "example: penpuppet flash --port /dev/ttyACM0 --board uno"
    p.add_argument("--port", required=True, help="the board's serial port, e.g. /dev/ttyACM0")
    p.add_argument(
        "--board",
        choices=tuple(BOARDS),
        default="uno",
        help="uno; nano (the current Optiboot bootloader); nano-old (older Nanos and clones) "
        "(default: uno)",
    )
    p.add_argument("--dry-run", action="store_true", help="print the avrdude command only")
    add_show_image(p, "play on its own, from power-up and its trigger pins")
    p.set_defaults(func=cmd_flash)


def cmd_flash(args: argparse.Namespace) -> int:
    import shutil

    from penpuppet.fileio import write_atomic
    from penpuppet.puppet.link import firmware
    from penpuppet.standalone.image import validate

    firmware_folder()
    build, show, lines = firmware.FOLDER / "build", None, list[str]()
    if args.show_image:  # a build of its own, beside the plain one (the hex stays for avrdude)
        data, lines = show_image(args, args.show_image)
        for line in lines[:1]:
            print(f"penpuppet: {args.show_image}: {line}", file=sys.stderr)
        build = firmware.FOLDER / "build" / "with-show"
        build.mkdir(parents=True, exist_ok=True)
        show = build / "show.ppsi"
        write_atomic(show, data, validate, writer="a show image")
    room = firmware.FLASH_BYTES[args.board]
    if show is not None:  # the firmware alone, and the image beside it: refused before a build
        plain = firmware.build_avr()
        if plain.returncode == 0:
            alone = firmware.flash_size(firmware.FOLDER / "build" / "penpuppet.elf")
            too_big(args, alone + len(data), room, made=bool(lines))
    built = firmware.build_avr(build if show else None, show)
    if built.returncode != 0:
        raise UsageError(
            "building the firmware failed (it needs gcc-avr and avr-libc): "
            f"{built.stderr.strip() or built.stdout}"
        )
    elf, hex_file = build / "penpuppet.elf", build / "penpuppet.hex"
    used = firmware.flash_size(elf)
    too_big(args, used, room, made=bool(show is not None and lines))
    print(f"penpuppet: {used} of {room} bytes of flash ({room - used} free)", file=sys.stderr)
    if args.dry_run:
        print(" ".join(firmware.avrdude_argv(args.port, args.board, hex_file)))
        return 0
    if shutil.which("avrdude") is None:
        raise UsageError("flashing needs avrdude (Debian package avrdude)")
    if not firmware.flash(args.port, args.board, hex_file):
        raise UsageError(
            f"avrdude failed on {args.port}: check the port and the board "
            f"(--board {args.board}; an older Nano wants --board nano-old)"
        )
    print(f"flashed {hex_file.name} to the {args.board} on {args.port}")
    return 0


def too_big(args: argparse.Namespace, used: int, room: int, made: bool) -> None:
    """Refuses ``used`` bytes of flash where there are ``room`` (``made``: the image was made
    here from a show, which --tolerance and a puppet file could make smaller)."""
    if used > room:
        advice = (
            "a shorter show, a larger --tolerance, or fewer channels in a puppet file"
            if made
            else "a shorter or coarser image"
        )
        raise UsageError(
            f"the firmware with {args.show_image} takes {used} bytes of flash: the {args.board} "
            f"has {room}, {used - room} bytes too few ({advice})"
        )


def setup_image(p: argparse.ArgumentParser) -> None:
    from penpuppet.cli.args import SHOW_HELP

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
    add_image_options(p)
    p.set_defaults(func=cmd_image)


def cmd_image(args: argparse.Namespace) -> int:
    from penpuppet.fileio import write_atomic
    from penpuppet.standalone.image import describe, validate

    read = read_image(args.source)
    if read is not None:
        if args.output:
            raise UsageError(f"{args.source} is an image already: -o writes images of shows")
        print(f"{args.source}: {len(read[0])} bytes, " + "\n".join(describe(read[1])))
        return 0
    if args.output:
        from penpuppet.fileio import check_writable

        check_writable(args.output)
    data, lines = show_image(args, args.source)
    print("\n".join(lines))
    if args.output:
        write_atomic(args.output, data, validate, writer="a show image")
        print(f"wrote {args.output}")
    return 0


def setup_upload(p: argparse.ArgumentParser) -> None:
    from penpuppet.cli.args import SHOW_HELP, add_output

    p.description = (
        "Uploads a show image into the firmware's EEPROM over the link (firmware 0.3 on): a "
        "short show, such as an idle loop, that the controller keeps across resets and plays "
        "on its own from power-up, with no rebuild and no avrdude. The EEPROM holds 1 KB; a "
        "longer show goes into flash with penpuppet flash --show. --clear erases it."
    )
    p.epilog = "example: penpuppet upload idle.json --output link:/dev/ttyACM0 --loop"
    p.add_argument("source", metavar="SHOW", nargs="?", help=f"{SHOW_HELP}; or a show image")
    add_output(p, ("link",), required=True)
    p.add_argument("--clear", action="store_true", help="erase the EEPROM's image instead")
    add_image_options(p)
    p.set_defaults(func=cmd_upload)


def cmd_upload(args: argparse.Namespace) -> int:
    from penpuppet.puppet.link import parse_spec
    from penpuppet.puppet.link import protocol as lp
    from penpuppet.puppet.link.driver import LinkBus

    if args.clear == bool(args.source):
        raise UsageError("give a show to upload, or --clear (not both)")
    if not args.output.startswith("link:"):
        raise UsageError(f"--output {args.output}: an image goes to the firmware: link:PORT")
    data, lines = b"", list[str]()
    if args.source:
        data, lines = show_image(args, args.source)
        if len(data) > lp.EEPROM_BYTES:
            raise UsageError(
                f"{args.source}: the image is {len(data)} bytes; the EEPROM holds "
                f"{lp.EEPROM_BYTES} (a larger --tolerance, a shorter show, or flash --show)"
            )
    port, baud = parse_spec(args.output)
    bus = LinkBus(port, baud)
    bus.open()
    from penpuppet.puppet.link.driver import Refused

    try:
        bus.handshake()
        status = bus.clear_image() if args.clear else bus.upload_image(data)
    except Refused as e:
        if e.code != lp.ERR_UNKNOWN:
            raise
        raise UsageError(
            f"{port}: this firmware takes no uploaded image (built without an EEPROM store: "
            "the native build without --eeprom, or one older than 0.3)"
        ) from None
    finally:
        bus.close()
    for line in lines[:1]:
        print(line)
    said = lp.SHOW_STATUS.get(status.show or 0, "?")
    if args.clear:
        print(f"cleared: the firmware has {said} (its flash's, if any)")
    else:
        print(f"uploaded {len(data)} bytes: the firmware has {said}, cue {status.cue}")
    return 0
