"""Our firmware running on this machine, behind a pty: in simavr (the real ELF), as a Linux
process, or that process under ASan and UBSan. For `penpuppet sim link`, the bench and tests."""

from __future__ import annotations

import subprocess
from collections.abc import Iterator, Sequence
from contextlib import contextmanager
from pathlib import Path
from typing import IO

FOLDER = Path(__file__).resolve().parents[4] / "firmware"
CHANNELS = 12  # the firmware's (CTRL_CHANNELS, firmware/src/core/controller.h)

# engine -> (make target, command line before the options)
ENGINES = {
    "simavr": ("simavr", ["build/simavr-link", "build/penpuppet.elf"]),
    "native": ("host", ["build/penpuppet-fw-host"]),
    "asan": ("host-asan", ["build/penpuppet-fw-host-asan"]),
}


def available() -> bool:
    """The firmware sources come with the repository, not with an installed wheel."""
    return (FOLDER / "Makefile").exists()


def build(engine: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        ["make", "-s", "-C", str(FOLDER), ENGINES[engine][0]],
        capture_output=True,
        text=True,
        check=False,
    )


BOARDS = {  # avrdude's programmer and baud for each bootloader
    "uno": ("arduino", 115200),
    "nano": ("arduino", 115200),  # the Optiboot bootloader of current Nanos
    "nano-old": ("arduino", 57600),  # the ATmegaBOOT of older Nanos and clones
}
HEX = FOLDER / "build" / "penpuppet.hex"  # what ``build_avr`` makes and ``flash`` writes


# the flash a sketch may fill: 32 KB less the bootloader (Optiboot 512 B, ATmegaBOOT 2 KB)
FLASH_BYTES = {"uno": 32_256, "nano": 32_256, "nano-old": 30_720}


def build_avr(
    build: Path | None = None, show: Path | None = None
) -> subprocess.CompletedProcess[str]:
    """The firmware for the ATmega328P (``make avr``: needs gcc-avr and avr-libc), in
    ``firmware/build`` or in ``build``, with the show image file ``show`` in its flash."""
    cmd = ["make", "-s", "-C", str(FOLDER), "avr"]
    if build is not None:
        cmd.append(f"BUILD={build}")
    if show is not None:
        cmd.append(f"SHOW={show}")
    return subprocess.run(cmd, capture_output=True, text=True, check=False)


def flash_size(elf: Path) -> int:
    """The bytes an ELF puts in flash (text and data), as avr-size counts them."""
    out = subprocess.run(
        ["avr-size", "-A", str(elf)], capture_output=True, text=True, check=True
    ).stdout
    sizes = dict(line.split()[:2] for line in out.splitlines() if line.startswith("."))
    return int(sizes.get(".text", 0)) + int(sizes.get(".data", 0))


def avrdude_argv(port: str, board: str, hex_file: Path = HEX) -> list[str]:
    """The avrdude command that writes ``hex_file`` to a board of ``BOARDS`` on ``port``."""
    programmer, baud = BOARDS[board]
    return [
        "avrdude",
        "-p",
        "atmega328p",
        "-c",
        programmer,
        "-P",
        port,
        "-b",
        str(baud),
        "-D",
        "-U",
        f"flash:w:{hex_file}:i",
    ]


def flash(port: str, board: str, hex_file: Path = HEX) -> bool:
    """Runs avrdude (it talks to the terminal itself); whether it flashed the board."""
    return subprocess.run(avrdude_argv(port, board, hex_file), check=False).returncode == 0


def argv(
    engine: str,
    pulses: str | None = None,
    baud: int | None = None,
    profile: str | None = None,
    hang_at_ms: int | None = None,
    elf: Path | None = None,
    image: Path | None = None,
    triggers: Sequence[tuple[int, int]] = (),
    eeprom: str | None = None,
) -> list[str]:
    """The command line. simavr only: ``baud`` paces its wire model, ``profile`` writes the
    cycles each received byte costs, ``hang_at_ms`` hangs the program (for the watchdog),
    ``elf`` runs another build (one with a show image in its flash). native only: ``image``,
    a show image file to play. Both: ``triggers``, (pin, ms) pulled low for 100 ms at ms, and
    ``eeprom``, the file that keeps the chip's EEPROM from run to run."""
    cmd = [str(FOLDER / part) for part in ENGINES[engine][1]]
    if elf is not None:
        cmd[1] = str(elf)
    if image is not None:
        cmd += ["--image", str(image)]
    for pin, ms in triggers:
        cmd += ["--trigger", f"{pin}@{ms}"]
    if eeprom is not None:
        cmd += ["--eeprom", eeprom]
    if pulses:
        cmd += ["--pulses", pulses]
    if baud is not None:
        cmd += ["--baud", str(baud)]
    if profile:
        cmd += ["--profile", profile]
    if hang_at_ms is not None:
        cmd += ["--hang-at", str(hang_at_ms)]
    return cmd


def describe(
    engine: str, pulses: str | None = None, hang_at_ms: int | None = None, show: str | None = None
) -> str:
    """What ``argv`` runs, in a line for the user (as ``sim feetech`` says what it emulates)."""
    program = Path(argv(engine)[-1]).relative_to(FOLDER.parent)
    where = {
        "simavr": f"on a simulated ATmega328P at 16 MHz (simavr, {program})",
        "native": f"built for this machine ({program})",
        "asan": f"built for this machine with ASan and UBSan ({program})",
    }[engine]
    pins = ", on pins D2 to D13" if engine == "simavr" else ""
    line = f"running the penpuppet firmware {where}: {CHANNELS} channels{pins}"
    if show:
        line += f"; it plays {show} from its flash"
    if pulses:
        line += f"; every pulse to {pulses}"
    if hang_at_ms is not None:
        line += f"; its main loop hangs at {hang_at_ms} ms"
    return line


@contextmanager
def running(
    engine: str,
    pulses: str | None = None,
    baud: int | None = None,
    stderr: int | IO[str] = subprocess.DEVNULL,  # where its stderr goes (subprocess.PIPE: kept)
    profile: str | None = None,
    hang_at_ms: int | None = None,
) -> Iterator[tuple[str, subprocess.Popen[str]]]:
    """Builds and starts the firmware; yields its pty path and process, and stops it after."""
    built = build(engine)
    if built.returncode != 0:
        raise RuntimeError(f"building the firmware ({engine}) failed: {built.stderr.strip()}")
    proc = subprocess.Popen(
        argv(engine, pulses, baud, profile, hang_at_ms),
        stdout=subprocess.PIPE,
        stderr=stderr,
        text=True,
    )
    assert proc.stdout is not None  # stdout=PIPE
    try:
        line = proc.stdout.readline().strip()
        if not line.startswith("pty: "):
            raise RuntimeError(f"the firmware ({engine}) did not start: {line!r}")
        yield line.split(" ", 1)[1], proc
    finally:
        if proc.poll() is None:
            proc.terminate()
        proc.wait(timeout=10)
