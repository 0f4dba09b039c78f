"""Puppets: which output channel each part of the rig drives, and each channel's calibration.

Calibration is data (as in LeRobot's motors package). A channel turns its *drive* (a joint angle
in degrees, or ``root_x``/``root_y`` in rig units for a sliding stage) into *device units*
(microseconds of pulse for PWM servos, position steps for bus servos):

    units = neutral + direction * units_per_drive * (drive - zero)

``zero`` is the drive value the servo's ``neutral`` stands for (by default the rig's rest angle, so
the puppet's neutral is the drawing). ``minimum``/``maximum`` bound the units, ``max_speed`` and
``max_accel`` bound their rate (units per second, per second squared), and ``rest`` is where the
channel goes to be safe. The calibrated limits become the rig's IK limits while the puppet is
attached (:func:`joint_limits`), so the character on screen cannot take a pose the puppet cannot.

What differs between outputs (address ranges, defaults, a servo model, a PWM frequency) is each
output's descriptor's (``puppet/backend.py``); a puppet keeps its output's own fields in
``options``.
"""

from __future__ import annotations

import math
import re
from collections.abc import Iterable, Mapping
from dataclasses import dataclass, field
from functools import cached_property
from typing import Any

import numpy as np

from penpuppet.fileio import FormatError, Problem
from penpuppet.rig import Rig
from penpuppet.rig.pose import ANGLES, Pose


@dataclass(frozen=True)
class Channel:
    address: int  # PWM channel (board * 16 + output) or bus servo ID
    drive: str  # a joint name, "root_x" or "root_y"
    neutral: float
    units_per_drive: float
    minimum: float
    maximum: float
    max_speed: float
    max_accel: float
    rest: float
    zero: float = 0.0
    direction: int = 1
    bits: int | None = None  # a DMX channel's own width (8 or 16); None: the puppet's

    def to_units(self, drive: float) -> float:
        return self.neutral + self.direction * self.units_per_drive * (drive - self.zero)

    def to_drive(self, units: float) -> float:
        return self.zero + (units - self.neutral) / (self.direction * self.units_per_drive)


@dataclass(frozen=True)
class Puppet:
    backend: str
    channels: tuple[Channel, ...]
    rate_hz: float
    # the output's own fields, as its descriptor checks them: a bus servo's ``model``
    # (sts3215, scs0009), a PCA9685's ``oscillator_hz`` (its measured oscillator, about 25 MHz)
    # and ``frequency_hz`` (the PWM frequency, 50 Hz for servos)
    options: Mapping[str, Any] = field(default_factory=dict, hash=False)

    def drive_index(self, rig: Rig) -> np.ndarray:
        """For each channel, the position of its drive in a pose vector of ``rig``."""
        out = []
        for ch in self.channels:
            if ch.drive == "root_x":
                out.append(0)
            elif ch.drive == "root_y":
                out.append(1)
            else:
                out.append(ANGLES + rig.index[ch.drive])
        return np.array(out, dtype=np.intp)

    @cached_property
    def _linear_map(self) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """Per channel: the drive's scale to the channel's unit, zero, gain and neutral."""
        ch = self.channels
        to_drive = np.array(
            [1.0 if c.drive in ("root_x", "root_y") else 180.0 / math.pi for c in ch]
        )
        zero = np.array([c.zero for c in ch])
        gain = np.array([c.direction * c.units_per_drive for c in ch])
        return to_drive, zero, gain, np.array([c.neutral for c in ch])

    def units_for(self, rig: Rig, pose: Pose, index: np.ndarray | None = None) -> np.ndarray:
        """Device units for every channel (before any safety limit): ``Channel.to_units``."""
        to_drive, zero, gain, neutral = self._linear_map
        v = pose.values[self.drive_index(rig) if index is None else index]
        return neutral + gain * (v * to_drive - zero)

    @property
    def minimum(self) -> np.ndarray:
        return np.array([c.minimum for c in self.channels])

    @property
    def maximum(self) -> np.ndarray:
        return np.array([c.maximum for c in self.channels])

    @property
    def rest(self) -> np.ndarray:
        return np.array([c.rest for c in self.channels])


def joint_limits(puppet: Puppet) -> dict[str, tuple[float, float]]:
    """The IK limits (degrees) the puppet's calibrated ranges put on the rig's joints."""
    limits: dict[str, tuple[float, float]] = {}
    for ch in puppet.channels:
        if ch.drive in ("root_x", "root_y"):
            continue
        a, b = sorted((ch.to_drive(ch.minimum), ch.to_drive(ch.maximum)))
        if ch.drive in limits:  # two servos on one joint: both must be able to follow
            a, b = max(a, limits[ch.drive][0]), min(b, limits[ch.drive][1])
        limits[ch.drive] = (a, b)
    return limits


def attach(rig: Rig, puppet: Puppet) -> Rig:
    """The rig with the puppet's limits as joint limits (the root's orientation excepted)."""
    limits = {k: v for k, v in joint_limits(puppet).items() if k != rig.root}
    return rig.with_limits(limits)


def limit_problems(rig: Rig, puppet: Puppet, where: str = "$") -> list[Problem]:
    """Why the puppet's calibrated ranges cannot be the rig's joint limits (see ``attach``),
    each at the channel that drives the joint."""
    try:
        attach(rig, puppet)
    except FormatError as e:
        problems = []
        for p in e.problems:
            found = re.match(r"\$\.joints\[(\d+)\]", p.where)
            joint = rig.joints[int(found[1])].name if found else None
            at = next((i for i, c in enumerate(puppet.channels) if c.drive == joint), None)
            here = where if at is None else f"{where}.channels[{at}]"
            problems.append(
                Problem(here, f"its minimum..maximum as {joint or 'joint'} limits: {p.message}")
            )
        return problems
    return []


def speed_limits(rig: Rig, puppets: Iterable[Puppet]) -> np.ndarray:
    """Each pose channel's speed limit (radians or rig units a second) that ``puppets``'
    channels put on it: the slowest channel driving it; ``inf`` where none does."""
    limit = np.full(rig.rest.values.size, np.inf)
    for puppet in puppets:
        for ch, i in zip(puppet.channels, puppet.drive_index(rig), strict=True):
            per_drive = abs(ch.units_per_drive)
            if ch.drive not in ("root_x", "root_y"):
                per_drive *= 180.0 / math.pi  # units a radian
            limit[i] = min(limit[i], ch.max_speed / per_drive)
    return limit
