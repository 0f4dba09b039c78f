"""What ``penpuppet doctor`` checks, one function a line of its report.

Each check reads the ``Machine`` it is given and says ok (ready), warn (a part some commands
need is missing or may not work) or fail (something there cannot be used as it is), what it
found, and the command that fixes it. None of them writes, installs or opens a device.
"""

from __future__ import annotations

import os
import shlex
from collections.abc import Callable
from dataclasses import dataclass, field

from penpuppet.cli.machine import Machine

OK, WARN, FAIL = "ok", "warn", "fail"
RULES_FOLDERS = ("/etc/udev/rules.d", "/usr/lib/udev/rules.d", "/lib/udev/rules.d")
LIB_FOLDERS = ("/usr/lib/*", "/usr/lib", "/usr/local/lib", "/lib/*")


@dataclass(frozen=True)
class Check:
    name: str
    status: str  # OK, WARN or FAIL
    found: str
    fix: str | None = None  # the command that fixes it (None: nothing to run)
    details: tuple[str, ...] = field(default=())  # one line a device


def _install_rules(m: Machine) -> str:
    return (
        f"sudo cp {shlex.quote(str(m.rules))} /etc/udev/rules.d/ && "
        "sudo udevadm control --reload-rules && sudo udevadm trigger"
    )


def _pip(m: Machine, requirement: str) -> str:
    return f"{shlex.quote(m.python)} -m pip install {shlex.quote(requirement)}"


def _installed_rules(m: Machine) -> str | None:
    for folder in RULES_FOLDERS:
        if m.exists(f"{folder}/{m.rules.name}"):
            return f"{folder}/{m.rules.name}"
    return None


def _rules_current(m: Machine) -> bool:
    installed = _installed_rules(m)
    if installed is None or not m.rules.is_file():
        return False
    return m.read(installed) == m.rules.read_text()


def _adduser(m: Machine, group: str) -> str:
    if m.membership(group) == "next login":
        return f"log out and in again ({m.user} is in {group} since this login began)"
    return f"sudo adduser {m.user} {group}   (then log out and in)"


def _access(m: Machine, nodes: list[str]) -> tuple[list[str], dict[str, str]]:
    """The nodes this user cannot open, and each node's owning group."""
    groups = {n: m.owner_group(n) or "?" for n in nodes}
    return [n for n in nodes if not m.opens(n)], groups


# -- the checks, in the order of the report ------------------------------------------------------


def udev_rules(m: Machine) -> Check:
    if not m.rules.is_file():
        return Check(
            "udev rules", WARN, f"{m.rules} is not there (the rules come with the repository)"
        )
    installed = _installed_rules(m)
    if installed is None:
        return Check("udev rules", WARN, f"{m.rules.name} is not installed", _install_rules(m))
    text = m.read(installed)
    if text is None:
        return Check("udev rules", WARN, f"{installed} cannot be read", _install_rules(m))
    if text != m.rules.read_text():
        return Check("udev rules", WARN, f"{installed} differs from {m.rules}", _install_rules(m))
    return Check("udev rules", OK, f"{installed} is the repository's hardware/{m.rules.name}")


