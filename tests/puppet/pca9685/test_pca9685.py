"""PCA9685: the simulated chip follows the datasheet, and the real back-end drives it right."""

from __future__ import annotations

import math

import numpy as np
import pytest

from conftest import ManualClock, run_cli
from penpuppet.puppet import default_puppet, open_output
from penpuppet.puppet.output import PuppetOutput
from penpuppet.puppet.pca9685 import parse_spec
from penpuppet.puppet.pca9685.driver import PCA9685, PCA9685Backend
from penpuppet.puppet.pca9685.registers import AI, LED0_ON_L, MODE1, PRE_SCALE, prescale_for
from penpuppet.puppet.pca9685.sim import SimBus
from penpuppet.show.files import load_show
from penpuppet.stage.status import describe

COUNT_US = 1e6 / (50.03 * 4096)  # one count at 50 Hz


def test_prescale_and_the_start_up_sequence() -> None:
    assert prescale_for(50) == 121 and prescale_for(1526) == 3
    with pytest.raises(ValueError, match="outside"):
        prescale_for(10)
    bus = SimBus()
    chip = bus.chips[0x40]
    assert chip.asleep  # power-on: asleep, no output
    board = PCA9685(bus, 0x40)
    f = board.configure(50.0, sleep=lambda s: None)
    assert f == pytest.approx(25e6 / (4096 * 122))
    assert chip.regs[PRE_SCALE] == 121 and not chip.asleep and chip.regs[MODE1] & AI
    board.set_pulses(3, [1500.0, 1000.0, 2000.0])
    assert chip.pulse_us(3) == pytest.approx(1500.0, abs=COUNT_US)
    assert chip.pulse_us(4) == pytest.approx(1000.0, abs=COUNT_US)
    assert chip.pulse_us(5) == pytest.approx(2000.0, abs=COUNT_US)
    assert chip.pulse_us(0) == 0.0  # untouched outputs stay full-off
    board.all_off()
    assert all(chip.pulse_us(n) == 0.0 for n in range(16))


def test_the_chip_model_keeps_the_datasheets_rules() -> None:
    bus = SimBus()
    chip = bus.chips[0x40]
    bus.write_byte_data(0x40, MODE1, 0x00)  # awake
    bus.write_byte_data(0x40, PRE_SCALE, 50)
    assert chip.regs[PRE_SCALE] == 0x1E  # prescale only takes while asleep
    bus.write_byte_data(0x40, MODE1, 0x10)
    bus.write_byte_data(0x40, PRE_SCALE, 1)
    assert chip.regs[PRE_SCALE] == 3  # and never below 3
    bus.write_byte_data(0x40, MODE1, 0x00)
    # without auto-increment a block write lands on one register
    bus.write_i2c_block_data(0x40, LED0_ON_L, [1, 2, 3, 4])
    assert list(chip.regs[LED0_ON_L : LED0_ON_L + 4]) == [4, 0, 0, 0x10]
    bus.write_byte_data(0x40, MODE1, AI)
    # with it the pointer rolls over from LED15 to MODE1 and MODE2
    bus.write_i2c_block_data(0x40, LED0_ON_L + 4 * 15, [0, 0, 0x33, 0x01, AI | 1, 0x05])
    assert chip.pulse_counts(15) == 0x133 and chip.regs[0x00] == AI | 1 and chip.regs[0x01] == 5
    # and a MODE1 byte without AI stops the pointer: the rest lands on MODE1 again
    bus.write_i2c_block_data(0x40, LED0_ON_L + 4 * 15, [0, 0, 0x33, 0x01, 0x00, 0x09])
    assert chip.regs[0x00] == 0x09 and chip.regs[0x01] == 5
    bus.write_byte_data(0x40, MODE1, AI)
    # ALL_LED fans out, full-on and full-off bits, full-off winning
    for reg, value in ((0xFA, 0), (0xFB, 0), (0xFC, 100), (0xFD, 0)):
        bus.write_byte_data(0x40, reg, value)
    assert all(chip.pulse_counts(n) == 100 for n in range(16))
    assert bus.read_byte_data(0x40, 0xFC) == 0
    bus.write_byte_data(0x40, LED0_ON_L + 1, 0x10)
    assert chip.pulse_counts(0) == 4096
    bus.write_byte_data(0x40, LED0_ON_L + 3, 0x10)
    assert chip.pulse_counts(0) == 0
    # sleeping with PWM running sets RESTART; outputs stay off until a 1 is written to it
    bus.write_byte_data(0x40, MODE1, AI | 0x10)
    assert chip.regs[MODE1] & 0x80 and chip.pulse_us(5) == 0.0
    bus.write_byte_data(0x40, MODE1, AI)
    assert chip.pulse_us(5) == 0.0
    bus.write_byte_data(0x40, MODE1, AI | 0x80)
    assert chip.pulse_us(5) == pytest.approx(100 * 1e6 / (chip.frequency * 4096))
    with pytest.raises(OSError) as err:
        bus.write_byte_data(0x55, MODE1, 0)
    assert err.value.errno == 121
    with pytest.raises(OSError):
        bus.write_i2c_block_data(0x40, 0x06, list(range(33)))


