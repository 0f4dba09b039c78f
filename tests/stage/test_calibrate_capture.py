"""Calibration (Feetech by hand, PWM by nudging) and capture, against the simulated devices."""

from __future__ import annotations

import json
import math
import threading
import time
from pathlib import Path

import numpy as np
import pytest

from conftest import ROOT, run_cli
from penpuppet.puppet import default_puppet
from penpuppet.puppet.calibrate import CalibrationError, calibrate_by_hand
from penpuppet.puppet.feetech.bus import FeetechBus
from penpuppet.puppet.feetech.sim import FeetechEmulator
from penpuppet.puppet.files import load_puppet, save_puppet
from penpuppet.puppet.model import Puppet
from penpuppet.rig import Joint, Rig
from penpuppet.show.files import load_show, save_show
from penpuppet.show.model import Show
from penpuppet.stage.capture import capture

ARM = Rig(
    "arm",
    (Joint("base", 0, 0), Joint("elbow", 10, 0), Joint("hand", 20, 0)),
    (("base", "elbow"), ("elbow", "hand")),
    "base",
)
HANDS = {1: (2000, 1200, 2900), 2: (2100, 1500, 2600), 3: (1900, 900, 3000)}  # centre, low, high


def puppeteer(emu: FeetechEmulator, prompts: list[str] | None = None):
    """What a puppeteer does before pressing Enter at each calibration prompt: holds the
    servo at its centre, or moves it through its range (lingering at the ends)."""

    def hands(prompt: str) -> str:
        if prompts is not None:
            prompts.append(prompt)
        ident = int(prompt.split()[1])
        centre, low, high = HANDS[ident]
        if "centre" in prompt:
            emu.move_by_hand(ident, centre)
        else:
            for pos in [*np.linspace(centre, low, 15), *np.linspace(low, high, 30), centre]:
                emu.move_by_hand(ident, float(pos))
                time.sleep(0.1 if pos in (low, high) else 0.005)
        return ""

    return hands


def test_feetech_calibration_by_hand_writes_the_description_and_the_servos(tmp_path: Path) -> None:
    puppet = default_puppet(ARM, "feetech")
    with FeetechEmulator([1, 2, 3]) as emu:
        prompts: list[str] = []
        result = calibrate_by_hand(
            puppet, FeetechBus(emu.path), puppeteer(emu, prompts), period=0.002
        )
        for ch in result.channels:
            centre, low, high = HANDS[ch.address]
            assert (ch.neutral, ch.rest) == (centre, centre)
            assert (ch.minimum, ch.maximum) == (low, high)
            servo = emu.servo(ch.address)
            assert servo.get("min_angle_limit") == ch.minimum
            assert servo.get("max_angle_limit") == ch.maximum
            assert servo.get("lock") == 1 and servo.get("torque_enable") == 0
        assert len(prompts) == 6
    path = tmp_path / "arm.puppet.json"
    rig_file = tmp_path / "arm.json"
    from penpuppet.rig import save_rig

    save_rig(ARM, rig_file)
    save_puppet(result, "arm.json", path)
    again, rig = load_puppet(path)
    assert again == result and rig == ARM


def test_a_joint_that_was_not_moved_is_refused() -> None:
    with (
        FeetechEmulator([1, 2, 3]) as emu,
        pytest.raises(CalibrationError, match=r"servo 1 .* moved only from 2048 to 2048"),
    ):
        calibrate_by_hand(default_puppet(ARM, "feetech"), FeetechBus(emu.path), lambda p: "")


def test_pwm_calibration_by_nudging_from_the_command_line(tmp_path: Path) -> None:
    from penpuppet.rig import save_rig

    save_rig(ARM, tmp_path / "arm.json")
    # per channel: the centre (+50), one end (--- -: 160 lower), the other (+++: 150 higher)
    lines = ["++", "", "--", "--", "--", "-", "", "++", "++", "++", ""]
    answer = "\n".join(lines * 3) + "\n"
    import subprocess
    import sys

    result = subprocess.run(
        [
            sys.executable,
            "-m",
            "penpuppet",
            "calibrate",
            str(tmp_path / "arm.json"),
            "--output",
            "pca9685:sim",
            "-o",
            str(tmp_path / "arm.puppet.json"),
        ],
        input=answer,
        capture_output=True,
        text=True,
        check=False,
    )
    assert result.returncode == 0, result.stderr
    puppet, _ = load_puppet(tmp_path / "arm.puppet.json")
    for ch in puppet.channels:
        assert (ch.neutral, ch.minimum, ch.maximum) == (1550.0, 1390.0, 1700.0)
        assert ch.direction == 1
    short = subprocess.run(
        [
            sys.executable,
            "-m",
            "penpuppet",
            "calibrate",
            str(tmp_path / "arm.json"),
            "--output",
            "pca9685:sim",
            "-o",
            str(tmp_path / "short.json"),
        ],
        input="++\n",
        capture_output=True,
        text=True,
        check=False,
    )
    assert short.returncode == 1 and "cut short" in short.stderr
    assert not (tmp_path / "short.json").exists()  # nothing half-written