def pen_tablets(m: Machine) -> Check:
    from penpuppet.pen.hid.sysfs import hidraw_nodes  # (its decoder loads the quirks table)

    if m.modules("hidraw") is None:
        return Check(
            "pen tablets",
            FAIL,
            "hidapi's hidraw module is missing: tablets cannot be read",
            _pip(m, "hidapi>=0.14.0.post4"),
        )
    nodes = hidraw_nodes(m.root)
    if not nodes:
        return Check("pen tablets", WARN, "no hidraw devices: plug the tablet in")
    tablets = [n for n in nodes if n.pen is None]
    shut, groups = _access(m, [n.node for n in nodes])
    details = tuple(
        f"{n.node}  {n.ids}  {n.name or '?'}: {'a pen tablet' if n.pen is None else 'no pen'}, "
        f"{'opens' if n.node not in shut else 'no permission (group ' + groups[n.node] + ')'}"
        for n in nodes
    )
    if not tablets:
        return Check(
            "pen tablets", WARN, f"{len(nodes)} hidraw devices, none a pen tablet", None, details
        )
    closed = [t for t in tablets if t.node in shut]
    if not closed:
        return Check("pen tablets", OK, f"{len(tablets)} pen tablet(s) to read", None, details)
    if not _rules_current(m):
        fix = _install_rules(m) + "; then plug the tablet in again"
    else:
        rules = m.read(_installed_rules(m) or "") or ""
        unknown = sorted({f"{t.vendor_id:04x}" for t in closed} - {v for v in _vendors(rules)})
        fix = (
            f"add a line for vendor {', '.join(unknown)} to the udev rules (as for the others),"
            " then plug the tablet in again"
            if unknown
            else "plug the tablet in again (or: sudo udevadm trigger)"
        )
    names = ", ".join(t.node for t in closed)
    return Check("pen tablets", FAIL, f"{names}: a pen tablet, no permission", fix, details)


def _vendors(rules: str) -> set[str]:
    marker = 'ATTRS{idVendor}=="'
    return {
        line.split(marker, 1)[1][:4].lower()
        for line in rules.splitlines()
        if marker in line and not line.lstrip().startswith("#")
    }


def _serial_nodes(m: Machine) -> tuple[list[str], dict[str, str]]:
    """The USB serial ports (``ttyUSB*``, ``ttyACM*``), and each one's stable name in
    ``/dev/serial/by-id``."""
    nodes = m.glob("/dev/ttyUSB*") + m.glob("/dev/ttyACM*")
    named = {}
    for link in m.glob("/dev/serial/by-id/*"):
        try:
            target = os.path.normpath(os.path.join("/dev/serial/by-id", os.readlink(m.path(link))))
        except OSError:
            continue
        named[target] = os.path.basename(link)
        if target not in nodes:
            nodes.append(target)
    return nodes, named


def serial_group(m: Machine) -> Check:
    nodes, _ = _serial_nodes(m)
    owners = sorted({g for n in nodes if (g := m.owner_group(n))}) or ["dialout"]
    missing = [g for g in owners if m.membership(g) != "now"]
    where = "the group of the serial ports" if nodes else "the group serial ports get on Debian"
    if m.uid == 0:
        return Check("serial group", OK, f"root: every port opens ({where}: {', '.join(owners)})")
    if not missing:
        return Check("serial group", OK, f"{m.user} is in {', '.join(owners)} ({where})")
    shut, _ = _access(m, nodes)
    status = FAIL if shut else WARN
    group = missing[0]
    return Check(
        "serial group",
        status,
        f"{m.user} is not in {group} ({where})"
        if m.membership(group) == "no"
        else f"{m.user} is in {group}, but not in this login",
        _adduser(m, group),
    )


def serial_ports(m: Machine) -> Check:
    nodes, named = _serial_nodes(m)
    if not nodes:
        return Check(
            "serial ports",
            WARN,
            "no USB serial port: plug the Feetech adapter or the Arduino in",
        )
    shut, groups = _access(m, nodes)
    details = tuple(
        f"{n}  {named.get(n, '(no /dev/serial/by-id name)')}: "
        f"{'opens' if n not in shut else 'no permission (group ' + groups[n] + ')'}"
        for n in nodes
    )
    if not shut:
        return Check("serial ports", OK, f"{len(nodes)} port(s), each opens", None, details)
    return Check(
        "serial ports",
        FAIL,
        f"{', '.join(shut)}: no permission",
        _adduser(m, groups[shut[0]]),
        details,
    )


def _raspberry_pi(m: Machine) -> bool:
    model = m.read("/proc/device-tree/model") or m.read("/sys/firmware/devicetree/base/model")
    return model is not None and "Raspberry Pi" in model


