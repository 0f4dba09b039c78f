"""Why a device file (a serial port, an I2C bus, a hidraw node) cannot be opened, said once and
plainly with what to do. Every output and the tablets ask here, so that one problem reads the
same whichever library tripped on it (pyserial and the Feetech SDK repeat the path in each of
their layers; hidapi says only "open failed").

What the library said is not trusted to say why: the path is looked at again (there? a device?
whose, and open to whom? a terminal? held by another program?), and only when nothing is found
is the library's own error given.
"""

from __future__ import annotations

import contextlib
import errno
import fcntl
import grp
import os
import pwd
import stat
import termios
from dataclasses import dataclass
from pathlib import Path

UDEV_RULES = (
    "copy hardware/99-penpuppet.rules to /etc/udev/rules.d/, reload udev (sudo udevadm "
    "control --reload-rules && sudo udevadm trigger) and plug it in again"
)


@dataclass(frozen=True)
class DeviceKind:
    noun: str  # "serial port": what the path should be
    missing: str  # what to do when there is no such device
    access: str  # how to get permission when no group grants it
    terminal: bool = False  # a serial port is a terminal (tcgetattr works on it)
    name_prefix: str = ""  # its nodes' names start so (hidraw)


SERIAL = DeviceKind(
    "serial port",
    "is the adapter plugged in? (ls /dev/serial/by-id lists the USB serial adapters)",
    f"add yourself to the dialout group (sudo adduser $USER dialout, then log in again), or "
    f"{UDEV_RULES}",
    terminal=True,
)
I2C = DeviceKind(
    "I2C bus",
    "enable I2C (raspi-config, or dtparam=i2c_arm=on in config.txt, and the i2c-dev module) "
    "or pick another bus (ls /dev/i2c-*)",
    "add yourself to the i2c group (sudo adduser $USER i2c, then log in again)",
)
HIDRAW = DeviceKind(
    "tablet",
    "is it plugged in? (penpuppet devices lists the tablets)",
    f"{UDEV_RULES}; on a headless machine add yourself to the plugdev group too (sudo adduser "
    "$USER plugdev, then log in again)",
    name_prefix="hidraw",
)


def open_problem(path: str, kind: DeviceKind, error: BaseException | None = None) -> str:
    """One line: why ``path`` cannot be opened as a ``kind``, and what to do (``error``: what
    the library raised, said only when the path itself shows nothing wrong)."""
    try:
        st = os.stat(path)
    except FileNotFoundError:
        return f"no {kind.noun} {path}: {kind.missing}"
    except PermissionError:
        return f"no permission to look at {path} (a folder on its way is closed to you)"
    except OSError as e:
        return f"cannot look at {path}: {e.strerror or e}"
    if not stat.S_ISCHR(st.st_mode):
        return f"{path} is not a {kind.noun} ({_what(st)})"
    if kind.name_prefix and not Path(os.path.realpath(path)).name.startswith(kind.name_prefix):
        return f"{path} is not a {kind.noun} (not a {kind.name_prefix} device)"
    try:
        fd = os.open(path, os.O_RDWR | os.O_NOCTTY | os.O_NONBLOCK)
    except OSError as e:
        return _refused(path, kind, st, e)
    try:
        if kind.terminal:
            try:
                termios.tcgetattr(fd)
            except termios.error:
                return f"{path} is not a {kind.noun} (not a terminal device)"
            try:
                fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
            except OSError as e:
                if e.errno in (errno.EWOULDBLOCK, errno.EAGAIN):
                    return busy(path)
    finally:
        os.close(fd)
    return f"cannot open {path}: {_said(error)}" if error is not None else f"cannot open {path}"


def busy(path: str) -> str:
    """``path`` is held by another program: which, where it can be seen (the one holding its
    lock, else every other program that has it open)."""
    holders = lockers_of(path) or holders_of(path)
    who = ", ".join(f"pid {pid} ({name})" for pid, name in holders)
    found = f": {who}" if who else f" (fuser -v {path} names it)"
    return f"{path} is busy: another program holds it{found}; close that program first"


