"""The One Euro filter (Casiez, Roussel and Vogel, CHI 2012) on timestamped pen samples.

A first-order low-pass whose cutoff rises with speed: ``fc = mincutoff + beta * |dx/dt|``, the
derivative itself low-passed at ``dcutoff``. Slow strokes lose their jitter, fast ones keep up.
Real timestamps are used, as tablet reports come unevenly. Tuning (the authors' recipe): beta 0
and mincutoff 1 Hz, lower mincutoff until slow jitter is gone, then raise beta until fast strokes
stop lagging.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

DEFAULTS = {"mincutoff": 1.0, "beta": 20.0, "dcutoff": 1.0}


def _alpha(cutoff: float, dt: float) -> float:
    tau = 1.0 / (2.0 * math.pi * cutoff)
    return 1.0 / (1.0 + tau / dt)


@dataclass
class OneEuro:
    mincutoff: float = DEFAULTS["mincutoff"]
    beta: float = DEFAULTS["beta"]
    dcutoff: float = DEFAULTS["dcutoff"]
    _x: float | None = None
    _dx: float = 0.0
    _t: float = 0.0

    def __post_init__(self) -> None:
        if not (self.mincutoff > 0 and self.dcutoff > 0 and self.beta >= 0):
            raise ValueError("the One Euro filter needs positive cutoffs and a beta of 0 or more")

    def __call__(self, x: float, t: float) -> float:
        if self._x is None or t <= self._t:
            if self._x is None:
                self._x, self._t = x, t
            return self._x
        dt = t - self._t
        dx = (x - self._x) / dt
        self._dx += _alpha(self.dcutoff, dt) * (dx - self._dx)
        cutoff = self.mincutoff + self.beta * abs(self._dx)
        self._x += _alpha(cutoff, dt) * (x - self._x)
        self._t = t
        return self._x

    def reset(self) -> None:
        self._x, self._dx = None, 0.0


class PenFilter:
    """One filter per axis (x, y, pressure)."""

    def __init__(
        self,
        mincutoff: float = DEFAULTS["mincutoff"],
        beta: float = DEFAULTS["beta"],
        dcutoff: float = DEFAULTS["dcutoff"],
    ) -> None:
        self.axes = [OneEuro(mincutoff, beta, dcutoff) for _ in range(3)]

    def __call__(self, x: float, y: float, pressure: float, t: float) -> tuple[float, float, float]:
        fx, fy, fp = (f(v, t) for f, v in zip(self.axes, (x, y, pressure), strict=True))
        return fx, fy, fp

    def reset(self) -> None:
        for f in self.axes:
            f.reset()