def _pi_i2c(m: Machine) -> tuple[str, bool] | None:
    """The Pi's boot config and whether it turns the I2C bus on (None: no config found)."""
    for name in ("/boot/firmware/config.txt", "/boot/config.txt"):
        text = m.read(name)
        if text is not None:
            lines = [line.split("#", 1)[0].replace(" ", "") for line in text.splitlines()]
            on = any(line in ("dtparam=i2c_arm=on", "dtparam=i2c=on") for line in lines)
            return name, on
    return None


def i2c_bus(m: Machine) -> Check:
    buses = m.glob("/dev/i2c-*")
    if buses:
        shut, groups = _access(m, buses)
        if shut:
            return Check(
                "i2c bus", FAIL, f"{', '.join(shut)}: no permission", _adduser(m, groups[shut[0]])
            )
        return Check("i2c bus", OK, f"{', '.join(buses)}: each opens")
    pi = _raspberry_pi(m)
    config = _pi_i2c(m) if pi else None
    if config is not None and not config[1]:
        return Check(
            "i2c bus",
            FAIL,
            f"a Raspberry Pi with I2C off ({config[0]})",
            "sudo raspi-config nonint do_i2c 0 && sudo reboot",
        )
    return Check(
        "i2c bus",
        FAIL if pi else WARN,  # a Pi's PCA9685 is what it is there for
        "no /dev/i2c-* (a PCA9685 board needs one)",
        "sudo modprobe i2c-dev   (and add i2c-dev to /etc/modules to keep it)",
    )


def avrdude(m: Machine) -> Check:
    found = m.which("avrdude")
    if found is None:
        return Check(
            "avrdude",
            WARN,
            "not installed: flash cannot write a board",
            "sudo apt-get install avrdude",
        )
    return Check("avrdude", OK, found)


def avr_toolchain(m: Machine) -> Check:
    gcc = m.which("avr-gcc")
    libc = m.exists("/usr/lib/avr/include/avr/io.h")
    missing = [p for p, there in (("gcc-avr", gcc), ("avr-libc", libc)) if not there]
    if missing:
        return Check(
            "avr toolchain",
            WARN,
            f"{' and '.join(missing)} missing: the firmware cannot be built (flash, sim link)",
            f"sudo apt-get install {' '.join(missing)}",
        )
    return Check("avr toolchain", OK, f"{gcc} and avr-libc")


def _library(m: Machine, name: str) -> str | None:
    for folder in LIB_FOLDERS:
        if found := m.glob(f"{folder}/{name}"):
            return found[0]
    return None


def simavr(m: Machine) -> Check:
    parts = {
        "libsimavr-dev": m.exists("/usr/include/simavr/sim_avr.h")
        and _library(m, "libsimavr.so") is not None,
        "libelf-dev": _library(m, "libelf.so") is not None,
        "pkg-config": m.which("pkg-config") is not None,
    }
    missing = [p for p, there in parts.items() if not there]
    if missing:
        return Check(
            "simavr",
            WARN,
            f"{', '.join(missing)} missing: sim link needs --engine native",
            f"sudo apt-get install {' '.join(missing)}",
        )
    return Check("simavr", OK, f"{_library(m, 'libsimavr.so')}: sim link runs the real firmware")


def ffmpeg(m: Machine) -> Check:
    system = m.which("ffmpeg")
    if system is not None:
        return Check("ffmpeg", OK, f"{system} (the system's): MP4 export works")
    module = m.modules("imageio_ffmpeg")
    if module is not None:
        binaries = module.parent / "binaries"
        exes = sorted(p for p in binaries.glob("ffmpeg*") if os.access(p, os.X_OK))
        if exes:
            return Check("ffmpeg", OK, f"the video extra's ({exes[0].name}): MP4 export works")
        return Check(
            "ffmpeg",
            WARN,
            f"imageio-ffmpeg has no ffmpeg binary in {binaries}: MP4 export fails",
            _pip(m, "imageio-ffmpeg>=0.4") + " --force-reinstall",
        )
    return Check(
        "ffmpeg",
        WARN,
        "no ffmpeg: MP4 export fails (the others work)",
        _pip(m, "imageio-ffmpeg>=0.4"),
    )


