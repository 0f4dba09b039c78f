"""The safety layer: whatever the poses, every command is finite, within limits and slew."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from penpuppet.puppet import default_puppet
from penpuppet.puppet.model import attach, joint_limits
from penpuppet.puppet.safety import Safety
from penpuppet.rig import load_rig, solve_ik
from penpuppet.rig.kinematics import joint_positions

wild = st.one_of(
    st.floats(allow_nan=True, allow_infinity=True),
    st.floats(-1e4, 1e4),
    st.sampled_from([math.nan, math.inf, -math.inf, 0.0, 1e300]),
)


@st.composite
def channels(draw: st.DrawFn) -> tuple[Safety, int]:
    n = draw(st.integers(1, 6))
    lo = np.array([draw(st.floats(-3000, 2000)) for _ in range(n)])
    hi = lo + np.array([draw(st.floats(1.0, 3000)) for _ in range(n)])
    vmax = np.array([draw(st.floats(1.0, 5000)) for _ in range(n)])
    amax = np.array([draw(st.floats(1.0, 50000)) for _ in range(n)])
    rest = np.array([draw(st.floats(-5000, 5000)) for _ in range(n)])
    dt = draw(st.sampled_from([0.01, 0.02, 1 / 60]))
    return Safety(lo, hi, vmax, amax, rest, dt), n


@given(channels(), st.data())
def test_every_command_is_within_limits_speed_and_acceleration(setup, data) -> None:
    safety, n = setup
    present = data.draw(st.one_of(st.none(), st.lists(wild, min_size=n, max_size=n)))
    last = safety.start(None if present is None else np.array(present))
    assert np.isfinite(last).all() and (safety.lo <= last).all() and (last <= safety.hi).all()
    velocity = np.zeros(n)
    dt = safety.dt
    for _ in range(data.draw(st.integers(1, 60))):
        target = np.array(data.draw(st.lists(wild, min_size=n, max_size=n)))
        for _ in range(data.draw(st.integers(1, 5))):  # a pose may be held for a few frames
            cmd = safety.step(target)
            assert np.isfinite(cmd).all()
            assert (safety.lo <= cmd).all() and (cmd <= safety.hi).all()
            v = (cmd - last) / dt
            assert (np.abs(v) <= safety.vmax * (1 + 1e-9) + 1e-9).all()
            assert (np.abs(v - velocity) <= safety.amax * dt * (1 + 1e-9) + 1e-6).all()
            last, velocity = cmd, v


def test_it_arrives_without_overshoot_and_starts_softly() -> None:
    s = Safety(
        np.array([500.0]),
        np.array([2500.0]),
        np.array([1000.0]),
        np.array([5000.0]),
        np.array([1500.0]),
        0.02,
        soft_start=0.25,
    )
    s.start(np.array([1000.0]))
    cmds = [s.step(np.array([2000.0]))[0] for _ in range(400)]
    assert max(cmds) <= 2000.0 + 1e-9  # no overshoot
    assert cmds[-1] == pytest.approx(2000.0)
    steps = np.diff([1000.0, *cmds])
    assert steps.max() <= 0.25 * 1000.0 * 0.02 + 1e-9  # soft start: a quarter of the speed
    assert not s.soft  # arrived: full speed from now on
    back = [s.step(np.array([1000.0]))[0] for _ in range(200)]
    assert np.diff([cmds[-1], *back]).min() < -0.25 * 1000.0 * 0.02  # faster than the soft start


def test_the_soft_start_ends_for_each_channel_on_its_own_and_never_lasts_a_show() -> None:
    """One channel arriving goes to full speed while the other is still on its way; a channel
    chasing a target that moves faster than the soft speed is soft for a bounded time only
    (its first distance at soft speed, and a second), not for the whole show."""
    s = Safety(
        np.array([500.0, 500.0]),
        np.array([2500.0, 2500.0]),
        np.array([1000.0, 1000.0]),
        np.array([5000.0, 5000.0]),
        np.array([1500.0, 1500.0]),
        0.02,
        soft_start=0.25,
    )
    s.start(np.array([1500.0, 1000.0]))
    for _ in range(20):  # channel 0 is there; channel 1 has 1000 to go
        s.step(np.array([1500.0, 2000.0]))
    assert s._scale.tolist() == [1.0, 0.25]
    s.start(np.array([1500.0, 1000.0]))
    soft_for = 0
    for k in range(400):  # a sweep from 1500 at 600 units/s, above the soft 250: never caught
        s.step(np.array([1500.0, min(1500.0 + 600.0 * 0.02 * k, 2400.0)]))
        soft_for += bool(s.soft)
    assert not s.soft and s.position[1] == pytest.approx(2400.0)
    assert abs(soft_for - (500.0 / 250.0 + 1.0) / 0.02) <= 1  # 500 to go softly, and 1 s


def test_a_non_finite_target_holds_the_channel() -> None:
    s = Safety(
        np.zeros(2), np.full(2, 100.0), np.full(2, 50.0), np.full(2, 500.0), np.full(2, 50.0), 0.02
    )
    s.start()
    here = s.step(np.array([50.0, 50.0]))
    assert s.step(np.array([math.nan, math.inf])) == pytest.approx(here)


def test_the_puppets_limits_become_the_rigs_ik_limits() -> None:
    rig = load_rig("child")
    puppet = default_puppet(rig, "pca9685")
    limits = joint_limits(puppet)
    rest_deg = math.degrees(rig.rest_angles[rig.index["elbow_r"]])
    lo, hi = limits["elbow_r"]
    assert lo < rest_deg < hi and hi - lo == pytest.approx(1800.0 / (2000.0 / 180.0))
    attached = attach(rig, puppet)
    hand = joint_positions(rig, rig.rest)["hand_r"]
    # ask for a pose the servos cannot make: the arm swung right round
    pose = solve_ik(attached, attached.rest, {"hand_r": (hand[0] + 60, hand[1] + 120)}).pose
    for j, lim in enumerate(attached.limits):
        if lim is not None:
            assert lim[0] - 1e-9 <= pose.angles[j] <= lim[1] + 1e-9
    units = puppet.units_for(attached, pose)
    assert (units >= puppet.minimum - 1e-6).all() and (units <= puppet.maximum + 1e-6).all()


def test_the_walk_through_its_puppet_leaves_the_soft_start() -> None:
    """The bundled walk's hands swing faster than a quarter of their speed limit: the soft
    start once ended only when every channel sat on its target at once, so the whole walk
    played at a quarter speed. It ends within its bound now."""
    from penpuppet.puppet.files import puppet_for
    from penpuppet.show.files import load_show

    show = load_show("walk")
    puppet = puppet_for(show.rig, "link", show.puppet)
    s = Safety.for_puppet(puppet, 0.02)
    s.start()
    wanted = [puppet.units_for(show.rig, show.composer.pose_at(k * 0.02)) for k in range(200)]
    first = np.abs(np.clip(wanted[0], s.lo, s.hi) - s.rest)
    bound = int(np.max(first / (s.vmax * s.soft_start)) / 0.02 + 1.0 / 0.02) + 1
    for k, w in enumerate(wanted):
        s.step(w)
        if k >= bound:
            assert not s.soft, k


def test_holding_before_the_first_pose_keeps_the_soft_start_for_the_first_move() -> None:
    """An output that ticks before its first pose holds where it stands: that is no move, and
    the soft start is kept for the first one (a hold used to end it at once: arrived)."""
    s = Safety(np.zeros(2), np.full(2, 1000.0), np.full(2, 100.0), np.full(2, 1e5),
               np.full(2, 500.0), 0.01, 0.25)  # fmt: skip
    for _ in range(300):  # three seconds of holding, past the soft start's grace
        assert np.array_equal(s.step(s.position.copy()), np.full(2, 500.0))
    assert s.soft
    before = s.position.copy()
    for _ in range(20):
        s.step(np.array([900.0, 100.0]))
    assert np.all(np.abs(s.position - before) <= 20 * 0.25 * 100.0 * 0.01 + 1e-9)  # soft speed
