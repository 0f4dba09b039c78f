"""The Art-Net output's simulated twin: a node on loopback that decodes ArtDmx packets by the
Art-Net 4 layout (independently of ``stupidArtnet``, which makes them) and keeps what a node
would (``puppet/dmx/receiver.py``).

Taken: ``Art-Net\\0``, OpCode 0x5000 (OpDmx, low byte first), protocol version 14 or more, a
length 2..512, even, that the packet holds. Other opcodes (polls, sync) and malformed packets are
counted and ignored. The universe is the 15-bit port-address (net, sub-net, universe).
"""

from __future__ import annotations

from penpuppet.puppet.dmx.receiver import Frame, LoopbackReceiver

ARTNET_ID = b"Art-Net\x00"
OP_DMX = 0x5000
HEADER = 18


def decode(data: bytes) -> Frame | None:
    if len(data) < HEADER + 2 or data[:8] != ARTNET_ID:
        return None
    opcode = data[8] | data[9] << 8
    version = data[10] << 8 | data[11]
    if opcode != OP_DMX or version < 14 or data[15] & 0x80:
        return None
    length = data[16] << 8 | data[17]
    if not 2 <= length <= 512 or length % 2 or len(data) < HEADER + length:
        return None
    return Frame(
        universe=data[14] | data[15] << 8,
        sequence=data[12],
        slots=bytes(data[HEADER : HEADER + length]),
    )


class ArtnetReceiver(LoopbackReceiver):
    name = "artnet"
    sequence_wraps_to = 1  # 255 -> 1: 0 means "not sequenced"

    def decode(self, data: bytes) -> Frame | None:
        return decode(data)
