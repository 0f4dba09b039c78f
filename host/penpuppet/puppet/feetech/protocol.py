"""The Feetech (SCS/STS) wire protocol: packets, checksums and a resynchronising parser.

Instruction ``FF FF ID LEN INSTR P1..Pn CHK`` and status ``FF FF ID LEN ERR P1..Pn CHK`` with
``LEN = n + 2`` and ``CHK = ~(ID + LEN + INSTR/ERR + sum P) & 0xFF``. 0xFE is the broadcast ID.
"""

from __future__ import annotations

from collections.abc import Iterator, Sequence
from dataclasses import dataclass

PING, READ, WRITE, REG_WRITE, ACTION, RESET = 0x01, 0x02, 0x03, 0x04, 0x05, 0x06
SYNC_READ, SYNC_WRITE = 0x82, 0x83
BROADCAST = 0xFE
INSTRUCTIONS = {PING, READ, WRITE, REG_WRITE, ACTION, RESET, SYNC_READ, SYNC_WRITE}
MAX_LENGTH = 250

# The error byte of a status packet, bit by bit (bit 7 never arrives: the SDK drops such replies).
ERROR_BITS = {
    0x01: "voltage",
    0x02: "angle sensor",
    0x04: "overheat",
    0x08: "over-current",
    0x10: "error bit 4",
    0x20: "overload",
    0x40: "error bit 6",
}
# Bits that put the servo reporting them in its safe state (torque off) for the rest of the run:
# it is hurting itself or what it drives. The others are said, and the servo plays on.
SAFE_STATE_BITS = 0x04 | 0x08 | 0x20


def error_names(bits: int) -> list[str]:
    """The names of the bits set in a status packet's error byte, lowest bit first."""
    return [name for bit, name in ERROR_BITS.items() if bits & bit]


def checksum(body: Sequence[int]) -> int:
    return ~sum(body) & 0xFF


def packet(ident: int, code: int, params: Sequence[int] = ()) -> bytes:
    """An instruction (``code`` an instruction) or a status packet (``code`` the error byte)."""
    body = [ident & 0xFF, len(params) + 2, code & 0xFF, *(p & 0xFF for p in params)]
    return bytes([0xFF, 0xFF, *body, checksum(body)])


@dataclass(frozen=True)
class Packet:
    ident: int
    code: int  # the instruction, or in a status packet the error byte
    params: bytes


class Parser:
    """Turns a byte stream into packets. Garbage before a header is skipped; a packet with a bad
    checksum is dropped (as a servo drops it) and the search goes on from the byte after its
    header, so one corrupt packet never hides the next."""

    def __init__(self) -> None:
        self._buf = bytearray()
        self.dropped = 0  # packets with a bad checksum or an impossible length
        self.skipped = 0  # bytes that were not part of any packet

    def feed(self, data: bytes) -> Iterator[Packet]:
        buf = self._buf
        buf += data
        while True:
            start = buf.find(b"\xff\xff")
            if start < 0:
                keep = 1 if buf.endswith(b"\xff") else 0
                self.skipped += len(buf) - keep
                del buf[: len(buf) - keep]
                return
            if start:
                self.skipped += start
                del buf[:start]
            while len(buf) > 2 and buf[2] == 0xFF:  # FF FF FF ...: the header is the last pair
                del buf[0]
                self.skipped += 1
            if len(buf) < 4:
                return
            length = buf[3]
            if length < 2 or length > MAX_LENGTH:
                self.dropped += 1
                del buf[:2]
                continue
            total = length + 4
            if len(buf) < total:
                return
            body = buf[2 : total - 1]
            if checksum(body) != buf[total - 1]:
                self.dropped += 1
                del buf[:2]
                continue
            yield Packet(buf[2], buf[4], bytes(buf[5 : total - 1]))
            del buf[:total]
