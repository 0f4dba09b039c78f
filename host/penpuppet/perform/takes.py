"""Takes: what a performance records, the pen (or a dragged joint) with timestamps.

A take records only the path (paper section 1.3): samples ``(t, x, y, pressure, buttons)``, ``t``
in seconds from the take's own start, which lies at ``start`` on the show's timeline. Playback
looks up the path at time t (linearly between samples) and maps that point to a pose, so faster
strokes give faster motion and wider strokes wider motion.

- A pen take (``PenTake``) is in panel coordinates and drives a key set.
- A direct take (``DirectTake``) records a joint dragged on the canvas, in rig coordinates: the
  root (the whole body travels) or an end effector (solved by IK against the layers below).
- A channel take (``ChannelTake``) records channel values themselves (joint angles in radians,
  root x/y in rig units), as capturing a puppet moved by hand does (hardware -> animation).

``trim`` cuts a take down to a part of it (the app's clip trimming).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, replace

import numpy as np

COLUMN_NAMES = ("t", "x", "y", "pressure", "buttons", "tilt_x", "tilt_y")
TILT_FULL = 60.0  # degrees of tilt that count as "all the way" for a weight or a key axis


def tilt_amount(tilt_x: float, tilt_y: float) -> float:
    """How far the pen leans, 0 (upright) to 1 (TILT_FULL degrees or more)."""
    return min(1.0, (tilt_x * tilt_x + tilt_y * tilt_y) ** 0.5 / TILT_FULL)


@dataclass(frozen=True, eq=False)
class Samples:
    """Column arrays of one take; ``t`` strictly increasing from 0 or later."""

    t: np.ndarray  # float64 seconds
    x: np.ndarray  # float32
    y: np.ndarray  # float32
    pressure: np.ndarray  # float32 in [0, 1]
    buttons: np.ndarray  # uint8 bit mask
    tilt_x: np.ndarray  # float32 degrees (0 where the pen has no tilt)
    tilt_y: np.ndarray

    @classmethod
    def from_rows(cls, rows: Sequence[Sequence[float]] | np.ndarray) -> Samples:
        """Rows of t, x, y, pressure, buttons (and tilt x, tilt y)."""
        a = np.asarray(rows, dtype=np.float64)
        a = a.reshape(-1, a.shape[-1] if a.size else 5)
        tilt = (a[:, 5], a[:, 6]) if a.shape[1] >= 7 else (None, None)
        return cls.of(a[:, 0], a[:, 1], a[:, 2], a[:, 3], a[:, 4], *tilt)

    @classmethod
    def of(
        cls,
        t: np.ndarray,
        x: np.ndarray,
        y: np.ndarray,
        pressure: np.ndarray,
        buttons: np.ndarray,
        tilt_x: np.ndarray | None = None,
        tilt_y: np.ndarray | None = None,
    ) -> Samples:
        def ro(a: np.ndarray) -> np.ndarray:
            a.flags.writeable = False
            return a

        return cls(
            ro(np.ascontiguousarray(t, dtype=np.float64)),
            ro(np.ascontiguousarray(x, dtype=np.float32)),
            ro(np.ascontiguousarray(y, dtype=np.float32)),
            ro(np.ascontiguousarray(pressure, dtype=np.float32)),
            ro(np.ascontiguousarray(buttons, dtype=np.uint8)),
            ro(
                np.zeros(len(t), np.float32)
                if tilt_x is None
                else np.ascontiguousarray(tilt_x, dtype=np.float32)
            ),
            ro(
                np.zeros(len(t), np.float32)
                if tilt_y is None
                else np.ascontiguousarray(tilt_y, dtype=np.float32)
            ),
        )

    def __len__(self) -> int:
        return int(self.t.size)

    @property
    def duration(self) -> float:
        return float(self.t[-1]) if len(self) else 0.0

    def at(self, t: float) -> tuple[float, float, float, int]:
        """The pen at time ``t`` (clamped to the recording): x, y, pressure, buttons."""
        ts = self.t
        n = ts.size
        if t <= ts[0]:
            i = 0
            return float(self.x[i]), float(self.y[i]), float(self.pressure[i]), int(self.buttons[i])
        if t >= ts[n - 1]:
            i = n - 1
            return float(self.x[i]), float(self.y[i]), float(self.pressure[i]), int(self.buttons[i])
        i = int(np.searchsorted(ts, t, side="right"))  # ts[i-1] <= t < ts[i]
        t0, t1 = ts[i - 1], ts[i]
        u = (t - t0) / (t1 - t0)
        x = float(self.x[i - 1]) + u * (float(self.x[i]) - float(self.x[i - 1]))
        y = float(self.y[i - 1]) + u * (float(self.y[i]) - float(self.y[i - 1]))
        p = float(self.pressure[i - 1]) + u * (
            float(self.pressure[i]) - float(self.pressure[i - 1])
        )
        return x, y, p, int(self.buttons[i - 1])

    def tilt_at(self, t: float) -> tuple[float, float]:
        """The pen's tilt (degrees) at time ``t``, between samples as ``at`` does."""
        ts = self.t
        if t <= ts[0] or t >= ts[-1]:
            i = 0 if t <= ts[0] else ts.size - 1
            return float(self.tilt_x[i]), float(self.tilt_y[i])
        i = int(np.searchsorted(ts, t, side="right"))
        u = (t - ts[i - 1]) / (ts[i] - ts[i - 1])
        ax, bx = float(self.tilt_x[i - 1]), float(self.tilt_x[i])
        ay, by = float(self.tilt_y[i - 1]), float(self.tilt_y[i])
        return ax + u * (bx - ax), ay + u * (by - ay)

    def equals(self, other: Samples) -> bool:
        return all(np.array_equal(getattr(self, f), getattr(other, f)) for f in COLUMN_NAMES)

    @property
    def nbytes(self) -> int:
        return sum(getattr(self, f).nbytes for f in COLUMN_NAMES)


