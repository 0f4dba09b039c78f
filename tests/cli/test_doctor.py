"""``penpuppet doctor`` over machines laid out in a folder (everything ready, parts missing,
devices this user cannot open, a Raspberry Pi with I2C off), and the real command here."""

from __future__ import annotations

import io
import json
import os
from pathlib import Path

import pytest

from conftest import run_cli
from penpuppet.cli.checks import run_checks
from penpuppet.cli.doctor import doctor
from penpuppet.cli.machine import RULES, Machine
from penpuppet.pen.hid.builder import standard_pen

# a boot mouse: a HID device that is no pen
MOUSE = bytes.fromhex(
    "05010902a1010901a10005091901290315002501950375018102950175058101"
    "0501093009311581257f750895028106c0c0"
)
# the kernel's routing table: the LAN, and the default route by its gateway
ROUTES = (
    "Iface\tDestination\tGateway \tFlags\tRefCnt\tUse\tMetric\tMask\t\tMTU\tWindow\tIRTT\n"
    "eth0\t00000000\t0101A8C0\t0003\t0\t0\t100\t00000000\t0\t0\t0\n"
    "eth0\t0001A8C0\t00000000\t0001\t0\t0\t100\t00FFFFFF\t0\t0\t0\n"
)
UID = os.getuid() + 4321  # the machine's user: not the owner of the files the test makes
GID = os.getgid()  # the group the test's files get: "plugdev" on the machine, or "dialout"


def _file(root: Path, name: str, text: str | bytes = "", mode: int = 0o644) -> Path:
    p = root / name.lstrip("/")
    p.parent.mkdir(parents=True, exist_ok=True)
    if isinstance(text, bytes):
        p.write_bytes(text)
    else:
        p.write_text(text)
    p.chmod(mode)
    return p


def _hidraw(root: Path, n: int, descriptor: bytes, ids: str, name: str, mode: int) -> None:
    device = f"/sys/class/hidraw/hidraw{n}/device"
    _file(root, f"{device}/uevent", f"HID_ID=0003:0000{ids[:4]}:0000{ids[5:]}\nHID_NAME={name}\n")
    _file(root, f"{device}/report_descriptor", descriptor)
    _file(root, f"/dev/hidraw{n}", "", mode)


def ready(root: Path, groups: tuple[str, ...] = ("plugdev",)) -> Machine:
    """A machine with every part installed, its devices in a group the user is in."""
    _file(root, "/etc/udev/rules.d/99-penpuppet.rules", RULES.read_text())
    group = "".join(
        f"{g}:x:{GID if g == 'plugdev' else 20 + i}:maker\n" for i, g in enumerate(groups)
    )
    _file(root, "/etc/group", group)
    _hidraw(root, 0, MOUSE, "046d:c077", "Logitech Mouse", 0o660)
    _hidraw(root, 1, standard_pen(), "256c:006d", "HUION Tablet", 0o660)
    _file(root, "/dev/ttyUSB0", "", 0o660)
    (root / "dev/serial/by-id").mkdir(parents=True)
    (root / "dev/serial/by-id/usb-1a86_USB_Serial-if00-port0").symlink_to("../../ttyUSB0")
    _file(root, "/dev/i2c-1", "", 0o660)
    for tool in ("avrdude", "avr-gcc", "pkg-config", "ffmpeg"):
        _file(root, f"/usr/bin/{tool}", "#!/bin/sh\n", 0o755)
    _file(root, "/usr/lib/avr/include/avr/io.h")
    _file(root, "/usr/include/simavr/sim_avr.h")
    _file(root, "/usr/lib/x86_64-linux-gnu/libsimavr.so")
    _file(root, "/usr/lib/x86_64-linux-gnu/libelf.so")
    _file(root, "/proc/net/route", ROUTES)
    found = {
        "hidraw": root / "site/hidraw.so",
        "PySide6": root / "site/PySide6/__init__.py",
        "sacn": root / "site/sacn/__init__.py",
        "stupidArtnet": root / "site/stupidArtnet/__init__.py",
    }
    return Machine(
        root,
        {"PATH": "/usr/bin:/bin", "DISPLAY": ":0"},
        "maker",
        UID,
        frozenset({GID}),
        found.get,
        python="/venv/bin/python",
    )


def _by_name(machine: Machine) -> dict:
    return {c.name: c for c in run_checks(machine)}


def _tree(root: Path) -> dict[str, tuple[int, int]]:
    return {str(p): (p.lstat().st_mode, p.lstat().st_mtime_ns) for p in root.rglob("*")}