def test_specs() -> None:
    assert parse_spec("pca9685:1") == ("1", [0x40])
    assert parse_spec("pca9685:sim:0x40,0x41") == ("sim", [0x40, 0x41])
    for bad in ("pca9685", "pca9685:x", "pca9685:1:0x30", "pca9685:1:0x40,0x40", "pca9685:1:zz"):
        with pytest.raises(ValueError):
            parse_spec(bad)


def test_channels_across_two_boards() -> None:
    bus = SimBus()
    backend = PCA9685Backend(bus, [0x40, 0x41], [0, 1, 2, 15, 16, 20])
    backend.open()
    backend.write(np.array([1000.0, 1100.0, 1200.0, 1300.0, 1400.0, 2400.0]))
    a, b = bus.chips[0x40], bus.chips[0x41]
    for chip, n, us in (
        (a, 0, 1000),
        (a, 1, 1100),
        (a, 2, 1200),
        (a, 15, 1300),
        (b, 0, 1400),
        (b, 4, 2400),
    ):
        assert chip.pulse_us(n) == pytest.approx(us, abs=COUNT_US)
    with pytest.raises(ValueError, match=r"0\.\.31"):
        PCA9685Backend(bus, [0x40, 0x41], [32])


def rig_output(show_name: str = "walk"):
    show = load_show(show_name)
    puppet = default_puppet(show.rig, "pca9685")
    bus = SimBus()
    backend = PCA9685Backend(bus, [0x40], [c.address for c in puppet.channels])
    clock = ManualClock()
    out = PuppetOutput(show.rig, puppet, backend, clock=clock, threaded=False).start()
    return show, puppet, bus.chips[0x40], out, clock


def test_the_walk_reaches_the_servos_within_limits_and_in_step() -> None:
    show, puppet, chip, out, clock = rig_output()
    dt = out.period
    # soft start from rest toward the first pose, then the show at 50 Hz
    for k in range(int(show.duration / dt) + 1):
        clock.now = k * dt
        out.send(show.composer.pose_at(clock.now), clock.now)
        cmd = out.tick(clock.now)
        for n, ch in enumerate(puppet.channels):
            us = chip.pulse_us(ch.address)
            assert us == pytest.approx(cmd[n], abs=COUNT_US)
            assert ch.minimum - COUNT_US <= us <= ch.maximum + COUNT_US
    # after the soft start, the servos follow the animation where its speed allows
    want = np.clip(
        puppet.units_for(show.rig, show.composer.pose_at(clock.now)), puppet.minimum, puppet.maximum
    )
    for _ in range(100):  # hold the last pose for two seconds
        clock.now += dt
        out.send(show.composer.pose_at(show.duration), clock.now)
        out.tick(clock.now)
    got = np.array([chip.pulse_us(ch.address) for ch in puppet.channels])
    assert got == pytest.approx(want, abs=COUNT_US)
    out.stop()
    assert all(chip.pulse_us(n) == 0.0 for n in range(16))  # safe: every output full-off
    with pytest.raises(RuntimeError, match="stopped"):
        out.send(show.rig.rest)