@dataclass(frozen=True, eq=False)
class PenTake:
    key_set: str
    start: float
    samples: Samples

    @property
    def end(self) -> float:
        return self.start + self.samples.duration


@dataclass(frozen=True, eq=False)
class DirectTake:
    joint: str
    start: float
    samples: Samples

    @property
    def end(self) -> float:
        return self.start + self.samples.duration


@dataclass(frozen=True, eq=False)
class ChannelSamples:
    """Times and, per sample, one value per channel (pose units)."""

    t: np.ndarray  # float64 seconds, strictly increasing
    values: np.ndarray  # float32, shape (count, channels)

    @classmethod
    def of(cls, t: np.ndarray, values: np.ndarray) -> ChannelSamples:
        tt = np.ascontiguousarray(t, dtype=np.float64)
        vv = np.ascontiguousarray(values, dtype=np.float32).reshape(tt.size, -1)
        tt.flags.writeable = vv.flags.writeable = False
        return cls(tt, vv)

    def __len__(self) -> int:
        return int(self.t.size)

    @property
    def duration(self) -> float:
        return float(self.t[-1]) if len(self) else 0.0

    def at(self, t: float) -> np.ndarray:
        ts = self.t
        if t <= ts[0]:
            return self.values[0].astype(np.float64)
        if t >= ts[-1]:
            return self.values[-1].astype(np.float64)
        i = int(np.searchsorted(ts, t, side="right"))
        u = (t - ts[i - 1]) / (ts[i] - ts[i - 1])
        a, b = self.values[i - 1].astype(np.float64), self.values[i].astype(np.float64)
        return a + u * (b - a)

    def equals(self, other: ChannelSamples) -> bool:
        return np.array_equal(self.t, other.t) and np.array_equal(self.values, other.values)

    @property
    def nbytes(self) -> int:
        return self.t.nbytes + self.values.nbytes


@dataclass(frozen=True, eq=False)
class ChannelTake:
    channels: tuple[str, ...]
    start: float
    samples: ChannelSamples

    @property
    def end(self) -> float:
        return self.start + self.samples.duration


Take = PenTake | DirectTake | ChannelTake


def trim(take: Take, a: float, b: float) -> Take:
    """The part of ``take`` from ``a`` to ``b`` seconds of its own time, as a take of its own
    that starts where that part was on the timeline (``take.start + a``): the samples between,
    and the path at ``a`` and ``b`` (between samples, as playback finds it)."""
    a, b = max(0.0, a), min(b, take.samples.duration)
    if not a < b:
        raise ValueError(f"a trimmed take runs from an earlier time to a later one, got {a}..{b}")
    ts = take.samples.t
    inside = (ts > a) & (ts < b)
    t = np.concatenate(([a], ts[inside], [b])) - a
    samples: Samples | ChannelSamples
    if isinstance(take, ChannelTake):
        cs = take.samples
        ends = [cs.at(a)], [cs.at(b)]
        samples = ChannelSamples.of(t, np.concatenate((ends[0], cs.values[inside], ends[1])))
    else:
        ps = take.samples
        first, last = ps.at(a), ps.at(b)
        (ax, ay), (bx, by) = ps.tilt_at(a), ps.tilt_at(b)

        def col(name: str, at_a: float, at_b: float) -> np.ndarray:
            return np.concatenate(([at_a], getattr(ps, name)[inside], [at_b]))

        samples = Samples.of(
            t,
            col("x", first[0], last[0]),
            col("y", first[1], last[1]),
            col("pressure", first[2], last[2]),
            col("buttons", first[3], last[3]),
            col("tilt_x", ax, bx),
            col("tilt_y", ay, by),
        )
    return replace(take, start=take.start + a, samples=samples)  # type: ignore[arg-type]
