"""The simulated puppet: takes every pose a real output would, and reports what it got."""

from __future__ import annotations

import time
from dataclasses import dataclass, field

import numpy as np

from penpuppet.puppet.figures import (
    Figures,
    Value,
    period_error_p99_ms,
    shown_order,
    values_of,
)
from penpuppet.rig import Rig
from penpuppet.rig.pose import Pose


@dataclass
class SimOutput:
    """Keeps the newest pose and counts frames and their rate, as a status line shows."""

    rig: Rig
    frames: int = 0
    last: Pose | None = None
    stopped: bool = False
    lost: str | None = None  # (never: nothing can be lost)
    _times: list[float] = field(default_factory=list)

    def send(self, pose: Pose, now: float | None = None) -> None:
        if self.stopped:
            raise RuntimeError("the output is stopped")
        if not pose.is_finite():
            raise ValueError("refusing a pose with a non-finite value")
        self.last = pose
        self.frames += 1
        self._times.append(time.monotonic() if now is None else now)
        if len(self._times) > 200:
            del self._times[:100]

    @property
    def rate_hz(self) -> float:
        t = self._times[-50:]
        return (len(t) - 1) / (t[-1] - t[0]) if len(t) > 1 and t[-1] > t[0] else 0.0

    def figures(self) -> Figures:
        """As every output's (``puppet/figures.py``): the poses taken as its frames, their rate
        and how far their intervals stray from it, and the joints as the last pose has them."""
        t = np.diff(self._times[-200:])
        values: tuple[Value, ...] = ()
        if self.last is not None:
            drives = [j.name for j in self.rig.joints]
            shown = np.degrees(self.last.angles).tolist()
            values = values_of(drives, shown, shown_order(self.rig, drives))
        return Figures(
            name="sim",
            state="stopped" if self.stopped else ("running" if self.frames else "waiting"),
            frames=self.frames,
            rate_hz=self.rate_hz,
            period_error_p99_ms=period_error_p99_ms(t, float(np.mean(t))) if len(t) else 0.0,
            channels=len(self.rig.joints),
            values=values,
        )

    def latency_p99_ms(self) -> float | None:
        return None  # no wire: a pose is taken as it is sent

    def stop(self) -> None:
        """The safe state: hold the last pose, take no more."""
        self.stopped = True

    close = stop