def test_lost_input_goes_to_rest_and_a_bad_pose_is_ignored() -> None:
    show, puppet, chip, out, clock = rig_output()
    pose = show.composer.pose_at(1.0)
    for k in range(150):
        clock.now = k * out.period
        if k < 20:
            out.send(pose, clock.now)
        out.tick(clock.now)
    rest = np.array([chip.pulse_us(c.address) for c in puppet.channels])
    assert rest == pytest.approx(puppet.rest, abs=COUNT_US)
    from penpuppet.rig import Pose

    bad = Pose(np.full(pose.values.size, math.nan))
    out.send(bad, clock.now)
    assert out.rejected == 1


def test_a_bus_error_mid_show_loses_the_output_then_it_comes_back_softly() -> None:
    show, puppet, chip, out, clock = rig_output()
    lines: list[str] = []
    out.report = lines.append
    bus = out.backend.bus
    pose = show.composer.pose_at(0.5)
    for _ in range(100):
        clock.now += out.period
        out.send(pose, clock.now)
        out.tick(clock.now)
    before = out.last_command.copy()
    bus.fail_next = 1  # the next write fails; the safe state that follows gets through
    clock.now += out.period
    out.send(pose, clock.now)
    out.tick(clock.now)
    assert out.lost_since is not None and "injected bus error" in describe(out.figures())
    assert lines == ["pca9685: output lost: [Errno 5] injected bus error; reconnecting"]
    assert all(chip.pulse_us(n) == 0.0 for n in range(16))  # limp while lost
    bus.closed = False  # (the simulated bus: the same chips, reachable again)
    ticks = 0
    while out.lost_since is not None and ticks < 100:  # after RECONNECT_S, it reconnects
        clock.now += out.period
        out.send(pose, clock.now)
        out.tick(clock.now)
        ticks += 1
    assert 20 <= ticks <= 30 and out.recoveries == 1 and "reconnected" in lines[-1]
    assert "recovered 1x" in describe(out.figures())
    # the first pulses again: from where the last command left the servos, standing still
    got = np.array([chip.pulse_us(c.address) for c in puppet.channels])
    assert got == pytest.approx(before, abs=2 * COUNT_US)
    out.stop()
    assert out.lost is None


def test_the_command_line_plays_to_the_simulated_board() -> None:
    result = run_cli("play", "walk", "--output", "pca9685:sim", "--speed", "8")
    assert result.returncode == 0, result.stderr
    assert "; pca9685 " in result.stderr and "12 channels, no faults" in result.stderr
    missing = run_cli("play", "walk", "--output", "pca9685:97")
    assert missing.returncode == 1 and "no I2C bus /dev/i2c-97" in missing.stderr
    assert "Traceback" not in missing.stderr
    bad = run_cli("play", "walk", "--output", "pca9685:sim:0x30")
    assert bad.returncode == 1 and "0x40..0x7F" in bad.stderr


# -- the frequency must leave room for every pulse (issue 12) -------------------------------------


