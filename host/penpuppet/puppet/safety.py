"""The safety layer between poses and every back-end. The puppet is physical.

Whatever comes in (NaN, infinities, poses far outside the calibration, a target that reverses
every frame), every command that comes out is finite, inside ``[minimum, maximum]``, moves at most
``max_speed * dt`` from the last command and changes its speed by at most ``max_accel * dt``:

- a target that is not finite holds the channel where it is;
- targets are clamped to the calibrated range;
- the speed toward a target is capped so the channel can still brake to a stop on it at
  ``max_accel`` (no overshoot), and the change of speed is capped at ``max_accel * dt``;
- ``start(present)`` begins from where the device says it is (or the rest position where it cannot
  say), and each channel runs at ``soft_start`` times its speed limit until it has reached its
  target (within ``ARRIVED`` of its range) or for the time the soft speed takes to cross the
  distance to its first target, and a second more: outputs start softly, and a channel chasing a
  show that moves faster than the soft speed is not held to it for the whole show.

``dt`` is the output loop's nominal period, never the measured one, so a stalled loop cannot make
one command jump further.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from penpuppet.puppet import _limit

if TYPE_CHECKING:
    from penpuppet.puppet.model import Puppet

SOFT_START = 0.25  # the fraction of the speed limit a start runs at, until a channel arrives
ARRIVED = 0.002  # of a channel's range: near enough its target for the soft start to end
SOFT_GRACE = 1.0  # s: a soft start lasts at most its first distance's time at soft speed, and this


class Safety:
    def __init__(
        self,
        minimum: np.ndarray,
        maximum: np.ndarray,
        max_speed: np.ndarray,
        max_accel: np.ndarray,
        rest: np.ndarray,
        dt: float,
        soft_start: float = SOFT_START,
    ) -> None:
        self.lo = np.ascontiguousarray(minimum, dtype=np.float64)
        self.hi = np.ascontiguousarray(maximum, dtype=np.float64)
        self.vmax = np.ascontiguousarray(max_speed, dtype=np.float64)
        self.amax = np.ascontiguousarray(max_accel, dtype=np.float64)
        self.rest = np.clip(np.asarray(rest, dtype=np.float64), self.lo, self.hi)
        if not (
            dt > 0 and np.all(self.lo < self.hi) and np.all(self.vmax > 0) and np.all(self.amax > 0)
        ):
            raise ValueError("safety limits need min < max and positive speed, accel and period")
        self.dt = dt
        self.soft_start = soft_start
        self.position = self.rest.copy()
        self.velocity = np.zeros_like(self.rest)
        self._scale = np.full_like(self.rest, soft_start)  # each channel's share of its speed
        self._soft_steps: np.ndarray | None = None  # steps each may still run soft
        self._soft = soft_start < 1.0  # some channel still soft (kept, not found each step)

    @classmethod
    def for_puppet(
        cls, puppet: Puppet, dt: float, soft_start: float = SOFT_START, unit: float = 0.0
    ) -> Safety:
        """The limits of ``puppet``'s calibrated channels, at a period of ``dt``. With a device
        ``unit`` (its commands whole multiples of it) the range is the whole units inside the
        calibrated one: the command then only rounds to the nearest unit, never is clamped by
        the device as well (a clamp on top of the rounding would make a step up to a unit more
        than the contract's acceleration allows, on a channel braking at its limit)."""
        ch = puppet.channels
        lo, hi = puppet.minimum, puppet.maximum
        if unit > 0:
            whole_lo, whole_hi = np.ceil(lo / unit) * unit, np.floor(hi / unit) * unit
            room = whole_lo < whole_hi  # a range narrower than a unit is left as it is
            lo, hi = np.where(room, whole_lo, lo), np.where(room, whole_hi, hi)
        return cls(
            lo,
            hi,
            np.array([c.max_speed for c in ch]),
            np.array([c.max_accel for c in ch]),
            puppet.rest,
            dt,
            soft_start,
        )

    def start(self, present: np.ndarray | None = None) -> np.ndarray:
        """Begin from the device's present position (clamped), or from rest where unknown."""
        pos = self.rest.copy()
        if present is not None:
            p = np.asarray(present, dtype=np.float64)
            known = np.isfinite(p)
            pos[known] = p[known]
        self.position = np.clip(pos, self.lo, self.hi)
        self.velocity = np.zeros_like(self.position)
        self._scale = np.full_like(self.position, self.soft_start)
        self._soft_steps = None
        self._soft = self.soft_start < 1.0
        return self.position.copy()

    @property
    def soft(self) -> bool:
        return self._soft

    def step(self, target: np.ndarray) -> np.ndarray:
        """The next command toward ``target``, within every limit (the numbers in ``limit.c``)."""
        t = np.ascontiguousarray(target, dtype=np.float64)
        if t.shape != self.lo.shape:
            raise ValueError(f"safety: expected {self.lo.size} targets, got {t.size}")
        soft = self._soft
        if soft:  # the target as the step sees it: finite (or held) and in range
            aim = np.clip(np.where(np.isfinite(t), t, self.position), self.lo, self.hi)
            distance = np.abs(aim - self.position)
            # the first target that is not where it stands (a hold before the first pose does
            # not use the soft start up): how long soft may last
            if self._soft_steps is None and np.any(distance > ARRIVED * (self.hi - self.lo)):
                self._soft_steps = np.ceil(
                    (distance / (self.vmax * self.soft_start) + SOFT_GRACE) / self.dt
                )
        out = np.empty_like(self.lo)
        vmax = self.vmax * self._scale if soft else self.vmax
        _limit.step(
            self.dt, self.lo, self.hi, vmax, self.amax, self.position, self.velocity, t, out
        )
        if soft and self._soft_steps is not None:
            self._soft_steps -= 1
            done = (np.abs(aim - out) <= ARRIVED * (self.hi - self.lo)) | (self._soft_steps <= 0)
            self._scale[done] = 1.0  # arrived, or soft long enough: full speed from now on
            self._soft = bool(np.any(self._scale < 1.0))
        return out
