"""The status lines say the same things the same way for every output (``stage/status.py`` over
each output's ``Figures``): frames, rate, p99 period error, a few channels in degrees, the
device's readings and the faults, in the terminal's width (80 columns where none is known), and
one frame count at the end."""

from __future__ import annotations

import fcntl
import json
import math
import os
import re
import select
import struct
import subprocess
import termios
from collections.abc import Iterator
from pathlib import Path

import pytest

from conftest import CLI
from penpuppet.puppet.figures import Figures, Value, shown_order
from penpuppet.puppet.link import firmware
from penpuppet.rig import load_rig
from penpuppet.stage.status import final_lines, live_line

LIVE = re.compile(
    r"^walk +\d\.\d\d/3\.00 s  (?P<name>sim|pca9685|feetech|link)"
    r"(?: \((?:soft start|waiting)\))? \d+ frames \d+ Hz p99 \d+\.\d ms(?P<rest>.*)$"
)
FINAL = re.compile(
    r"^walk: played to 3\.00 s; (?P<name>\S+) \d+ frames at \d+\.\d Hz, p99 period error "
    r"\d+\.\d\d ms, 12 channels, (?:(?P<readings>hottest \d+ C, lowest \d+\.\d V), )?"
    r"(?P<faults>.+)$"
)
CHANNEL = re.compile(r"^(?:hand|foot)_[lr] [+-]\d+°$")


def on_terminal(argv: list[str], columns: int) -> str:
    """What ``argv`` writes to its stderr, a terminal ``columns`` wide (its size asked of the
    terminal itself: no $COLUMNS)."""
    master, slave = os.openpty()
    fcntl.ioctl(slave, termios.TIOCSWINSZ, struct.pack("HHHH", 24, columns, 0, 0))
    env = {k: v for k, v in os.environ.items() if k not in ("COLUMNS", "LINES")}
    proc = subprocess.Popen(
        argv, stdin=subprocess.DEVNULL, stdout=subprocess.DEVNULL, stderr=slave, env=env
    )
    os.close(slave)
    got = b""
    try:
        while True:
            ready, _, _ = select.select([master], [], [], 60)
            if not ready:
                break
            try:
                data = os.read(master, 4096)
            except OSError:  # EIO: every end of the terminal is closed, the command is done
                break
            if not data:
                break
            got += data
    finally:
        os.close(master)
        proc.wait(timeout=60)
    said = got.decode()
    # a loaded machine may starve a bus past its heartbeat at the very end: said, exit 1
    assert proc.returncode == 0 or (
        proc.returncode == 1 and "the output was lost and did not come back" in said
    ), said
    return said


def lines_of(stderr: str) -> tuple[list[str], list[str]]:
    """(the live lines as each was last drawn, the lines at the end), without the lines the
    output says on its own (``penpuppet: feetech: output lost...``: a loaded machine's)."""
    drawn = [
        part.rstrip().removeprefix("\x1b[K")  # (a line said over the live one clears it)
        for chunk in stderr.split("\n")
        for part in chunk.split("\r")
    ]
    drawn = [line for line in drawn if line and not line.startswith("penpuppet: ")]
    at = next(k for k, line in enumerate(drawn) if line.startswith("walk: played to"))
    return drawn[:at], drawn[at:]


def play_lines(output: str, columns: int = 80) -> tuple[list[str], list[str]]:
    stderr = on_terminal([*CLI, "play", "walk", "--to", "3", "--output", output], columns)
    live, final = lines_of(stderr)
    for line in live + final:
        assert len(line) <= columns - 1, line  # the last column would wrap
    return live, final


