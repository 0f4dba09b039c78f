"""A puppet's channels as the slots of one DMX universe.

A puppet's ``bits`` (8 or 16, by default 16) says how wide its channels are, and a channel's own
``bits`` how wide that one is (an 8-bit dimmer beside 16-bit servo decoders): an 8-bit channel is
the one slot at its address, a 16-bit one the coarse byte at its address and the fine byte at the
next (most significant first, as DMX fixtures take them). Addresses run from 1 to 512; no two
channels share a slot, and every calibrated value fits its width.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping, Sequence
from typing import Any

import numpy as np

from penpuppet.fileio import shown_value
from penpuppet.puppet.backend import Backend, BackendDescriptor, Bad, ChannelDefaults
from penpuppet.puppet.model import Channel, Puppet

SLOTS = 512  # a DMX universe
ADDRESSES = range(1, SLOTS + 1)
DEFAULT_BITS = 16
RATE_HZ = 44.0  # a full DMX512 universe refreshes at most about 44 times a second


def _defaults(top: int) -> ChannelDefaults:
    """A DMX servo decoder maps its whole range onto a hobby servo's 180 degrees: the centre
    neutral, kept 5 % inside either end, and the speeds of a hobby servo (0.6 of the range a
    second, 3 a second squared)."""
    return ChannelDefaults(
        float(round(top / 2)),
        top / 180.0,
        float(round(top * 0.05)),
        float(round(top * 0.95)),
        0.6 * top,
        3.0 * top,
        RATE_HZ,
    )


DMX8 = _defaults(255)
DMX16 = _defaults(65535)


def defaults(options: Mapping[str, Any]) -> ChannelDefaults:
    return DMX8 if options.get("bits") == 8 else DMX16


def address_step(options: Mapping[str, Any]) -> int:
    """Slots a channel takes: a default puppet's addresses are this far apart."""
    return 1 if options.get("bits") == 8 else 2


def check_options(data: Mapping[str, Any], where: str, bad: Bad) -> dict[str, Any]:
    bits = data.get("bits", DEFAULT_BITS)
    if not _width(bits):
        bad(f"{where}.bits", f"expected 8 or 16, got {_shown(bits)}")
        return {"bits": DEFAULT_BITS}
    return {"bits": int(bits)}


def _shown(bits: Any) -> str:
    return repr(bits) if isinstance(bits, float) else shown_value(bits)  # 8.0, not 8


def _width(bits: Any) -> bool:
    """8 or 16, as a whole number (not 8.0, not True)."""
    return type(bits) is int and bits in (8, 16)


def check_channel_options(data: Mapping[str, Any], where: str, bad: Bad) -> dict[str, Any]:
    """A channel's own ``bits``, where it gives one."""
    if "bits" not in data:
        return {}
    bits = data["bits"]
    if not _width(bits):
        bad(f"{where}.bits", f"expected 8 or 16, got {_shown(bits)}")
        return {}
    return {"bits": int(bits)}


def widths(puppet: Puppet) -> list[int]:
    """Each channel's bits: its own, else the puppet's."""
    default = int(puppet.options.get("bits", DEFAULT_BITS))
    return [default if c.bits is None else c.bits for c in puppet.channels]


def check_channels(
    options: Mapping[str, Any],
    channels: Sequence[Channel],
    places: Sequence[int],
    data: Mapping[str, Any],
    where: str,
    bad: Bad,
) -> None:
    """Every channel's slots inside the universe and its own; its values inside its width."""
    default = options.get("bits", DEFAULT_BITS)
    owner: dict[int, int] = {}  # slot -> the place of the channel it is
    for c, place in zip(channels, places, strict=True):
        here = f"{where}.channels[{place}]"
        bits = default if c.bits is None else c.bits
        width, top = (2 if bits == 16 else 1), (1 << bits) - 1
        if c.address + width - 1 > SLOTS:
            bad(f"{here}.address", f"a 16-bit channel's fine byte would be slot {SLOTS + 1}")
        for slot in range(c.address, c.address + width):
            if slot in owner:
                bad(f"{here}.address", f"slot {slot} is also {where}.channels[{owner[slot]}]'s")
                break
            owner[slot] = place
        if c.minimum < 0 or c.maximum > top:
            bad(here, f"minimum..maximum must lie within 0..{top} for {bits}-bit DMX")