def test_capture_records_the_puppet_moved_by_hand(tmp_path: Path) -> None:
    show = Show("arm show", ARM)
    puppet = Puppet(
        "feetech", default_puppet(ARM, "feetech").channels[1:], 100.0, {"model": "sts3215"}
    )
    with FeetechEmulator([2, 3], record=True) as emu:
        done_at = [math.inf]

        def hands() -> None:
            # the hand moves once the capture reads (however slowly this machine starts it)
            while not any(pk.code == 0x82 for pk in list(emu.log or ())):
                time.sleep(0.002)
            for pos in np.linspace(2048, 2548, 60):
                emu.move_by_hand(3, float(pos))
                time.sleep(0.004)
            done_at[0] = time.monotonic()

        mover = threading.Thread(target=hands)
        emu.servo(3).regs[40] = 0  # torque already off, so the hand can start at once
        mover.start()
        capture(
            show,
            tmp_path / "cap.json",
            puppet,
            FeetechBus(emu.path),
            running=lambda: time.monotonic() < done_at[0] + 0.15,  # past the last move
            seconds=5.0,
        )
        mover.join()
        assert emu.servo(2).get("torque_enable") == 0
    saved = load_show(tmp_path / "cap.json")
    take = saved.layer("captured").takes[0]
    assert take.channels == ("elbow", "hand") and len(take.samples) > 5
    hand_ch = puppet.channels[1]
    last = math.degrees(float(take.samples.values[-1][1]))
    assert last == pytest.approx(hand_ch.to_drive(2548), abs=0.1)
    first = math.degrees(float(take.samples.values[0][1]))
    assert first == pytest.approx(hand_ch.to_drive(2048), abs=5)
    # and it plays back as an animation of the arm
    end_pose = saved.composer.pose_at(take.end)
    assert math.degrees(end_pose.angles[ARM.index["hand"]]) == pytest.approx(last, abs=1e-4)


def test_capture_needs_a_bus_that_reads_back() -> None:
    result = run_cli("capture", "walk", "--output", "pca9685:sim", "--record", "/tmp/x.json")
    assert result.returncode == 1 and "needs a feetech: output" in result.stderr


def test_play_takes_a_calibrated_puppet_file(tmp_path: Path) -> None:
    show = load_show("walk")
    puppet = default_puppet(show.rig, "pca9685")
    path = tmp_path / "child.puppet.json"
    save_puppet(puppet, "child", path)
    ok = run_cli("play", "walk", "--output", "pca9685:sim", "--puppet", str(path), "--speed", "8")
    assert ok.returncode == 0, ok.stderr
    wrong = run_cli("play", "walk", "--output", "feetech:/dev/null", "--puppet", str(path))
    assert wrong.returncode == 1 and "the puppet is for pca9685" in wrong.stderr
    data = json.loads(path.read_text())
    data["channels"][0]["drive"] = "tail"
    path.write_text(json.dumps(data))
    bad = run_cli("play", "walk", "--output", "pca9685:sim", "--puppet", str(path))
    assert bad.returncode == 1 and "$.channels[0].drive: 'tail' is not a joint" in bad.stderr


def test_a_show_can_name_its_puppet_file_and_ik_can_use_its_limits(tmp_path: Path) -> None:
    show = load_show("walk")
    puppet = default_puppet(show.rig, "pca9685")
    narrow = Puppet(
        puppet.backend,
        tuple(
            c.__class__(**{**c.__dict__, "minimum": c.neutral - 100, "maximum": c.neutral + 100})
            for c in puppet.channels
        ),
        puppet.rate_hz,
        {"oscillator_hz": 25.3e6, "frequency_hz": 60.0},
    )
    save_puppet(narrow, "child", tmp_path / "child.puppet.json")
    data = json.loads((ROOT / "host/penpuppet/show/library/walk.json").read_text())
    data["puppet"] = {"pca9685": "child.puppet.json"}
    (tmp_path / "walk.json").write_text(json.dumps(data))
    from penpuppet.puppet import open_output

    loaded = load_show(tmp_path / "walk.json")
    out = open_output("pca9685:sim", loaded.rig, loaded.puppet)
    try:
        assert out.puppet == narrow
        chip = out.backend.bus.chips[0x40]
        assert chip.regs[0xFE] == round(25.3e6 / (4096 * 60.0)) - 1  # the calibrated oscillator
    finally:
        out.stop()
    assert loaded.puppet["pca9685"] == narrow  # read once, as the show loaded
    save_show(loaded, tmp_path / "again.json")  # the show names the puppet file again
    saved = json.loads((tmp_path / "again.json").read_text())
    assert saved["puppet"] == {"pca9685": "child.puppet.json"}
    data["puppet"] = {"pca9685": "missing.puppet.json"}
    (tmp_path / "walk.json").write_text(json.dumps(data))
    bad = run_cli("check", str(tmp_path / "walk.json"))
    assert (
        bad.returncode == 1 and "$.puppet.pca9685: missing.puppet.json: no such file" in bad.stderr
    )
    # ik within the puppet's range: 100 us of 11.1 us a degree is 9 degrees each way
    free = json.loads(run_cli("ik", "child", "--target", "hand_r=60,20").stdout)
    held = json.loads(
        run_cli(
            "ik",
            "child",
            "--target",
            "hand_r=60,20",
            "--puppet",
            str(tmp_path / "child.puppet.json"),
        ).stdout
    )
    rest = json.loads(run_cli("ik", "child").stdout)["pose"]["angles_deg"]
    for name, deg in held["pose"]["angles_deg"].items():
        if name != "neck":
            assert abs(deg - rest[name]) <= 100 / (2000 / 180) + 1e-6
    assert free["residual"] < held["residual"]


