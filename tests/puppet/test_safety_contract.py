"""The safety contract across every back-end, on what each one really sent (issue 12).

Random puppets and calibrations, devices starting anywhere (servos in and out of range, boards
that last drove anything), random targets (jumps, far outside, NaN), random STOPs (then a new
connection, perhaps after a hand moved a servo), lost inputs, lost outputs and their reconnections
(Feetech silent, PCA9685 bus errors mid-frame, the link's firmware frozen, the network refusing
sACN and Art-Net frames) and a host quiet past the firmware's failsafe: every command decoded
from the device's own wire (the Feetech emulator's packet log, the PCA9685's bus writes replayed
into chips of our own, the link's frames to the firmware, the DMX frames their loopback twins
took) and checked by ``puppet.contract``.
"""

from __future__ import annotations

import math
import random

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from penpuppet.puppet import scenario
from penpuppet.puppet.contract import ContractChecker
from penpuppet.puppet.dmx.slots import UniverseMap
from penpuppet.puppet.link import firmware
from penpuppet.puppet.model import Channel, Puppet
from penpuppet.puppet.output import PuppetOutput
from penpuppet.puppet.sacn.driver import SacnBackend
from penpuppet.puppet.safety import Safety
from penpuppet.puppet.scenario.drive import Clock, pose_for

pytest.importorskip("scservo_sdk")

runs = given(seed=st.integers(0, 2**32 - 1), frames=st.integers(20, 160))


@pytest.fixture(scope="module")
def link_port():
    if not firmware.available():
        pytest.skip("the firmware sources are not here")
    with scenario.link_firmware() as path:
        yield path


def contract_holds(result: scenario.Result) -> None:
    assert result.commands > 0
    assert result.violations == [], [str(v) for v in result.violations[:5]]


@settings(max_examples=20, deadline=None)
@runs
def test_sim_takes_every_finite_pose_and_nothing_after_stop(seed: int, frames: int) -> None:
    contract_holds(scenario.run("sim", seed, frames))


@settings(max_examples=40, deadline=None)
@runs
def test_pca9685_pulses_keep_the_contract(seed: int, frames: int) -> None:
    contract_holds(scenario.run("pca9685", seed, frames))


@settings(max_examples=20, deadline=None)
@runs
def test_feetech_goals_keep_the_contract_through_the_official_sdk(seed: int, frames: int) -> None:
    contract_holds(scenario.run("feetech", seed, frames))


@settings(max_examples=20, deadline=None)
@runs
def test_link_targets_keep_the_contract(link_port: str, seed: int, frames: int) -> None:
    contract_holds(scenario.run("link", seed, frames, link_port))


@settings(max_examples=15, deadline=None)
@runs
def test_sacn_frames_keep_the_contract(seed: int, frames: int) -> None:
    contract_holds(scenario.run("sacn", seed, frames))


@settings(max_examples=15, deadline=None)
@runs
def test_artnet_frames_keep_the_contract(seed: int, frames: int) -> None:
    contract_holds(scenario.run("artnet", seed, frames))


def test_dmx_runs_lose_the_network_and_come_back_within_the_contract() -> None:
    for kind in ("sacn", "artnet"):
        results = [scenario.run(kind, seed, 300) for seed in range(4)]
        for r in results:
            contract_holds(r)
        said = [e for r in results for e in r.events]
        assert any("output lost: cannot send to 127.0.0.1" in e for e in said), kind
        assert any(f"{kind}: reconnected after" in e for e in said), kind


