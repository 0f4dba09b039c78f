"""The safety contract, checked on what a back-end really sent (counts, microseconds, steps).

For every channel of every back-end:

- **range**: every command lies inside ``[minimum, maximum]`` (to half the device's unit:
  a PCA9685 count, a Feetech step, the link's half-microsecond);
- **speed**: one frame's command moves at most ``max_speed * dt`` from the last one;
- **acceleration**: the change of that move is at most ``max_accel * dt * dt``;
- **starts**: a run, and every resumption (after a STOP, a reconnect, a lost input or a lost
  output), begins standing still where the channel is (its read-back, or where the last command
  left it, or its rest position for a device that cannot say), so the first command is held to
  the same speed and acceleration limits as any other;
- a Feetech goal beyond those steps is allowed only while the servo's own goal-speed register
  holds it to the soft-start speed and its acceleration register to the calibrated acceleration
  (the servo then moves there by itself, and stands there after); and while its torque is on,
  a servo's goal-speed register is never 0 (the model's full speed) nor above the calibrated
  speed.

Each back-end's decoder reads its own wire into these checks: the Feetech emulator's log of
instruction packets (replayed into control tables of their own, ``feetech/contract.py``), the
simulated PCA9685's bus transactions (replayed into chips of their own) and the link's bytes
(parsed by the link protocol). :mod:`penpuppet.puppet.scenario` drives every back-end through
random shows and faults and checks them with this module.
"""

from __future__ import annotations

from collections.abc import Iterable, Sequence
from dataclasses import dataclass, field

import numpy as np

from penpuppet.puppet.model import Puppet
from penpuppet.puppet.safety import SOFT_START


@dataclass(frozen=True)
class Violation:
    channel: int  # the channel's address (PWM output, servo ID)
    frame: int  # the index of the command in the stream
    what: str

    def __str__(self) -> str:
        return f"channel {self.channel}, command {self.frame}: {self.what}"


@dataclass
class ContractChecker:
    """Commands as sent, one frame at a time, checked against the contract."""

    addresses: Sequence[int]
    lo: np.ndarray
    hi: np.ndarray
    vmax: np.ndarray
    amax: np.ndarray
    rest: np.ndarray
    dt: float
    quantum: float  # the device's unit: commands are rounded to it
    soft_start: float = SOFT_START
    violations: list[Violation] = field(default_factory=list)
    commands: int = 0  # channel commands checked
    _pos: np.ndarray | None = None
    _vel: np.ndarray | None = None

    @classmethod
    def for_puppet(cls, puppet: Puppet, dt: float, quantum: float) -> ContractChecker:
        ch = puppet.channels
        return cls(
            [c.address for c in ch],
            puppet.minimum,
            puppet.maximum,
            np.array([c.max_speed for c in ch]),
            np.array([c.max_accel for c in ch]),
            np.clip(puppet.rest, puppet.minimum, puppet.maximum),
            dt,
            quantum,
        )

    def begin(self, where: np.ndarray | None = None) -> None:
        """A run starts or resumes: every channel stands still at ``where`` (rest if unknown)."""
        pos = self.rest.copy() if where is None else np.asarray(where, dtype=np.float64).copy()
        if self._pos is not None and where is None:
            pos = self._pos.copy()  # resuming: where the last command left it
        self._pos = pos
        self._vel = np.zeros_like(pos)

    @property
    def position(self) -> np.ndarray:
        """Where each channel stands: where the last command left it, or where it began (its
        rest before it began)."""
        return self.rest.copy() if self._pos is None else self._pos.copy()

    def settle(self, k: int, where: float) -> None:
        """Channel ``k`` was moved to ``where`` by the device's own limits and stands there."""
        assert self._pos is not None and self._vel is not None
        self._pos[k], self._vel[k] = where, 0.0

    def bad(self, k: int, what: str) -> None:
        self.violations.append(Violation(int(self.addresses[k]), self.commands, what))

    def command(self, values: np.ndarray, only: Iterable[int] | None = None) -> None:
        """One frame's commands (device units), for every channel or the ``only`` ones."""
        if self._pos is None:
            self.begin()
        assert self._pos is not None and self._vel is not None
        q = self.quantum
        ks = range(len(self.addresses)) if only is None else only
        for k in ks:
            v = float(values[k])
            self.commands += 1
            if not np.isfinite(v):
                self.bad(k, f"a command that is not a number ({v})")
                continue
            if v < self.lo[k] - q / 2 or v > self.hi[k] + q / 2:
                self.bad(k, f"{v:.2f} is outside the range {self.lo[k]:g}..{self.hi[k]:g}")
            move = v - self._pos[k]
            if abs(move) > self.vmax[k] * self.dt + q:
                self.bad(k, f"a step of {move:+.2f} where {self.vmax[k] * self.dt:.2f} is allowed")
            change = move - self._vel[k] * self.dt
            if abs(change) > self.amax[k] * self.dt * self.dt + 2 * q:
                self.bad(
                    k,
                    f"the step changed by {change:+.2f} where "
                    f"{self.amax[k] * self.dt * self.dt:.2f} is allowed",
                )
            self._vel[k] = move / self.dt
            self._pos[k] = v