class UniverseMap:
    """Device units of a puppet's channels -> the slots of a universe, and the frame's length
    (the slots up to the last one used). ``bits``: every channel's, or each one's."""

    def __init__(
        self,
        addresses: Sequence[int],
        bits: int | Sequence[int],
        minimum: Sequence[float],
        maximum: Sequence[float],
    ) -> None:
        each = [bits] * len(addresses) if isinstance(bits, int) else list(bits)
        if len(each) != len(addresses):
            raise ValueError(f"{len(each)} widths for {len(addresses)} DMX channels")
        for b in each:
            if b not in (8, 16):
                raise ValueError(f"DMX channels are 8 or 16 bits, not {b}")
        self.bits = each
        self.addresses = np.asarray(addresses, dtype=np.intp)
        ends = [a + (1 if b == 16 else 0) for a, b in zip(addresses, each, strict=True)]
        if len(self.addresses) and (self.addresses.min() < 1 or max(ends) > SLOTS):
            raise ValueError(f"DMX addresses run from 1 to {SLOTS} (a 16-bit one to {SLOTS - 1})")
        # whole values inside the calibrated range: a rounded maximum of 242.7 is 242, not 243
        self.lo = np.array([math.ceil(v) for v in minimum], dtype=np.int64)
        self.hi = np.array([math.floor(v) for v in maximum], dtype=np.int64)
        self.length = max(ends) if ends else 1

    def values(self, units: np.ndarray) -> np.ndarray:
        """The whole DMX value of each channel (units rounded, held inside the range)."""
        return np.clip(np.rint(units).astype(np.int64), self.lo, self.hi)

    def frame(self, units: np.ndarray, length: int | None = None) -> bytearray:
        """The universe's slots 1..``length`` (default: up to the last one used)."""
        out = bytearray(length or self.length)
        v = self.values(units)
        for a, bits, value in zip(self.addresses.tolist(), self.bits, v.tolist(), strict=True):
            if bits == 16:
                out[a - 1] = value >> 8
                out[a] = value & 0xFF
            else:
                out[a - 1] = value
        return out


def read_values(
    frame: bytes | Sequence[int], addresses: Sequence[int], bits: int | Sequence[int]
) -> list[int]:
    """The channels' values in a received frame (its slot 1 first): the decoder's view.
    ``bits``: every channel's, or each one's."""
    each = [bits] * len(addresses) if isinstance(bits, int) else bits
    return [
        frame[a - 1] << 8 | frame[a] if b == 16 else frame[a - 1]
        for a, b in zip(addresses, each, strict=True)
    ]


# -- the values a receiver holds ------------------------------------------------------------------

_HELD: dict[tuple[str, str, int, int], bytes] = {}  # (output, host, port, universe) -> slots


def remember(target: tuple[str, str, int, int], slots: bytes | bytearray) -> None:
    """The last frame sent to ``target``: what its receiver holds after a stop or a loss."""
    _HELD[target] = bytes(slots)


def held(
    target: tuple[str, str, int, int], addresses: Sequence[int], bits: int | Sequence[int]
) -> np.ndarray | None:
    """The channels' values ``target`` holds from this process's last frame to it (None: none
    sent yet), so that a new run there starts from them rather than from rest."""
    slots = _HELD.get(target)
    if slots is None:
        return None
    return np.array(read_values(slots, addresses, bits), dtype=np.float64)


def forget(target: tuple[str, str, int, int]) -> None:
    """Nothing is held at ``target`` (a receiver restarted there)."""
    _HELD.pop(target, None)


def descriptor(name: str, usage: str, open: Callable[[str, Puppet], Backend]) -> BackendDescriptor:
    """A DMX output as the table of outputs knows it: sACN and Art-Net differ only in how a
    spec opens them."""
    return BackendDescriptor(
        name=name,
        usage=usage,
        open=open,
        addresses=ADDRESSES,
        first_address=1,
        address_step=address_step,
        defaults=defaults,
        default_options={"bits": DEFAULT_BITS},
        rate_hz=RATE_HZ,
        steady=True,  # a DMX refresh: every period, not locked to the poses' arrivals
        options={"bits": "only DMX puppets (sacn, artnet) have one"},
        check_options=check_options,
        check_channels=check_channels,
        channel_options={"bits": "only a DMX puppet's channels (sacn, artnet) have one"},
        check_channel_options=check_channel_options,
    )