def check_lines(live: list[str], final: list[str], name: str) -> str | None:
    """Every output's lines in the one format; returns the readings of its end line (a fault
    that a loaded machine may cause is said in its place, in the same format: then
    ``"(a fault)"``, the telemetry may not have been read)."""
    assert live, final
    for line in live:
        m = LIVE.match(line)
        assert m and m["name"] == name, line
        parts = [c for c in re.split(r"  | (?=\w+ [+-]\d+°)", m["rest"]) if c]
        if parts and re.match(r"^(lost|recovered|error|telemetry missed)[: ]", parts[0]):
            continue  # a fault in the channels' place (a loaded machine's: a bus starved)
        assert parts and CHANNEL.match(parts[0]), line  # a limb's end first, then the others
        assert all(re.match(r"^\w+ [+-]\d+°?$|^\w+ \d+(\.\d)? [CV]$", c) for c in parts), line
    text = final[0] + "".join(" " + line.strip() for line in final[1:])
    assert all(line.startswith("  ") for line in final[1:]), final
    m = FINAL.match(text)
    assert m and m["name"] == name, text
    assert text.count("frames") == 1  # one frame count: what reached the output
    if m["faults"] != "no faults":  # a loaded machine's: the bus lost a moment, and back
        assert re.match(r"^(lost|recovered|telemetry missed)[: ]", m["faults"]), text
    return m["readings"] if m["faults"] == "no faults" else "(a fault)"


@pytest.fixture(scope="module")
def link_port() -> Iterator[str]:
    """``penpuppet sim link`` (the real ELF in simavr), as a user starts it."""
    if not firmware.available() or firmware.build("simavr").returncode != 0:
        pytest.skip("the simavr firmware cannot be built here")
    proc = subprocess.Popen(
        [*CLI, "sim", "link"], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True
    )
    assert proc.stdout is not None and proc.stderr is not None
    try:
        first = proc.stdout.readline().strip()
        assert first.startswith("pty: "), first
        said = proc.stderr.readline().strip()
        assert said == (
            "running the penpuppet firmware on a simulated ATmega328P at 16 MHz (simavr, "
            "firmware/build/penpuppet.elf): 12 channels, on pins D2 to D13; Ctrl-C stops"
        )
        yield first.split(" ", 1)[1]
    finally:
        proc.terminate()
        _, rest = proc.communicate(timeout=10)
    assert "Loaded" not in rest and ".text" not in rest, rest  # simavr's banner, not shown


def test_sim_and_pca9685_lines_are_the_one_format() -> None:
    for output, name in (("sim", "sim"), ("pca9685:sim", "pca9685")):
        assert check_lines(*play_lines(output), name) is None


def test_feetech_lines_are_the_one_format_with_its_readings() -> None:
    emulator = subprocess.Popen(  # as a user starts it: another process
        [*CLI, "sim", "feetech"], stdout=subprocess.PIPE, stderr=subprocess.DEVNULL, text=True
    )
    try:
        assert emulator.stdout is not None
        path = emulator.stdout.readline().strip().split(" ", 1)[1]
        readings = check_lines(*play_lines(f"feetech:{path}"), "feetech")
    finally:
        emulator.terminate()
        emulator.wait(timeout=10)
    assert readings is not None


def test_link_lines_are_the_one_format(link_port: str) -> None:
    assert check_lines(*play_lines(f"link:{link_port}"), "link") in (
        None,
        "(a fault)",
    )  # no readings of its own


def test_a_wider_terminal_shows_more_channels() -> None:
    live, final = play_lines("sim", 132)
    check_lines(live, final, "sim")
    assert len(re.findall(r"[+-]\d+°", live[-1])) == 6  # every channel the figures carry
    assert len(final) == 1


def figures(**changes: object) -> Figures:
    base = {
        "name": "feetech",
        "state": "running",
        "frames": 1234,
        "rate_hz": 99.84,
        "period_error_p99_ms": 0.414,
        "channels": 12,
        "values": (Value("hand_l", -0.04), Value("foot_r", 12.6), Value("root_x", 3.0, False)),
        "readings": ("hottest 31 C",),
    }
    return Figures(**{**base, **changes})  # type: ignore[arg-type]


