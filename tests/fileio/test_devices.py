"""Why a device cannot be opened (``fileio.devices``), found by looking at real paths: missing,
not a device, not a terminal, closed to the user (with the group or the udev rules that open
it), held by another program (named)."""

from __future__ import annotations

import fcntl
import grp
import os
import shutil
import stat
import subprocess
import sys
import tempfile
from collections.abc import Iterator
from pathlib import Path

import pytest

from penpuppet.fileio.devices import HIDRAW, I2C, SERIAL, DeviceKind, open_problem


@pytest.fixture
def pty() -> Iterator[str]:
    """A real terminal device node, as a USB serial adapter's is (both ends kept open)."""
    master, slave = os.openpty()
    try:
        yield os.ttyname(slave)
    finally:
        os.close(slave)
        os.close(master)


def test_a_missing_device_says_what_is_missing_and_what_to_do(tmp_path: Path) -> None:
    path = str(tmp_path / "ttyUSB9")
    line = open_problem(path, SERIAL, OSError(2, f"could not open port {path}: {path}"))
    assert line.count(path) == 1
    assert line.startswith(f"no serial port {path}: is the adapter plugged in?")
    assert "/dev/serial/by-id" in line and "Errno" not in line
    assert open_problem("/dev/i2c-97", I2C).startswith("no I2C bus /dev/i2c-97: enable I2C")
    assert "penpuppet devices" in open_problem("/dev/hidraw97", HIDRAW)


def test_what_is_not_the_device_asked_for_is_said(tmp_path: Path, pty: str) -> None:
    (tmp_path / "file").write_text("x")
    assert open_problem(str(tmp_path), SERIAL).endswith("is not a serial port (a folder)")
    assert open_problem(str(tmp_path / "file"), SERIAL).endswith("(an ordinary file)")
    assert open_problem("/dev/null", SERIAL) == (
        "/dev/null is not a serial port (not a terminal device)"
    )
    assert open_problem("/dev/null", HIDRAW) == "/dev/null is not a tablet (not a hidraw device)"
    assert open_problem(pty, HIDRAW).endswith("(not a hidraw device)")
    # a port that is fine: only the library's own words are left, once
    said = open_problem(pty, SERIAL, OSError(5, f"could not open port {pty}: [Errno 5] {pty}"))
    assert said == f"cannot open {pty}: input/output error"


def test_a_port_held_by_another_program_names_it(pty: str) -> None:
    holder = subprocess.Popen(
        [
            sys.executable,
            "-c",
            "import fcntl, os, sys; fd = os.open(sys.argv[1], os.O_RDWR | os.O_NOCTTY); "
            "fcntl.flock(fd, fcntl.LOCK_EX); print('held', flush=True); sys.stdin.read()",
            pty,
        ],
        stdin=subprocess.PIPE,
        stdout=subprocess.PIPE,
        text=True,
    )
    try:
        assert holder.stdout is not None and holder.stdout.readline() == "held\n"
        line = open_problem(pty, SERIAL, OSError(11, "Could not exclusively lock port"))
        assert line.startswith(f"{pty} is busy: another program holds it: pid {holder.pid} (")
        assert line.endswith("); close that program first") and line.count(pty) == 1
    finally:
        holder.communicate("")
    fd = os.open(pty, os.O_RDWR | os.O_NOCTTY)  # free again: it locks for us
    try:
        fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
    finally:
        os.close(fd)


def _as_nobody(path: str, kind: DeviceKind) -> str:
    """``open_problem`` as a user without rights to ``path`` (root is refused nothing): as
    nobody in a forked child, when the tests run as root."""
    if os.getuid() != 0:
        return open_problem(path, kind, OSError(13, "Permission denied"))
    read, write = os.pipe()
    pid = os.fork()
    if pid == 0:  # the child: nobody, in no group, then the question
        try:
            os.setgroups([])
            os.setgid(65534)
            os.setuid(65534)
            os.write(write, open_problem(path, kind, OSError(13, "Permission denied")).encode())
        finally:
            os._exit(0)
    os.close(write)
    with os.fdopen(read) as said:
        line = said.read()
    os.waitpid(pid, 0)
    return line


def test_no_permission_says_the_group_or_the_udev_rules_that_open_it(pty: str) -> None:
    if os.getuid() == 0:
        os.chown(pty, 0, 0)
        os.chmod(pty, 0o600)
    else:
        os.chmod(pty, 0o000)
    line = _as_nobody(pty, SERIAL)
    assert line.startswith(f"no permission to open {pty} (")
    assert "dialout" in line and "99-penpuppet.rules" in line
    if os.getuid() != 0:
        return  # a group of the test's own choosing needs root to give the node
    dialout = grp.getgrnam("dialout").gr_gid
    os.chown(pty, 0, dialout)
    os.chmod(pty, 0o660)
    assert _as_nobody(pty, SERIAL) == (
        f"no permission to open {pty} (root:dialout rw-rw----): add yourself to the dialout "
        "group (sudo adduser $USER dialout, then log in again)"
    )


def test_the_hidraw_permission_fix_names_the_rules_and_plugdev() -> None:
    if os.getuid() != 0:
        pytest.skip("making a hidraw-named device node needs root")
    folder = Path(tempfile.mkdtemp())
    try:
        folder.chmod(0o755)  # open to look into, as /dev is
        node = folder / "hidraw7"
        os.mknod(node, 0o600 | stat.S_IFCHR, os.makedev(1, 3))  # root's only, as hidraw is
        line = _as_nobody(str(node), HIDRAW)
        assert line.startswith(f"no permission to open {node} (root:root rw-------): copy ")
        assert "hardware/99-penpuppet.rules" in line and "plugdev" in line
    finally:
        shutil.rmtree(folder)