def test_a_ready_machine_is_all_ok_and_exits_0(tmp_path: Path) -> None:
    machine = ready(tmp_path)
    before = _tree(tmp_path)
    out = io.StringIO()
    assert doctor(machine, False, out) == 0
    checks = _by_name(machine)
    assert {n: c.status for n, c in checks.items() if c.status != "ok"} == {}
    pens = checks["pen tablets"]
    assert pens.found == "1 pen tablet(s) to read"
    assert pens.details == (
        "/dev/hidraw0  046d:c077  Logitech Mouse: no pen, opens",
        "/dev/hidraw1  256c:006d  HUION Tablet: a pen tablet, opens",
    )
    assert checks["serial ports"].details == (
        "/dev/ttyUSB0  usb-1a86_USB_Serial-if00-port0: opens",
    )
    assert checks["serial group"].found.startswith("maker is in plugdev")
    assert checks["ffmpeg"].found.startswith("/usr/bin/ffmpeg")
    assert checks["network dmx"].found == "sacn and stupidArtnet; sACN multicast leaves by eth0"
    assert "11 ok, 0 to look at, 0 failing" in out.getvalue()
    assert _tree(tmp_path) == before  # it only reads


def test_a_bare_machine_warns_with_the_command_for_each_part(tmp_path: Path) -> None:
    machine = Machine(tmp_path, {"PATH": "/usr/bin"}, "maker", UID, frozenset({GID}),
                      {}.get, python="/venv/bin/python")  # fmt: skip
    checks = _by_name(machine)
    assert checks["pen tablets"].status == "fail"  # hidapi's module is part of penpuppet
    assert checks["pen tablets"].fix == "/venv/bin/python -m pip install 'hidapi>=0.14.0.post4'"
    warned = {n: c.fix for n, c in checks.items() if c.status == "warn"}
    assert warned["udev rules"] == (
        f"sudo cp {RULES} /etc/udev/rules.d/ && sudo udevadm control --reload-rules && "
        "sudo udevadm trigger"
    )
    assert warned["avrdude"] == "sudo apt-get install avrdude"
    assert warned["avr toolchain"] == "sudo apt-get install gcc-avr avr-libc"
    assert warned["simavr"] == "sudo apt-get install libsimavr-dev libelf-dev pkg-config"
    assert warned["ffmpeg"] == "/venv/bin/python -m pip install 'imageio-ffmpeg>=0.4'"
    assert warned["gui"] == "/venv/bin/python -m pip install 'PySide6-Essentials>=6.5'"
    assert warned["i2c bus"].startswith("sudo modprobe i2c-dev")
    assert warned["serial group"] == "sudo adduser maker dialout   (then log out and in)"
    assert warned["network dmx"] == "/venv/bin/python -m pip install 'penpuppet[control]'"
    assert checks["network dmx"].found == (
        "sacn and stupidartnet not installed: the sacn and artnet output fails"
    )
    assert "serial ports" in warned and "no USB serial port" in checks["serial ports"].found
    out = io.StringIO()
    assert doctor(machine, True, out) == 1
    data = json.loads(out.getvalue())
    assert data["failed"] == 1 and data["warnings"] == 10
    assert [c["name"] for c in data["checks"]][:2] == ["udev rules", "pen tablets"]


def test_devices_this_user_cannot_open_fail_with_the_fix(tmp_path: Path) -> None:
    machine = ready(tmp_path, groups=("plugdev", "dialout"))
    machine = Machine(machine.root, machine.env, "maker", UID, frozenset(), machine.modules)
    (tmp_path / "etc/udev/rules.d/99-penpuppet.rules").unlink()
    checks = _by_name(machine)
    pens = checks["pen tablets"]
    assert pens.status == "fail" and pens.found == "/dev/hidraw1: a pen tablet, no permission"
    assert (
        pens.fix is not None and pens.fix.startswith("sudo cp ") and "plug the tablet" in pens.fix
    )
    assert (
        pens.details[1]
        == "/dev/hidraw1  256c:006d  HUION Tablet: a pen tablet, no permission (group plugdev)"
    )
    ports = checks["serial ports"]
    assert ports.status == "fail" and ports.found == "/dev/ttyUSB0: no permission"
    # the account is in plugdev (/etc/group) but this login is not: a new login fixes it
    assert ports.fix == "log out and in again (maker is in plugdev since this login began)"
    assert checks["serial group"].status == "fail"
    assert (
        checks["i2c bus"].status == "fail"
        and checks["i2c bus"].found == "/dev/i2c-1: no permission"
    )
    assert doctor(machine, False, io.StringIO()) == 1


