"""What an output says about itself, its figures: the same for every output, so that ``play``,
``live`` and the app say the same things the same way whatever drives the puppet (the lines
are made of it in one place, ``stage/status.py``).

A back-end adds what only it knows: ``Backend.faults()`` (what is wrong, short phrases) and
``Backend.readings()`` (its own figures, a temperature, a voltage).
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Sequence
from dataclasses import dataclass

import numpy as np

from penpuppet.rig import Rig

SHOWN = 6  # channel values the figures carry: as many as a wide terminal shows


@dataclass(frozen=True)
class Value:
    """One channel's value: its drive (a joint, ``root_x``, ``root_y``) in degrees, or in rig
    units for the root's place."""

    drive: str
    value: float
    degrees: bool = True


@dataclass(frozen=True)
class Figures:
    name: str  # the output: sim, pca9685, feetech, link
    state: str  # waiting (nothing sent yet), soft start, running, stopped
    frames: int  # frames that went to the device (poses taken, for the simulated puppet)
    rate_hz: float  # their rate, lately
    period_error_p99_ms: float  # how far the frames strayed from their period (99th percentile)
    channels: int
    values: tuple[Value, ...] = ()  # the channels shown, most telling first
    readings: tuple[str, ...] = ()  # the device's own figures ("hottest 31 C")
    faults: tuple[str, ...] = ()  # what is wrong, or went wrong during the run


def shown_order(rig: Rig, drives: Sequence[str]) -> list[int]:
    """Which channels to show, by position in ``drives``: those ending a limb first (they move
    most: a hand, a foot), then the others in order; at most ``SHOWN``."""
    ends = set(rig.effector_names)
    first = [k for k, d in enumerate(drives) if d in ends]
    rest = [k for k, d in enumerate(drives) if d not in ends]
    return (first + rest)[:SHOWN]


def values_of(
    drives: Sequence[str], values: Iterable[float], order: Sequence[int]
) -> tuple[Value, ...]:
    """``Value``s for the channels at ``order``: degrees for joints, rig units for the root."""
    got = list(values)
    return tuple(
        Value(drives[k], float(got[k]), drives[k] not in ("root_x", "root_y"))
        for k in order
        if math.isfinite(got[k])
    )


def period_error_p99_ms(intervals: Sequence[float] | np.ndarray, period: float) -> float:
    """The 99th percentile of how far ``intervals`` stray from ``period`` (s), in ms."""
    if len(intervals) == 0:
        return 0.0
    err = np.abs(np.asarray(intervals, dtype=float) - period) * 1000.0
    return float(np.percentile(err, 99))