def test_a_channel_braking_at_a_fractional_limit_rounds_and_is_not_clamped_as_well() -> None:
    """Found by the benchmark's many seeds (sACN and Art-Net alike): a channel braking into a
    maximum of 56683.84 was rounded one frame (56630.5 -> 56631) and clamped by the slot
    encoder the next (56683.84 -> 56683), a change of step 2.2 values beyond the contract's.
    The safety layer now works inside the whole values the device takes (its ``unit``): here
    what the encoder makes of each step, for random fractional limits, run to either end and
    braked there (a unit of 0, the old way, fails a few in a hundred)."""
    rng = random.Random(3)
    for _ in range(300):
        lo = rng.uniform(0, 30000)
        hi = round(rng.uniform(lo + 6000, 65535), 2)
        speed, accel = rng.uniform(0.05, 1.5) * 65535, rng.uniform(0.3, 12) * 65535
        ch = Channel(1, "j", lo, 1.0, round(lo, 2), hi, speed, accel, lo)
        puppet = Puppet("sacn", (ch,), 44.0, {"bits": 16})
        safety = Safety.for_puppet(puppet, 1 / 44, soft_start=1.0, unit=SacnBackend.unit)
        encoder = UniverseMap([1], 16, puppet.minimum.tolist(), puppet.maximum.tolist())
        checker = ContractChecker.for_puppet(puppet, 1 / 44, 1.0)
        safety.start(np.array([ch.minimum]))
        checker.begin(encoder.values(safety.position).astype(float))
        for k in range(400):
            target = np.array([hi + 1000.0 if (k // 100) % 2 == 0 else lo - 1000.0])
            checker.command(encoder.values(safety.step(target)).astype(float))
        assert checker.violations == [], (ch, [str(v) for v in checker.violations[:3]])


def test_a_whole_unit_device_gets_the_whole_units_inside_its_calibration() -> None:
    def channel(lo: float, hi: float) -> Channel:
        return Channel(1, "j", 0.0, 1.0, lo, hi, 100.0, 1000.0, (lo + hi) / 2, 0.0, 1)

    puppet = Puppet("sacn", (channel(10.2, 99.8), channel(10.0, 20.0), channel(5.1, 5.9)), 44.0)
    whole = Safety.for_puppet(puppet, 0.02, unit=1.0)
    assert whole.lo.tolist() == [11.0, 10.0, 5.1]  # a range narrower than a unit is kept
    assert whole.hi.tolist() == [99.0, 20.0, 5.9]
    half = Safety.for_puppet(puppet, 0.02, unit=0.5)
    assert half.lo.tolist()[:2] == [10.5, 10.0] and half.hi.tolist()[:2] == [99.5, 20.0]
    assert Safety.for_puppet(puppet, 0.02).hi.tolist() == [99.8, 20.0, 5.9]


def test_the_checks_find_a_safety_layer_that_only_clamps(monkeypatch, link_port: str) -> None:
    # with the speed and acceleration limits gone, every back-end's wire shows it
    def clamp_only(self: Safety, target: np.ndarray) -> np.ndarray:
        t = np.where(np.isfinite(target), target, self.position)
        self.position = np.clip(t, self.lo, self.hi)
        return self.position.copy()

    monkeypatch.setattr(Safety, "step", clamp_only)
    for kind in ("pca9685", "feetech", "link", "sacn", "artnet"):
        found = [
            v for seed in range(3) for v in scenario.run(kind, seed, 120, link_port).violations
        ]
        assert any("a step of" in v.what for v in found), kind


def test_the_checks_find_commands_outside_the_range(monkeypatch, link_port: str) -> None:
    original = Safety.step

    def unclamped(self: Safety, target: np.ndarray) -> np.ndarray:
        out = original(self, target)
        return out + 0.2 * (self.hi - self.lo)  # a calibration applied wrongly

    monkeypatch.setattr(Safety, "step", unclamped)
    for kind in ("pca9685", "link"):  # (the Feetech back-end clamps goals itself as well)
        runs = [scenario.run(kind, seed, 60, link_port) for seed in range(3)]
        found = [v for r in runs for v in r.violations]
        assert any("outside the range" in v.what for v in found), kind


def test_feetech_runs_lose_the_bus_and_come_back_within_the_contract() -> None:
    # the random runs' outages: every servo silent for a while, the output lost, reconnected
    results = [scenario.run("feetech", seed, 160) for seed in range(4)]
    assert any("output lost" in e for r in results for e in r.events)
    assert any("reconnected after" in e for r in results for e in r.events)
    for r in results:
        contract_holds(r)


def resume_at_the_old_speed(monkeypatch) -> None:
    """A broken reconnection: the safety layer keeps the position and speed it had when the
    output was lost, as if nothing had happened, instead of standing still where the device is
    (and the loop's own guard, a late frame moving off from standing, is gone too)."""
    from penpuppet.puppet import output

    monkeypatch.setattr(output, "STALL_PERIODS", math.inf)
    original = PuppetOutput._reconnect

    def stale(self: PuppetOutput, now: float) -> bool:
        s = self.safety
        kept = s.position.copy(), s.velocity.copy(), s._scale
        back = original(self, now)
        if back:
            s.position, s.velocity, s._scale = kept
        return back

    monkeypatch.setattr(PuppetOutput, "_reconnect", stale)


def test_the_checks_find_a_reconnection_at_the_old_speed_feetech(monkeypatch) -> None:
    # every outage begins while a channel moves fast (at a standstill a stale speed is none)
    resume_at_the_old_speed(monkeypatch)
    results = [scenario.run("feetech", seed, 400, at_speed=1.0) for seed in range(4)]
    assert any("reconnected after" in e for r in results for e in r.events)
    found = [v for r in results for v in r.violations]
    assert any("the step changed by" in v.what or "a step of" in v.what for v in found)


def test_pca9685_runs_lose_the_bus_and_come_back_within_the_contract() -> None:
    # the random runs' outages: the I2C bus failing for a while (perhaps in the middle of a
    # frame's writes, so some outputs took the frame and others not), then answering again
    results = [scenario.run("pca9685", seed, 400) for seed in range(4)]
    assert any("output lost" in e for r in results for e in r.events)
    assert any("reconnected after" in e for r in results for e in r.events)
    for r in results:
        contract_holds(r)


def test_the_checks_find_a_reconnection_at_the_old_speed_pca9685(monkeypatch) -> None:
    resume_at_the_old_speed(monkeypatch)
    results = [scenario.run("pca9685", seed, 400, at_speed=1.0) for seed in range(4)]
    assert any("reconnected after" in e for r in results for e in r.events)
    found = [v for r in results for v in r.violations]
    assert any("the step changed by" in v.what or "a step of" in v.what for v in found)


def test_a_pca9685_lost_mid_frame_reconnects_from_each_boards_own_pulse() -> None:
    # Two bugs the random runs found: a lost PCA9685 closed its bus for good (no reconnection
    # ever succeeded), and the reconnection resumed from the last *whole* command, while a bus
    # error in the middle of a frame had left some outputs a step further on.
    import errno

    from penpuppet.puppet.model import Channel, Puppet
    from penpuppet.puppet.pca9685.driver import PCA9685Backend
    from penpuppet.puppet.pca9685.sim import SimBus
    from penpuppet.rig import load_rig

    class Failing(SimBus):
        passing: int | None = None  # transactions still let through before failing

        def _chip(self, addr: int):  # a SimChip
            if self.passing is not None and not self.closed:
                if self.passing <= 0:
                    raise OSError(errno.EIO, "injected: the I2C bus fails")
                self.passing -= 1
            return super()._chip(addr)

    rig = load_rig("child")
    joints = [j for j in rig.joint_names if j != rig.root][:2]
    channels = tuple(  # output 0 of each of two boards: a frame is two block writes
        Channel(16 * n, j, 1500.0, 10.0, 1000.0, 2000.0, 2000.0, 5000.0, 1500.0)
        for n, j in enumerate(joints)
    )
    puppet = Puppet("pca9685", channels, 50.0)
    bus = Failing([0x40, 0x41])
    clock = Clock()
    backend = PCA9685Backend(bus, [0x40, 0x41], [0, 16])
    out = PuppetOutput(
        rig, puppet, backend, clock=clock, threaded=False, report=lambda line: None
    ).start()
    pose = pose_for(rig, puppet, np.array([1900.0, 1900.0]))

    def tick() -> None:
        clock.now += out.period
        out.send(pose, clock.now)
        out.tick(clock.now)

    for _ in range(12):  # both channels on their way up, at the soft start's speed
        tick()
    assert np.all(out.safety.velocity > 0.2 * out.safety.vmax)
    bus.passing = 1  # the next frame reaches the first board only
    tick()
    assert out.lost_since is not None
    bus.passing = None  # the bus answers again
    board = np.array([bus.chips[0x40].pulse_us(0), bus.chips[0x41].pulse_us(0)])
    while out.lost_since is not None and clock.now < 5.0:
        tick()
    assert out.recoveries == 1, out.reported
    # the first command: from where each board stood, within one frame's acceleration
    step = out.safety.amax * out.period**2
    assert np.all(np.abs(out.last_command - board) <= step + 1e-6), (out.last_command, board)
    out.stop()


def test_link_runs_freeze_go_quiet_and_come_back_within_the_contract(link_port: str) -> None:
    # the firmware frozen (SIGSTOP) until the driver finds it, then going on: reconnected and
    # configured again; the host quiet past the firmware's failsafe (it relaxes), then resuming
    results = [scenario.run("link", seed, 300, link_port) for seed in range(3)]
    events = [e for r in results for e in r.events]
    assert any("output lost" in e for e in events) and any("reconnected after" in e for e in events)
    assert "quiet" in events
    for r in results:
        contract_holds(r)


def test_the_checks_find_a_reconnection_at_the_old_speed_link(monkeypatch, link_port) -> None:
    resume_at_the_old_speed(monkeypatch)
    results = [scenario.run("link", seed, 300, link_port, at_speed=1.0) for seed in range(3)]
    assert any("reconnected after" in e for r in results for e in r.events)
    found = [v for r in results for v in r.violations]
    assert any("the step changed by" in v.what or "a step of" in v.what for v in found)


def test_after_a_stalled_loop_the_channels_move_off_from_standing() -> None:
    # a bug the link runs found: a loop that stalled past the firmware's failsafe went on at
    # the speed it had, while the servos had stood still (relaxed) meanwhile
    from penpuppet.puppet.model import Channel, Puppet
    from penpuppet.puppet.pca9685.driver import PCA9685Backend
    from penpuppet.puppet.pca9685.sim import SimBus
    from penpuppet.rig import load_rig

    rig = load_rig("child")
    joint = next(j for j in rig.joint_names if j != rig.root)
    puppet = Puppet(
        "pca9685", (Channel(0, joint, 1500.0, 10.0, 1000.0, 2000.0, 2000.0, 5000.0, 1500.0),), 50.0
    )
    clock = Clock()
    out = PuppetOutput(
        rig, puppet, PCA9685Backend(SimBus(), [0x40], [0]), clock=clock, threaded=False
    ).start()
    pose = pose_for(rig, puppet, np.array([1900.0]))
    for stall in [0.0] * 12 + [0.6]:
        clock.now += out.period + stall
        last = out.last_command.copy()
        out.send(pose, clock.now)
        out.tick(clock.now)
    assert abs(out.last_command[0] - last[0]) <= out.safety.amax[0] * out.period**2 + 1e-9
    out.stop()


def test_the_checker_knows_where_each_channel_stands() -> None:
    one = np.array([1.0, 1.0])
    checker = ContractChecker([0, 1], 0 * one, 100 * one, 1000 * one, 1e6 * one, 50 * one, 0.01, 1)
    assert checker.position.tolist() == [50.0, 50.0]  # not begun: at rest
    checker.begin(np.array([20.0, 30.0]))
    checker.command(np.array([25.0, 30.0]))
    assert checker.position.tolist() == [25.0, 30.0] and not checker.violations
    checker.position[0] = 99.0  # a copy: the checker's own is untouched
    assert checker.position.tolist() == [25.0, 30.0]