def test_a_node_only_its_owner_opens_and_a_vendor_the_rules_lack(tmp_path: Path) -> None:
    machine = ready(tmp_path)
    (tmp_path / "dev/hidraw1").chmod(0o600)
    rules = tmp_path / "etc/udev/rules.d/99-penpuppet.rules"
    rules.write_text(RULES.read_text().replace('"256c"', '"abcd"'))
    checks = _by_name(machine)
    assert checks["udev rules"].status == "warn" and "differs from" in checks["udev rules"].found
    assert checks["pen tablets"].status == "fail"
    assert checks["pen tablets"].fix.startswith("sudo cp ")  # the rules are not ours: ours first
    machine = Machine(
        machine.root, machine.env, "maker", UID, machine.gids, machine.modules, rules=rules
    )  # fmt: skip  (now the installed rules are the reference)
    assert _by_name(machine)["pen tablets"].fix.startswith("add a line for vendor 256c")


def test_a_raspberry_pi_with_i2c_off_says_how_to_turn_it_on(tmp_path: Path) -> None:
    machine = ready(tmp_path)
    (tmp_path / "dev/i2c-1").unlink()
    _file(tmp_path, "/proc/device-tree/model", "Raspberry Pi 4 Model B Rev 1.4\x00")
    config = _file(tmp_path, "/boot/firmware/config.txt", "#dtparam=i2c_arm=on\ndtparam=audio=on\n")
    i2c = _by_name(machine)["i2c bus"]
    assert (
        i2c.status == "fail"
        and i2c.found == "a Raspberry Pi with I2C off (/boot/firmware/config.txt)"
    )
    assert i2c.fix == "sudo raspi-config nonint do_i2c 0 && sudo reboot"
    config.write_text("dtparam=i2c_arm=on\n")
    i2c = _by_name(machine)["i2c bus"]
    assert i2c.status == "fail" and i2c.fix.startswith("sudo modprobe i2c-dev")  # on, no node yet
    _file(tmp_path, "/dev/i2c-1", "", 0o660)
    assert _by_name(machine)["i2c bus"].status == "ok"
    config.write_text("")  # turned on another way (an overlay): the bus there is what counts
    assert _by_name(machine)["i2c bus"].status == "ok"


def test_a_lighting_network_with_no_route_for_multicast(tmp_path: Path) -> None:
    machine = ready(tmp_path)
    # a static network and no gateway: sACN's groups have nowhere to go
    _file(tmp_path, "/proc/net/route", ROUTES.splitlines(keepends=True)[0] + ROUTES.split("\n")[2])
    dmx = _by_name(machine)["network dmx"]
    assert dmx.status == "warn" and "no route for sACN multicast" in dmx.found
    assert dmx.fix.startswith("sudo ip route add 239.255.0.0/16 dev IFACE")
    multicast = "eth1\t000000E0\t00000000\t0001\t0\t0\t0\t000000F0\t0\t0\t0\n"
    _file(tmp_path, "/proc/net/route", ROUTES + multicast)  # 224.0.0.0/4 by its own interface
    assert _by_name(machine)["network dmx"].found.endswith("leaves by eth1")


def test_no_display_and_no_tablet(tmp_path: Path) -> None:
    machine = ready(tmp_path)
    bare = Machine(machine.root, {"PATH": "/usr/bin"}, "maker", UID, machine.gids, machine.modules)
    (tmp_path / "sys/class/hidraw/hidraw1").rename(tmp_path / "gone")
    checks = _by_name(bare)
    assert checks["gui"].status == "warn" and "no display" in checks["gui"].found
    assert checks["pen tablets"].status == "warn"
    assert checks["pen tablets"].found == "1 hidraw devices, none a pen tablet"


@pytest.mark.parametrize("as_json", [False, True])
def test_the_real_command_here(as_json: bool) -> None:
    result = run_cli("doctor", *(["--json"] if as_json else []))
    assert result.returncode in (0, 1), result.stderr
    assert result.stderr == ""
    names = ["udev rules", "pen tablets", "serial group", "serial ports", "i2c bus", "avrdude",
             "avr toolchain", "simavr", "ffmpeg", "network dmx", "gui"]  # fmt: skip
    if as_json:
        data = json.loads(result.stdout)
        assert [c["name"] for c in data["checks"]] == names
        assert all(c["status"] in ("ok", "warn", "fail") for c in data["checks"])
        assert result.returncode == (1 if data["failed"] else 0)
        return
    lines = result.stdout.splitlines()
    assert len(lines) <= 40  # one screen
    heads = [line for line in lines if not line.startswith(" ")]
    assert [h[6:20].strip() for h in heads[:-1]] == names
    assert all(h.split()[0] in ("ok", "warn", "fail") for h in heads[:-1])
    failing = sum(h.startswith("fail") for h in heads[:-1])
    assert heads[-1].endswith(f"{failing} failing") and result.returncode == (1 if failing else 0)
    assert all(line.lstrip().startswith(("fix: ", "/dev/")) for line in lines if line[0] == " ")