def test_sigterm_leaves_the_servos_safe() -> None:
    import signal
    import subprocess
    import sys

    show = load_show("walk")
    ids = [c.address for c in default_puppet(show.rig, "feetech").channels]
    with FeetechEmulator(ids) as emu:
        proc = subprocess.Popen(
            [
                sys.executable,
                "-m",
                "penpuppet",
                "play",
                "walk",
                "--loop",
                "--output",
                f"feetech:{emu.path}",
            ],
            stdout=subprocess.DEVNULL,
            stderr=subprocess.PIPE,
            text=True,
        )
        try:
            deadline = time.monotonic() + 30
            while time.monotonic() < deadline and emu.servo(1).get("torque_enable") == 0:
                time.sleep(0.02)
            assert emu.servo(1).get("torque_enable") == 1, "the show never started"
            time.sleep(0.3)
        finally:
            proc.send_signal(signal.SIGTERM)
            err = proc.communicate(timeout=10)[1]
        assert proc.returncode == 130 and "Traceback" not in err
        assert all(emu.servo(i).get("torque_enable") == 0 for i in ids)


def test_feetech_calibration_by_hand_goes_on_through_dropped_replies() -> None:
    # a missed read killed the watching thread, and the range came out short (a full-run flake)
    from penpuppet.puppet.errors import OutputError
    from penpuppet.puppet.feetech.sim import Faults

    class Unlucky(FeetechBus):
        """Every seventh position read while the hand moves gets no answer at all (all its
        tries lost)."""

        reads = 0

        def read(self, ident, name):
            import threading

            if name == "present_position" and threading.current_thread().name != "MainThread":
                self.reads += 1
                if self.reads % 7 == 0:
                    raise OutputError(f"servo {ident}: reading {name}: no answer")
            return super().read(ident, name)

    puppet = default_puppet(ARM, "feetech")
    with FeetechEmulator([1, 2, 3], faults=Faults.parse("drop=0.05,seed=3")) as emu:
        bus = Unlucky(emu.path)
        result = calibrate_by_hand(puppet, bus, puppeteer(emu), period=0.002)
    assert bus.reads > 70  # some were lost, and the watching went on
    for ch in result.channels:
        assert (ch.minimum, ch.maximum) == HANDS[ch.address][1:]


def test_a_calibration_starts_from_a_puppet_file_a_show_or_a_rig(tmp_path: Path) -> None:
    from penpuppet.rig import load_rig
    from penpuppet.rig.files import save_rig
    from penpuppet.show.puppets import calibration_source

    path = tmp_path / "mine.puppet.json"
    save_puppet(default_puppet(load_rig("child"), "feetech"), "child", path)
    found = calibration_source(str(path), "feetech")
    assert (found.rig.name, found.rig_ref, found.file) == ("child", "child", str(path))
    assert found.puppet.backend == "feetech"
    assert calibration_source(str(path), "pca9685").puppet.backend == "feetech"  # its own
    show = calibration_source("walk", "pca9685")  # a bundled show: its puppet settings
    assert (show.rig.name, show.rig_ref, show.file) == (
        "child",
        "child",
        "child-pca9685.puppet.json",
    )
    assert show.puppet.backend == "pca9685"
    dog = calibration_source("dog", "feetech")  # a bundled rig: its default puppet
    assert (dog.rig_ref, dog.file) == ("dog", "dog-feetech.puppet.json")
    assert dog.puppet == default_puppet(load_rig("dog"), "feetech")
    save_rig(ARM, tmp_path / "arm.json")
    arm = calibration_source(str(tmp_path / "arm.json"), "feetech")
    assert (arm.rig.name, arm.rig_ref, arm.file) == (
        "arm",
        str(tmp_path / "arm.json"),
        "arm-feetech.puppet.json",
    )