def test_a_frequency_without_room_for_the_longest_pulse_is_refused_at_load_and_open(
    tmp_path,
) -> None:
    from penpuppet.fileio import FormatError
    from penpuppet.puppet.errors import OutputError
    from penpuppet.puppet.files import puppet_from_dict, puppet_to_dict, save_puppet
    from penpuppet.puppet.model import Puppet

    show = load_show("walk")
    base = default_puppet(show.rig, "pca9685")
    data = puppet_to_dict(base)
    for hz, reason in (
        (1000, "1000 Hz is not a servo frequency"),
        (24, "24 Hz is not a servo frequency"),
        (400, r"400 Hz leaves a 2500 us period, too short for the longest pulse \(2400 us\)"),
    ):
        with pytest.raises(FormatError, match=reason) as e:
            puppet_from_dict(show.rig, "pca9685", {**data, "frequency_hz": hz})
        assert e.value.problems[0].where == "$.frequency_hz"
    assert (
        puppet_from_dict(show.rig, "pca9685", {**data, "frequency_hz": 333}).options["frequency_hz"]
        == 333
    )
    # a channel whose pulse is longer than 50 Hz's period is refused even without a frequency
    long = {**data, "channels": [{**data["channels"][0], "maximum": 19800.0}]}
    with pytest.raises(FormatError, match="at most 49 Hz"):
        puppet_from_dict(show.rig, "pca9685", {**long, "frequency_hz": 50})
    # built in code, past the loader: the back-end refuses at open, before driving anything
    fast = Puppet("pca9685", base.channels, base.rate_hz, {"frequency_hz": 1000.0})
    save_puppet(fast, "child", tmp_path / "p.json")  # the saver writes; the loader refuses
    with pytest.raises(OutputError, match="pca9685: 1000 Hz is not a servo frequency"):
        open_output("pca9685:sim", show.rig, puppet=fast)
    bus = SimBus()
    backend = PCA9685Backend(bus, [0x40], [0], frequency=300.0, longest_us=3000.0)
    with pytest.raises(OutputError, match="at most 286 Hz"):
        backend.open()
    assert all(bus.chips[0x40].pulse_us(n) == 0.0 for n in range(16))
    result = run_cli(
        "play", "walk", "--output", "pca9685:sim", "--puppet", str(tmp_path / "p.json")
    )
    assert result.returncode == 1 and "1000 Hz is not a servo frequency" in result.stderr
    assert "Traceback" not in result.stderr


def test_a_pulse_that_does_not_fit_the_period_is_never_saturated() -> None:
    bus = SimBus()
    board = PCA9685(bus, 0x40)
    board.configure(300.0, sleep=lambda s: None)
    board.set_pulses(0, [2400.0])
    with pytest.raises(ValueError, match="does not fit"):
        board.set_pulses(1, [3200.0])  # 96 % of the period: refused, not clipped to 4095
    assert bus.chips[0x40].pulse_us(1) == 0.0


def test_a_new_run_starts_from_the_pulse_the_board_last_drove_not_from_rest() -> None:
    show = load_show("walk")
    puppet = default_puppet(show.rig, "pca9685")
    bus = SimBus()
    chip = bus.chips[0x40]
    addresses = [c.address for c in puppet.channels]
    clock = ManualClock()

    def run() -> PuppetOutput:  # the bus opened anew each time, as a new process would
        backend = PCA9685Backend(SimBus(chips=bus.chips), [0x40], addresses)
        return PuppetOutput(show.rig, puppet, backend, clock=clock, threaded=False).start()

    out = run()
    assert np.isnan(out.backend.read_present()).all()  # fresh from power-on: from rest
    pose = show.composer.pose_at(0.7)
    for _ in range(200):
        clock.now += out.period
        out.send(pose, clock.now)
        out.tick(clock.now)
    last = out.last_command.copy()
    assert np.abs(last - puppet.rest).max() > 100  # far from rest when stopped
    out.stop()
    assert all(chip.pulse_us(n) == 0.0 for n in range(16))  # limp
    again = run()  # STOP, then connect again: from where the servos were left
    assert again.backend.read_present() == pytest.approx(last, abs=COUNT_US)
    first = again.tick(clock.now + again.period)
    assert np.abs(first - last).max() <= COUNT_US  # standing still where it stopped
    again.stop()
