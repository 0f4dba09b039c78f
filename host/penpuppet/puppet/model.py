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
"""

from __future__ import annotations

import math
import re
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from functools import cached_property
from typing import Any

import numpy as np

from penpuppet.rig import Rig
from penpuppet.rig.model import Problem, RigError
from penpuppet.rig.pose import ANGLES, Pose

BACKENDS = ("pca9685", "feetech", "link")
UNITS_LIMIT = 1e9  # any number of a channel's calibration, in size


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

    def to_units(self, drive: float) -> float:
        return self.neutral + self.direction * self.units_per_drive * (drive - self.zero)

    def to_drive(self, units: float) -> float:
        return self.zero + (units - self.neutral) / (self.direction * self.units_per_drive)


@dataclass(frozen=True)
class Puppet:
    backend: str
    channels: tuple[Channel, ...]
    rate_hz: float
    model: str | None = None  # the servo model of a bus back-end (sts3215, scs0009)
    oscillator_hz: float | None = None  # PCA9685: the board's measured oscillator (about 25 MHz)
    frequency_hz: float | None = None  # PCA9685: the PWM frequency (50 Hz for servos)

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


# -- defaults ------------------------------------------------------------------------------------

# Hobby PWM servos: 500..2500 us over 180 degrees, kept a little inside; a brisk but safe rate.
PWM = {
    "neutral": 1500.0,
    "per_degree": 2000.0 / 180.0,
    "min": 600.0,
    "max": 2400.0,
    "speed": 1200.0,
    "accel": 6000.0,
    "rate": 50.0,
}
# Feetech STS: 4096 steps a turn, +-90 degrees from the centre.
STS = {
    "neutral": 2048.0,
    "per_degree": 4096.0 / 360.0,
    "min": 1024.0,
    "max": 3072.0,
    "speed": 2400.0,
    "accel": 12000.0,
    "rate": 100.0,
}
# Feetech SCS0009: 1024 steps over 300 degrees.
SCS = {
    "neutral": 512.0,
    "per_degree": 1024.0 / 300.0,
    "min": 205.0,
    "max": 819.0,
    "speed": 600.0,
    "accel": 3000.0,
    "rate": 100.0,
}


def default_puppet(rig: Rig, backend: str, model: str = "sts3215") -> Puppet:
    """One channel per joint of the rig, neutral at its drawn angle: PWM channels from 0,
    Feetech IDs from 1."""
    d = PWM if backend in ("pca9685", "link") else (SCS if model == "scs0009" else STS)
    first = 1 if backend == "feetech" else 0
    channels = []
    for i, joint in enumerate(rig.joints):
        zero = math.degrees(rig.rest_angles[i]) if rig.parent[i] >= 0 else 0.0
        channels.append(
            Channel(
                first + i,
                joint.name,
                d["neutral"],
                d["per_degree"],
                d["min"],
                d["max"],
                d["speed"],
                d["accel"],
                d["neutral"],
                round(zero, 6),
            )
        )
    return Puppet(backend, tuple(channels), d["rate"], model if backend == "feetech" else None)


# -- the show's "puppet" object -------------------------------------------------------------------

_CHANNEL_NUMBERS = (
    "neutral",
    "units_per_drive",
    "minimum",
    "maximum",
    "max_speed",
    "max_accel",
    "rest",
    "zero",
)


def puppet_to_dict(p: Puppet) -> dict[str, Any]:
    return {
        **({"model": p.model} if p.model else {}),
        **({"oscillator_hz": p.oscillator_hz} if p.oscillator_hz else {}),
        **({"frequency_hz": p.frequency_hz} if p.frequency_hz else {}),
        "rate_hz": p.rate_hz,
        "channels": [
            {
                "address": c.address,
                "drive": c.drive,
                "direction": c.direction,
                **{k: getattr(c, k) for k in _CHANNEL_NUMBERS},
            }
            for c in p.channels
        ],
    }


def puppet_from_dict(rig: Rig, backend: str, data: Any, where: str = "$") -> Puppet:
    """A puppet from its JSON object; raises RigError listing every problem with its path."""
    problems: list[Problem] = []

    def bad(at: str, message: str) -> None:
        problems.append(Problem(at, message))

    from penpuppet.rig.files import _is_number, _name_problem, _shown

    def number(v: Any) -> bool:
        return _is_number(v, UNITS_LIMIT)

    if not isinstance(backend, str) or backend not in BACKENDS:
        raise RigError(
            [Problem(where, f"unknown back-end {_shown(backend)} ({', '.join(BACKENDS)})")]
        )
    if not isinstance(data, dict):
        raise RigError([Problem(where, "expected an object with rate_hz and channels")])
    for k in data:
        if k not in ("rate_hz", "channels", "model", "oscillator_hz", "frequency_hz"):
            bad(f"{where}.{k}", "unknown key")
    model = data.get("model")
    if backend == "feetech":
        from penpuppet.puppet.feetech.tables import MODELS

        model = model or "sts3215"
        if not isinstance(model, str) or model not in MODELS:
            bad(f"{where}.model", f"expected one of {', '.join(MODELS)}, got {_shown(model)}")
    elif model is not None:
        bad(f"{where}.model", "only bus servos have a model")
    pwm_numbers: dict[str, float | None] = {}
    for key, lo, hi in (("oscillator_hz", 20e6, 30e6), ("frequency_hz", 24.0, 1526.0)):
        v = data.get(key)
        if v is not None and backend != "pca9685":
            bad(f"{where}.{key}", "only PCA9685 puppets have one")
        elif v is not None and not (number(v) and lo <= v <= hi):
            bad(f"{where}.{key}", f"expected {lo:g} to {hi:g}, got {_shown(v)}")
        else:
            pwm_numbers[key] = None if v is None else float(v)
    rate = data.get("rate_hz", PWM["rate"] if backend == "pca9685" else STS["rate"])
    if not (number(rate) and 1 <= rate <= 1000):
        bad(f"{where}.rate_hz", f"expected 1 to 1000, got {_shown(rate)}")
    channels: list[Channel] = []
    raw = data.get("channels")
    if not isinstance(raw, list) or not raw:
        bad(f"{where}.channels", "expected a list of channels")
        raw = []
    seen: dict[int, int] = {}
    top = {"pca9685": 16 * 62 - 1, "feetech": 253, "link": 11}[backend]
    for i, c in enumerate(raw):
        at = f"{where}.channels[{i}]"
        if not isinstance(c, dict):
            bad(at, "expected an object")
            continue
        allowed = {"address", "drive", "direction", *_CHANNEL_NUMBERS}
        for k in c:
            if k not in allowed:
                bad(f"{at}.{k}", "unknown key")
        ok = True
        addr = c.get("address")
        if not (isinstance(addr, int) and not isinstance(addr, bool) and 0 <= addr <= top):
            bad(f"{at}.address", f"expected a whole number from 0 to {top}, got {_shown(addr)}")
            ok = False
        elif addr in seen:
            bad(
                f"{at}.address",
                f"address {addr} is used twice (first at {where}.channels[{seen[addr]}])",
            )
            ok = False
        else:
            seen[addr] = i
        drive = c.get("drive")
        if (why := _name_problem(drive)) is not None:
            bad(f"{at}.drive", why)
            ok = False
        elif drive not in ("root_x", "root_y") and drive not in rig.index:
            bad(
                f"{at}.drive",
                f"{_shown(drive)} is not a joint of rig {rig.name!r}, root_x or root_y",
            )
            ok = False
        direction = c.get("direction", 1)
        if direction not in (1, -1) or isinstance(direction, bool):
            bad(f"{at}.direction", f"expected 1 or -1, got {_shown(direction)}")
            ok = False
        values = {}
        for k in _CHANNEL_NUMBERS:
            v = c.get(k, 0.0 if k == "zero" else None)
            if not number(v):
                bad(f"{at}.{k}", f"expected a number within {UNITS_LIMIT:g}, got {_shown(v)}")
                ok = False
            else:
                values[k] = float(v)
        if ok:
            if values["units_per_drive"] <= 0:
                bad(f"{at}.units_per_drive", "must be positive")
                ok = False
            if not values["minimum"] < values["maximum"]:
                bad(f"{at}", "minimum must be below maximum")
                ok = False
            elif not values["minimum"] <= values["rest"] <= values["maximum"]:
                bad(f"{at}.rest", "must lie within minimum..maximum")
                ok = False
            if values["max_speed"] <= 0 or values["max_accel"] <= 0:
                bad(f"{at}", "max_speed and max_accel must be positive")
                ok = False
        if ok:
            channels.append(Channel(addr, drive, direction=direction, **values))
    if backend == "pca9685" and channels and "frequency_hz" in pwm_numbers:
        from penpuppet.puppet.pca9685 import frequency_problem

        frequency = pwm_numbers.get("frequency_hz") or 50.0
        longest = max(channels, key=lambda c: c.maximum)
        problem = frequency_problem(frequency, longest.maximum)
        if problem:
            at = f"{where}.frequency_hz" if data.get("frequency_hz") is not None else where
            bad(at, f"{problem} (channel {longest.address}'s maximum)")
    if problems:
        raise RigError(problems)
    return Puppet(
        backend,
        tuple(channels),
        float(rate),
        model if backend == "feetech" else None,
        pwm_numbers.get("oscillator_hz"),
        pwm_numbers.get("frequency_hz"),
    )


def limit_problems(rig: Rig, puppet: Puppet, where: str = "$") -> list[Problem]:
    """Why the puppet's calibrated ranges cannot be the rig's joint limits (see ``attach``),
    each at the channel that drives the joint."""
    try:
        attach(rig, puppet)
    except RigError as e:
        problems = []
        for p in e.problems:
            found = re.match(r"\$\.joints\[(\d+)\]", p.where)
            joint = rig.joints[int(found[1])].name if found else None
            at = [i for i, c in enumerate(puppet.channels) if c.drive == joint] or [None]
            here = where if at[0] is None else f"{where}.channels[{at[0]}]"
            problems.append(
                Problem(here, f"its minimum..maximum as {joint or 'joint'} limits: {p.message}")
            )
        return problems
    return []


def puppets_of(
    rig: Rig, settings: Mapping[str, Any] | None, folder: str | None = None
) -> dict[str, Puppet]:
    """The puppets a show's ``puppet`` object describes, by back-end. A back-end's entry is a
    puppet object, or the path of a puppet file relative to the show's ``folder``."""
    import os

    out = {}
    for backend, data in (settings or {}).items():
        where = f"$.puppet.{backend}"
        if isinstance(data, str):
            from penpuppet.puppet.files import load_puppet

            path = os.path.join(folder or ".", data)
            try:
                puppet, _ = load_puppet(path, rig, limits=False)
            except RigError as e:
                raise RigError([Problem(where, f"{data}: {p}") for p in e.problems]) from None
            if puppet.backend != backend:
                raise RigError([Problem(where, f"{data} is a {puppet.backend} puppet")])
            out[backend] = puppet
        else:
            out[backend] = puppet_from_dict(rig, backend, data, where)
    return out


def channels_summary(channels: Sequence[Channel]) -> str:
    return ", ".join(f"{c.address}:{c.drive}" for c in channels)
