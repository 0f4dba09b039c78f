"""The simulated puppet: takes every pose a real output would, and reports what it got."""

from __future__ import annotations

import time
from dataclasses import dataclass, field

import numpy as np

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

    def status(self) -> str:
        if self.last is None:
            return "sim: waiting"
        a = np.degrees(self.last.angles)
        shown = " ".join(
            f"{name}={round(a[self.rig.index[name]], 1) + 0.0:+6.1f}"
            for name in self.rig.effector_names[:4]
        )
        x, y = round(self.last.x, 1) + 0.0, round(self.last.y, 1) + 0.0  # + 0.0: never "-0.0"
        root = f"root=({x:.1f},{y:.1f})"
        return f"sim: {self.frames} frames {self.rate_hz:5.1f} Hz  {root} {shown}"

    def latency_p99_ms(self) -> float | None:
        return None  # no wire: a pose is taken as it is sent

    def stop(self) -> None:
        """The safe state: hold the last pose, take no more."""
        self.stopped = True

    close = stop
