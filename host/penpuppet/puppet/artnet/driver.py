"""The ``artnet:HOST[:UNIVERSE[:PORT]]`` back-end: ArtDmx packets to one node (or a broadcast
address), their header made by ``stupidArtnet``, one per tick of the output loop, sent on its
thread so that a send that fails is the loop's to report at once.

Each packet carries the next sequence number (1..255, then 1 again: 0 would tell the node not
to order them), the 15-bit port-address (net, sub-net and universe) and the slots up to the last
one used, rounded up to an even length as Art-Net asks. On stop the last frame is sent once more
and then nothing: an Art-Net node holds the last values it had (there is no end of stream).
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np

from penpuppet.puppet.dmx.slots import UniverseMap, held, remember
from penpuppet.puppet.dmx.udp import UdpSender
from penpuppet.puppet.errors import OutputError

PORT = 6454  # Art-Net's UDP port
_SEQUENCE: dict[tuple[str, str, int, int], int] = {}  # a target's last sequence number


def artnet_header(host: str, universe: int, length: int, port: int) -> Any:
    """``stupidArtnet``'s ArtDmx maker for one universe and frame length (its own socket closed:
    ours sends), or the extra named where it is missing."""
    try:
        from stupidArtnet import StupidArtnet  # the control extra: only an Art-Net output needs it
    except ImportError:
        raise OutputError(
            "the artnet output needs stupidartnet (pip install 'penpuppet[control]')"
        ) from None
    maker = StupidArtnet(host, universe, length, even_packet_size=True, port=port)
    maker.close()
    return maker


class ArtnetBackend:
    name = "artnet"
    # nothing comes back, but what this process last sent there is held there: a run starts
    # from it (where it lies in range), else from rest
    can_read = True
    present_is_hint = True
    unit = 1.0  # whole DMX values

    def __init__(
        self,
        host: str,
        universe: int,
        port: int,
        addresses: Sequence[int],
        bits: int | Sequence[int],
        minimum: Sequence[float],
        maximum: Sequence[float],
        *,
        spec: str = "artnet",
    ) -> None:
        self.universe = universe
        self.map = UniverseMap(addresses, bits, minimum, maximum)
        self.length = self.map.length + self.map.length % 2  # even, as Art-Net asks
        self.maker = artnet_header(host, universe, self.length, port)
        self.sender = UdpSender(spec, host, port, broadcast=True)
        self.target = ("artnet", host, port, universe)
        # on from this process's last packet there: a node would drop a restart at 1 as late
        self.sequence = _SEQUENCE.get(self.target, 0)
        self.events: list[str] = []
        self.safe_state: dict[int, str] = {}  # (no channel is ever taken out of a run)
        self.last: bytes | None = None  # the last frame's slots: held at stop

    def _packet(self, slots: bytes) -> bytes:
        self.sequence = self.sequence % 255 + 1  # 1..255: 0 means "not sequenced"
        self.maker.sequence = _SEQUENCE[self.target] = self.sequence
        self.maker.make_artdmx_header()
        return bytes(self.maker.packet_header) + slots

    def open(self) -> None:
        # reopened after a loss: the held frame goes again (the same values), as a probe
        self.sender.open(self._packet(self.last) if self.last is not None else None)

    def read_present(self) -> np.ndarray | None:
        return held(self.target, self.map.addresses.tolist(), self.map.bits)

    def write(self, units: np.ndarray) -> None:
        slots = bytes(self.map.frame(units, self.length))
        self.sender.send(self._packet(slots))
        self.last = slots
        remember(self.target, slots)

    def stop(self) -> None:
        """Hold: the last values once more (a node keeps the last it had)."""
        if self.last is not None and self.sender.sock is not None:
            self.sender.send(self._packet(self.last))

    def close(self) -> None:
        self.sender.close()

    def telemetry(self) -> dict[int, dict[str, float]]:
        return {}  # DMX only goes one way

    def faults(self) -> list[str]:
        return []  # a failed send loses the output: the loop says it

    def readings(self) -> list[str]:
        return []
