"""What every output is to the code around it: small protocols, one per role, and the descriptor
each output's folder exports.

- ``Output``: what ``play``, ``live`` and the app drive (poses in, its figures out: a
  ``figures.Figures``, the same for every output);
- ``Backend``: one device family behind the output loop (device units in, a safe state at stop);
- ``Readable``: a device whose positions can be read back with its torque off, for
  ``calibrate`` and ``capture``;
- ``BackendDescriptor``: one output as the rest of penpuppet knows it (its spec, its puppets'
  addresses, defaults and fields, how it opens, calibrates and reads back). ``puppet/__init__.py``
  finds each by name in its table.
"""

from __future__ import annotations

from collections.abc import Callable, Iterable, Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any, Protocol

import numpy as np

from penpuppet.puppet.figures import Figures
from penpuppet.puppet.model import Channel, Puppet
from penpuppet.rig import Rig
from penpuppet.rig.pose import Pose

Ask = Callable[[str], str]  # shows a prompt, returns the line typed (raises EOFError at the end)
Bad = Callable[[str, str], None]  # says a problem: where (a JSON path), what


class Output(Protocol):
    """Takes the newest pose; every path out of it (``stop``) leaves the puppet safe."""

    lost: str | None  # set at stop: the output was lost and had not come back

    def send(self, pose: Pose, now: float | None = None) -> None: ...
    def figures(self) -> Figures:
        """Its figures, as every output gives them (``stage/status.py`` makes the lines)."""
        ...

    def latency_p99_ms(self) -> float | None: ...  # input to the wire; None: no wire
    def stop(self) -> None: ...
    def close(self) -> None: ...


class Backend(Protocol):
    """A device family as the output loop drives it, in device units, one value per channel."""

    name: str
    can_read: bool  # ``read_present`` can say where the channels are
    present_is_hint: bool  # what it reads is only a hint (used where it lies in range)
    unit: float  # its commands are whole multiples of this (a step, a DMX value); 0: any value
    events: list[str]  # lines for the output loop to report (taken from the front)

    @property
    def safe_state(self) -> Mapping[int, str]:
        """Channels it took out of the run, and why (the back-end's own to change)."""
        ...

    def open(self) -> None: ...
    def read_present(self) -> np.ndarray | None: ...
    def write(self, units: np.ndarray) -> None:
        """The commands to the device, at once. A back-end with more to do after them (a
        heartbeat that waits for an answer) has ``after_write(self) -> None`` too, which the
        output loop calls in its own thread after each write, under the same lock."""
        ...

    def stop(self) -> None: ...
    def close(self) -> None: ...
    def telemetry(self) -> dict[int, dict[str, float]]:
        """What the device reports, by channel address (empty where it reports nothing)."""
        ...

    def faults(self) -> list[str]:
        """What is wrong with the device now or went wrong in this run, a short phrase each
        (a servo's error bits, the firmware's bad frames); [] for nothing."""
        ...

    def readings(self) -> list[str]:
        """The device's own figures worth showing ("hottest 31 C"); [] for none."""
        ...


class Readable(Protocol):
    """Devices that say where they are, moved by hand with their torque off."""

    def open(self) -> None: ...
    def check(self, ids: Iterable[int]) -> None:
        """Every device answers and is what the puppet expects; else one error naming all."""
        ...

    def set_torque(self, ids: Iterable[int], on: bool) -> None: ...
    def read_position(self, ident: int) -> int:
        """Where one device is, asked on its own."""
        ...

    def read_positions(self, ids: Iterable[int]) -> dict[int, int]:
        """Where each device is, in one exchange where the bus has one."""
        ...

    def write_limits(self, ident: int, low: int, high: int) -> None:
        """The calibrated range into the device itself, so that it clamps on its own too."""
        ...

    def close(self) -> None: ...


# -- descriptors -----------------------------------------------------------------------------------


@dataclass(frozen=True)
class ChannelDefaults:
    """A channel's calibration before any was made, in the device's units."""

    neutral: float
    per_degree: float
    minimum: float
    maximum: float
    speed: float
    accel: float
    rate: float  # the output loop's rate, in Hz


# Hobby PWM servos: 500..2500 us over 180 degrees, kept a little inside; a brisk but safe rate.
HOBBY_SERVO = ChannelDefaults(1500.0, 2000.0 / 180.0, 600.0, 2400.0, 1200.0, 6000.0, 50.0)


def _no_options(data: Mapping[str, Any], where: str, bad: Bad) -> dict[str, Any]:
    return {}


def _no_check(
    options: Mapping[str, Any],
    channels: Sequence[Channel],
    places: Sequence[int],
    data: Mapping[str, Any],
    where: str,
    bad: Bad,
) -> None:
    return None


@dataclass(frozen=True)
class BackendDescriptor:
    """One output: its folder exports one (``DESCRIPTOR``), named in ``puppet/__init__.py``.

    An output with a puppet has ``open`` and ``addresses``; one that takes poses as they are,
    with no puppet and no calibration (``sim``), has ``direct`` instead.
    """

    name: str  # the spec's first word, and the ``backend`` of its puppets
    usage: str  # its spec as help and messages write it
    open: Callable[[str, Puppet], Backend] | None = None  # the back-end of a spec, not yet open
    direct: Callable[[str, Rig], Output] | None = None
    # -- its puppets: the channels' addresses and defaults, the fields of its own
    addresses: range = range(0)
    first_address: int = 0  # a default puppet's first channel
    address_step: Callable[[Mapping[str, Any]], int] = lambda options: 1  # between its channels
    defaults: Callable[[Mapping[str, Any]], ChannelDefaults] | None = None  # by the options
    default_options: Mapping[str, Any] = field(default_factory=dict)
    rate_hz: float = HOBBY_SERVO.rate  # a puppet's rate when its file gives none
    steady: bool = False  # its frames are a refresh at a fixed rate (``PuppetOutput``'s steady)
    options: Mapping[str, str] = field(default_factory=dict)  # key -> said on another's puppet
    check_options: Callable[[Mapping[str, Any], str, Bad], dict[str, Any]] = _no_options
    check_channels: Callable[
        [Mapping[str, Any], Sequence[Channel], Sequence[int], Mapping[str, Any], str, Bad], None
    ] = _no_check  # the options against the channels (each at its place in the file's list)
    # a channel's own fields (key -> said on another's channel), and their check: the Channel
    # fields they set
    channel_options: Mapping[str, str] = field(default_factory=dict)
    check_channel_options: Callable[[Mapping[str, Any], str, Bad], dict[str, Any]] = _no_options
    # -- what it can do besides playing
    calibrate: Callable[[str, Puppet, Ask], Puppet] | None = None  # a guided calibration
    readable: Callable[[str, Puppet], Readable] | None = None  # its devices, read back by hand