def lockers_of(path: str) -> list[tuple[int, str]]:
    """The processes holding a lock on ``path`` (``/proc/locks``: pid, device, inode)."""
    try:
        st = os.stat(path)
        lines = Path("/proc/locks").read_text().splitlines()
    except OSError:
        return []
    here = f"{os.major(st.st_dev):02x}:{os.minor(st.st_dev):02x}:{st.st_ino}"
    pids = []
    for line in lines:
        fields = line.split()
        at = next((k for k, f in enumerate(fields) if f.count(":") == 2), None)
        if at is not None and fields[at] == here and fields[at - 1].isdigit():
            pids.append(int(fields[at - 1]))
    return [(pid, _name(pid)) for pid in sorted(set(pids)) if pid != os.getpid()]


def holders_of(path: str) -> list[tuple[int, str]]:
    """The other processes with ``path`` open (those this user may look at), as (pid, name)."""
    target = os.path.realpath(path)
    found: list[tuple[int, str]] = []
    me = os.getpid()
    with contextlib.suppress(OSError):
        for entry in os.scandir("/proc"):
            if not entry.name.isdigit() or int(entry.name) == me:
                continue
            try:
                fds = os.listdir(f"/proc/{entry.name}/fd")
                if any(_link(f"/proc/{entry.name}/fd/{fd}") == target for fd in fds):
                    found.append((int(entry.name), _name(int(entry.name))))
            except OSError:  # gone meanwhile, or not ours to look at
                continue
    return found


def _name(pid: int) -> str:
    try:
        return Path(f"/proc/{pid}/comm").read_text().strip()
    except OSError:
        return "?"


def _link(path: str) -> str:
    try:
        return os.readlink(path)
    except OSError:
        return ""


def _refused(path: str, kind: DeviceKind, st: os.stat_result, e: OSError) -> str:
    if e.errno in (errno.EACCES, errno.EPERM):
        return f"no permission to open {path} ({_owner(st)}): {_access_fix(kind, st)}"
    if e.errno == errno.EBUSY:
        return busy(path)
    if e.errno in (errno.ENXIO, errno.ENODEV):
        return f"no device behind {path} (unplugged?): {kind.missing}"
    return f"cannot open {path}: {e.strerror or e}"


def _access_fix(kind: DeviceKind, st: os.stat_result) -> str:
    """The group that opens it to its members, where one does; else the kind's own fix."""
    if st.st_mode & (stat.S_IRGRP | stat.S_IWGRP) and st.st_gid != 0:
        group = _group(st.st_gid)
        if st.st_gid in os.getgroups():  # a member, but the mode leaves the group out
            return kind.access
        user = _user()
        if user and user in _members(st.st_gid):
            return f"you are in the {group} group, but this session is not yet: log in again"
        return f"add yourself to the {group} group (sudo adduser $USER {group}, then log in again)"
    return kind.access


def _owner(st: os.stat_result) -> str:
    try:
        user = pwd.getpwuid(st.st_uid).pw_name
    except KeyError:
        user = str(st.st_uid)
    return f"{user}:{_group(st.st_gid)} {stat.filemode(st.st_mode)[1:]}"


def _group(gid: int) -> str:
    try:
        return grp.getgrgid(gid).gr_name
    except KeyError:
        return str(gid)


def _members(gid: int) -> list[str]:
    try:
        return list(grp.getgrgid(gid).gr_mem)
    except KeyError:
        return []


def _user() -> str | None:
    try:
        return pwd.getpwuid(os.getuid()).pw_name
    except KeyError:
        return None


def _what(st: os.stat_result) -> str:
    mode = st.st_mode
    if stat.S_ISDIR(mode):
        return "a folder"
    if stat.S_ISREG(mode):
        return "an ordinary file"
    if stat.S_ISBLK(mode):
        return "a block device"
    if stat.S_ISFIFO(mode):
        return "a pipe"
    if stat.S_ISSOCK(mode):
        return "a socket"
    return "not a device"


def _said(error: BaseException) -> str:
    """The library's words, its own ``[Errno N]`` wrappers and repeated paths taken off."""
    if isinstance(error, OSError) and error.errno is not None:
        with contextlib.suppress(ValueError):
            return os.strerror(error.errno).lower()
    text = str(error)
    return text or type(error).__name__
