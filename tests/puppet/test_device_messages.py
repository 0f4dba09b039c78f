"""A device that cannot be opened is one line naming it once, saying why and what to do, the
same way for every output (``fileio.devices``) and for tablets."""

from __future__ import annotations

import fcntl
import os
import subprocess

import pytest

from conftest import run_cli
from penpuppet.puppet.errors import DeviceError
from penpuppet.puppet.feetech.bus import FeetechBus
from penpuppet.puppet.feetech.sim import FeetechEmulator
from penpuppet.puppet.link.driver import LinkBus


def one_line(result: subprocess.CompletedProcess[str]) -> str:
    assert result.returncode == 1 and "Traceback" not in result.stderr
    lines = result.stderr.splitlines()
    assert len(lines) == 1, result.stderr
    return lines[0]


@pytest.mark.parametrize("kind", ["feetech", "link"])
def test_a_missing_serial_port_is_said_once(kind: str) -> None:
    line = one_line(run_cli("play", "walk", "--to", "1", "--output", f"{kind}:/dev/ttyNOPE"))
    assert line == (
        f"penpuppet: {kind}: no serial port /dev/ttyNOPE: is the adapter plugged in? "
        "(ls /dev/serial/by-id lists the USB serial adapters)"
    )


@pytest.mark.parametrize("kind", ["feetech", "link"])
def test_what_is_not_a_serial_port_is_said(kind: str) -> None:
    line = one_line(run_cli("play", "walk", "--output", f"{kind}:/dev/null"))
    assert line == f"penpuppet: {kind}: /dev/null is not a serial port (not a terminal device)"


def test_a_missing_i2c_bus_is_said_once() -> None:
    line = one_line(run_cli("play", "walk", "--output", "pca9685:97"))
    assert line.startswith("penpuppet: pca9685: no I2C bus /dev/i2c-97: enable I2C")
    assert line.count("/dev/i2c-97") == 1


def test_a_tablet_path_that_is_not_one_is_said() -> None:
    missing = one_line(run_cli("live", "--pen", "hid:/dev/hidraw97", "--show", "walk"))
    assert missing == (
        "penpuppet: no tablet /dev/hidraw97: is it plugged in? (penpuppet devices lists the "
        "tablets)"
    )
    other = one_line(run_cli("live", "--pen", "hid:/dev/null", "--show", "walk"))
    assert other == "penpuppet: /dev/null is not a tablet (not a hidraw device)"


def test_a_busy_port_names_the_program_that_holds_it() -> None:
    with FeetechEmulator(range(1, 13)) as emu:
        fd = os.open(emu.path, os.O_RDWR | os.O_NOCTTY)
        fcntl.flock(fd, fcntl.LOCK_EX)  # this test is the other program
        try:
            for kind in ("feetech", "link"):
                line = one_line(run_cli("play", "walk", "--output", f"{kind}:{emu.path}"))
                assert line.startswith(
                    f"penpuppet: {kind}: {emu.path} is busy: another program holds it: "
                    f"pid {os.getpid()} ("
                ), line
        finally:
            os.close(fd)
        # one penpuppet's bus keeps a second one off it, and lets go when it closes
        first = FeetechBus(emu.path)
        first.open()
        try:
            with pytest.raises(DeviceError, match=f"feetech: {emu.path} is busy"):
                FeetechBus(emu.path).open()
            with pytest.raises(DeviceError, match=f"link: {emu.path} is busy"):
                LinkBus(emu.path).open()
        finally:
            first.close()
        second = FeetechBus(emu.path)
        second.open()
        second.close()
