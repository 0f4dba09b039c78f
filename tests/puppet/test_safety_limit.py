"""The limiter's C step (``puppet/limit.c``) against a numpy transcription of the contract that
``safety.py`` documents: the same commands, bit for bit, whatever the limits, the start and the
targets (NaN, infinities, far outside the range, reversing every step), soft start included."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from penpuppet.puppet import _limit
from penpuppet.puppet.safety import ARRIVED, SOFT_GRACE, Safety


class Reference:
    """The safety layer as the numpy it was first written in (the contract, spelled out)."""

    def __init__(self, s: Safety) -> None:
        self.lo, self.hi, self.vmax, self.amax, self.dt = s.lo, s.hi, s.vmax, s.amax, s.dt
        self.position = s.position.copy()
        self.velocity = s.velocity.copy()
        self.scale = s._scale.copy()
        self.soft_start = s.soft_start
        self.soft = s.soft
        self.soft_steps: np.ndarray | None = None

    def step(self, target: np.ndarray) -> np.ndarray:
        dt = self.dt
        t = np.asarray(target, dtype=np.float64).copy()
        bad = ~np.isfinite(t)
        t[bad] = self.position[bad]
        t = np.clip(t, self.lo, self.hi)
        err = t - self.position
        moves = np.any(np.abs(err) > ARRIVED * (self.hi - self.lo))
        if self.soft_steps is None and self.soft and moves:
            self.soft_steps = np.ceil(
                (np.abs(err) / (self.vmax * self.soft_start) + SOFT_GRACE) / dt
            )
        vmax = self.vmax * self.scale
        a = self.amax
        dv = a * dt
        steps = np.abs(err) / (dv * dt)
        n = np.floor((np.sqrt(1.0 + 8.0 * steps) - 1.0) / 2.0)
        f = np.clip((steps - n * (n + 1.0) / 2.0) / (n + 1.0), 0.0, 1.0 - 1e-12)
        brake = (n + f) * dv
        want = np.clip(err / dt, -vmax, vmax)
        want = np.clip(want, -brake, brake)
        v = np.clip(want, self.velocity - dv, self.velocity + dv)
        v = np.clip(v, -vmax, vmax)
        new = np.clip(self.position + v * dt, self.lo, self.hi)
        self.velocity = (new - self.position) / dt
        self.position = new
        if self.soft and self.soft_steps is not None:
            self.soft_steps -= 1
            done = (np.abs(t - new) <= ARRIVED * (self.hi - self.lo)) | (self.soft_steps <= 0)
            self.scale[done] = 1.0
            self.soft = bool(np.any(self.scale < 1.0))
        return new.copy()


wild = st.one_of(
    st.floats(allow_nan=True, allow_infinity=True),
    st.floats(-1e4, 1e4),
    st.sampled_from([math.nan, math.inf, -math.inf, 0.0, 1e300, -1e300]),
)


@st.composite
def limiter(draw: st.DrawFn) -> Safety:
    n = draw(st.integers(1, 12))
    lo = np.array([draw(st.floats(-3000, 2000)) for _ in range(n)])
    hi = lo + np.array([draw(st.floats(1.0, 3000)) for _ in range(n)])
    vmax = np.array([draw(st.floats(0.5, 5000)) for _ in range(n)])
    amax = np.array([draw(st.floats(0.5, 50000)) for _ in range(n)])
    rest = np.array([draw(st.floats(-5000, 5000)) for _ in range(n)])
    dt = draw(st.sampled_from([0.005, 0.01, 0.02, 1 / 60, 1 / 44]))
    soft = draw(st.sampled_from([0.25, 0.5, 1.0]))
    return Safety(lo, hi, vmax, amax, rest, dt, soft)


@settings(max_examples=300)
@given(limiter(), st.data())
def test_the_c_step_is_the_contract_bit_for_bit(safety: Safety, data: st.DataObject) -> None:
    n = safety.lo.size
    present = data.draw(st.one_of(st.none(), st.lists(wild, min_size=n, max_size=n)))
    safety.start(None if present is None else np.array(present))
    ref = Reference(safety)
    sticky = data.draw(st.lists(wild, min_size=n, max_size=n))
    for k in range(data.draw(st.integers(1, 60))):
        # a target held for a while (soft start arrives) or a new wild one every step
        if data.draw(st.booleans()):
            sticky = data.draw(st.lists(wild, min_size=n, max_size=n))
        target = np.array(sticky)
        got, want = safety.step(target), ref.step(target)
        assert np.array_equal(got, want), (k, got, want)
        assert np.array_equal(safety.velocity, ref.velocity)
        assert safety.soft == ref.soft


def test_a_target_of_the_wrong_length_is_refused() -> None:
    s = Safety(np.zeros(3), np.ones(3), np.ones(3), np.ones(3), np.zeros(3), 0.01)
    with pytest.raises(ValueError, match="expected 3 targets"):
        s.step(np.zeros(4))


def test_the_binding_checks_its_buffers() -> None:
    a = np.zeros(3)
    with pytest.raises(ValueError, match="velocity: expected 3"):
        _limit.step(0.01, a, a + 1, a + 1, a + 1, a.copy(), np.zeros(2), a, np.empty(3))
    with pytest.raises(ValueError, match="dt must be positive"):
        _limit.step(0.0, a, a + 1, a + 1, a + 1, a.copy(), a.copy(), a, np.empty(3))
    with pytest.raises(ValueError, match="target: expected 3"):
        _limit.step(0.01, a, a + 1, a + 1, a + 1, a.copy(), a.copy(), a.astype(np.float32), a)
    with pytest.raises(ValueError, match="read-only"):  # position: nowhere to write
        ro = a.copy()
        ro.flags.writeable = False
        _limit.step(0.01, a, a + 1, a + 1, a + 1, ro, a.copy(), a, np.empty(3))