def test_a_live_line_fits_its_width_and_never_shows_minus_zero() -> None:
    line = live_line("walk 1.00/3.00 s", figures(), 80)
    assert line == "walk 1.00/3.00 s  feetech 1234 frames 100 Hz p99 0.4 ms  hand_l +0° foot_r +13°"
    wide = live_line("walk 1.00/3.00 s", figures(), 120)
    assert wide.endswith("hand_l +0° foot_r +13° root_x +3  hottest 31 C")
    for width in (40, 60, 80, 100, 200):
        assert len(live_line("walk 1.00/3.00 s", figures(), width)) <= width - 1


def test_a_fault_shows_before_anything_else_even_cut_short() -> None:
    lost = figures(faults=("lost: /dev/ttyUSB0: no servo answers (silent for 61 ms)",))
    line = live_line("walk 1.00/3.00 s", lost, 80)
    assert len(line) <= 79 and "lost: /dev/ttyUSB0" in line and "hand_l" not in line
    assert line.endswith("…")
    long = figures(faults=("lost: /dev/serial/by-id/usb-1a86_USB_Serial-if00-port0: no servo "
                           "answers (silent for 87 ms: power, a wire, the adapter?)",))  # fmt: skip
    assert all(len(x) <= 59 for x in final_lines("walk: played to 3.00 s", long, 60))
    logged = final_lines("walk: played to 3.00 s", long, None)  # a log: whole, to grep
    assert len(logged) == 1 and "usb-1a86_USB_Serial-if00-port0: no servo answers" in logged[0]
    end = final_lines("walk: played to 3.00 s", lost, 80)
    assert all(len(x) <= 79 for x in end) and "no faults" not in " ".join(end)
    assert " ".join(x.strip() for x in end).endswith(
        "hottest 31 C, lost: /dev/ttyUSB0: no servo answers (silent for 61 ms)"
    )


def test_the_channels_shown_first_are_the_limbs_ends() -> None:
    rig = load_rig("child")
    drives = [j.name for j in rig.joints]
    first = [drives[k] for k in shown_order(rig, drives)]
    assert first[:4] == ["hand_l", "hand_r", "foot_l", "foot_r"] and len(first) == 6


def test_live_says_the_output_the_same_way(tmp_path: Path) -> None:
    trace = tmp_path / "pen.jsonl"
    trace.write_text(
        "".join(
            json.dumps({"t": k / 100, "x": 0.5 + 0.3 * math.sin(k / 20), "y": 0.5, "pressure": 0.6})
            + "\n"
            for k in range(150)
        )
    )
    record = tmp_path / "mine.json"
    argv = [*CLI, "live", "--pen", f"trace:{trace}", "--show", "walk", "--output", "pca9685:sim"]
    stderr = on_terminal([*argv, "--record", str(record)], 80)
    drawn = [p.rstrip() for chunk in stderr.split("\n") for p in chunk.split("\r") if p.strip()]
    at = next(k for k, line in enumerate(drawn) if line.startswith("live: "))
    live, final = drawn[:at], drawn[at:]
    assert live and all(len(line) <= 79 for line in drawn), drawn
    for line in live:
        m = re.match(
            r"^live \d+\.\d\d s rec \d+  pca9685(?: \((?:soft start|waiting)\))? \d+ frames \d+ Hz "
            # (a joint's reading where the line has room: "(soft start)" may take it)
            r"p99 \d+\.\d ms(?:  (?:hand|foot)_[lr] [+-]\d+°)?(?P<rest>.*)$",
            line,
        )
        assert m, line
    text = " ".join(x.strip() for x in final)
    assert re.match(
        rf"^live: 150 samples, recorded 150 samples to {re.escape(str(record))}; pca9685 \d+ "
        r"frames at \d+\.\d Hz, p99 period error \d+\.\d\d ms, 12 channels, no faults$",
        text,
    ), final
