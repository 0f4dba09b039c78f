"""The ``sacn:UNIVERSE[@HOST[:PORT]]`` back-end: one universe of E1.31 (streaming ACN) data
packets, made by the ``sacn`` package's ``DataPacket``, one per tick of the output loop, sent on
its thread (so a send that fails is the loop's to report, at once).

Multicast to the universe's group (239.255.hi.lo) by default, unicast to HOST when given. Each
packet carries the next sequence number (0..255, wrapping), the source's CID (the same for a
machine from run to run, as E1.31 asks of a source) and the name ``penpuppet``. On stop the last
frame is sent three times more with the Stream_Terminated option set (E1.31 6.2.6): the receiver
holds the values or falls back to its own loss behaviour at once, without its 2.5 s timeout.
"""

from __future__ import annotations

import socket
import uuid
from collections.abc import Sequence
from typing import Any

import numpy as np

from penpuppet.puppet.dmx.slots import UniverseMap, held, remember
from penpuppet.puppet.dmx.udp import UdpSender
from penpuppet.puppet.errors import OutputError

PORT = 5568  # E1.31's ACN_SDT_MULTICAST_PORT, also for unicast
SOURCE_NAME = "penpuppet"
TERMINATIONS = 3  # packets with Stream_Terminated set (E1.31 6.2.6)
_SEQUENCE: dict[tuple[str, str, int, int], int] = {}  # a target's next sequence number


def multicast_group(universe: int) -> str:
    return f"239.255.{universe >> 8}.{universe & 0xFF}"


def source_cid() -> tuple[int, ...]:
    """The same CID for this machine from run to run (a receiver sees one source)."""
    return tuple(uuid.uuid5(uuid.NAMESPACE_DNS, f"penpuppet.{socket.gethostname()}").bytes)


def data_packet(universe: int) -> Any:
    """The ``sacn`` package's E1.31 data packet for a universe (the extra named, if missing)."""
    try:
        from sacn import DataPacket  # the control extra: only an sACN output needs it
    except ImportError:
        raise OutputError(
            "the sacn output needs the sacn package (pip install 'penpuppet[control]')"
        ) from None
    return DataPacket(cid=source_cid(), sourceName=SOURCE_NAME, universe=universe)


class SacnBackend:
    name = "sacn"
    # nothing comes back, but what this process last sent there is held there: a run starts
    # from it (where it lies in range), else from rest
    can_read = True
    present_is_hint = True
    unit = 1.0  # whole DMX values

    def __init__(
        self,
        universe: int,
        host: str | None,
        port: int,
        addresses: Sequence[int],
        bits: int | Sequence[int],
        minimum: Sequence[float],
        maximum: Sequence[float],
        *,
        interface: str | None = None,
        spec: str = "sacn",
    ) -> None:
        self.universe = universe
        self.map = UniverseMap(addresses, bits, minimum, maximum)
        self.packet = data_packet(universe)
        self.sender = UdpSender(spec, host or multicast_group(universe), port, interface=interface)
        self.target = ("sacn", self.sender.host, port, universe)
        # on from this process's last packet there (a stream cut off by a loss was not ended)
        self.packet.sequence = _SEQUENCE.get(self.target, 0)
        self.events: list[str] = []
        self.safe_state: dict[int, str] = {}  # (no channel is ever taken out of a run)
        self.last: bytes | None = None  # the last packet sent: the values held at stop
        self.terminated = 0

    def _next(self, slots: Sequence[int] | None = None, terminated: bool = False) -> bytes:
        p = self.packet
        if slots is not None:
            p.dmxData = tuple(slots)
        p.option_StreamTerminated = terminated
        data = bytes(p.getBytes())
        p.sequence_increase()
        _SEQUENCE[self.target] = p.sequence
        return data

    def open(self) -> None:
        # reopened after a loss: the held frame goes again (the same values), as a probe
        probe = self._next() if self.last is not None else None
        self.sender.open(probe)

    def read_present(self) -> np.ndarray | None:
        return held(self.target, self.map.addresses.tolist(), self.map.bits)

    def write(self, units: np.ndarray) -> None:
        slots = self.map.frame(units, 512)
        data = self._next(slots)
        self.sender.send(data)
        self.last = data
        remember(self.target, slots)

    def stop(self) -> None:
        """Hold: the last values once more, three times, marked as the stream's end."""
        if self.last is None or self.sender.sock is None:
            return
        for _ in range(TERMINATIONS):
            self.sender.send(self._next(terminated=True))
            self.terminated += 1
        self.packet.option_StreamTerminated = False

    def close(self) -> None:
        self.sender.close()

    def telemetry(self) -> dict[int, dict[str, float]]:
        return {}  # DMX only goes one way

    def faults(self) -> list[str]:
        return []  # a failed send loses the output: the loop says it

    def readings(self) -> list[str]:
        return []