SACN_GROUP = "239.255.0.1"  # universe 1's: every universe's group is in 239.255.0.0/16


def _route_for(m: Machine, address: str) -> str | None:
    """The interface the machine's routing table (``/proc/net/route``) sends ``address`` by,
    the most specific route first; None: no route."""
    want = int.from_bytes(bytes(int(b) for b in address.split(".")), "little")
    best: tuple[int, str] | None = None
    for line in (m.read("/proc/net/route") or "").splitlines()[1:]:
        parts = line.split()
        if len(parts) < 8:
            continue
        try:
            dest, flags, mask = int(parts[1], 16), int(parts[3], 16), int(parts[7], 16)
        except ValueError:
            continue
        if flags & 0x1 and want & mask == dest and (best is None or mask.bit_count() > best[0]):
            best = (mask.bit_count(), parts[0])
    return None if best is None else best[1]


def network_dmx(m: Machine) -> Check:
    """The sacn and artnet outputs: their libraries (the control extra), and a route for sACN's
    multicast (an output given a HOST needs none)."""
    missing = [name for name, module in (("sacn", "sacn"), ("stupidartnet", "stupidArtnet"))
               if m.modules(module) is None]  # fmt: skip
    if missing:
        return Check(
            "network dmx",
            WARN,
            f"{' and '.join(missing)} not installed: the "
            f"{' and '.join('artnet' if n == 'stupidartnet' else n for n in missing)} output fails",
            _pip(m, "penpuppet[control]"),
        )
    via = _route_for(m, SACN_GROUP)
    if via is None:
        return Check(
            "network dmx",
            WARN,
            "no route for sACN multicast: sacn:UNIVERSE without @HOST cannot send (unicast and "
            "Art-Net can)",
            "sudo ip route add 239.255.0.0/16 dev IFACE   (or give each sacn output a HOST)",
        )
    return Check("network dmx", OK, f"sacn and stupidArtnet; sACN multicast leaves by {via}")


def gui(m: Machine) -> Check:
    from penpuppet.gui.app import display_problem, has_display  # Qt-free: no Qt import

    if m.modules("PySide6") is None:
        return Check(
            "gui",
            WARN,
            "PySide6 is not installed: no desktop app",
            _pip(m, "PySide6-Essentials>=6.5"),
        )
    if not has_display(m.env):
        return Check(
            "gui",
            WARN,
            "PySide6, no display ($DISPLAY, $WAYLAND_DISPLAY unset): gui runs the headless demo",
            "run it in a desktop session, or: QT_QPA_PLATFORM=offscreen penpuppet gui walk "
            "--screenshot walk.png",
        )
    problem = display_problem() if m.live else None  # this machine's display: probed
    if problem is not None:
        return Check(
            "gui",
            WARN,
            f"PySide6, {problem}: gui runs the headless demo",
            "start the display server, or check $DISPLAY / $WAYLAND_DISPLAY",
        )
    shown = m.env.get("WAYLAND_DISPLAY") or m.env.get("DISPLAY") or m.env.get("QT_QPA_PLATFORM")
    return Check("gui", OK, f"PySide6 and a display ({shown})")


CHECKS: tuple[Callable[[Machine], Check], ...] = (
    udev_rules,
    pen_tablets,
    serial_group,
    serial_ports,
    i2c_bus,
    avrdude,
    avr_toolchain,
    simavr,
    ffmpeg,
    network_dmx,
    gui,
)


def run_checks(machine: Machine) -> list[Check]:
    return [check(machine) for check in CHECKS]
