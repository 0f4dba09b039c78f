"""E1.31 data packets as a receiver reads them (ANSI E1.31-2018 section 4), independently of
the ``sacn`` package that makes ours: the output's twin (``sim.py``) and sACN input
(``control/sacn_in.py``) decode with it.

Taken: data packets of level data (start code 0) whose every field is as E1.31 has it: the
root layer's preamble, identifier and vector, the framing layer's vector and lengths, a
universe 1..63999, the DMP layer's address type 0xA1, first address 0, increment 1 and a value
count that fits the packet. Anything else (discovery and sync packets, other start codes,
malformed or truncated ones) is None.
"""

from __future__ import annotations

import struct

from penpuppet.puppet.dmx.receiver import Frame

ACN_ID = b"ASC-E1.17\x00\x00\x00"
VECTOR_ROOT_DATA = 0x00000004
VECTOR_FRAMING_DATA = 0x00000002
VECTOR_DMP_SET_PROPERTY = 0x02
HEADER = 126  # bytes before slot 1


def _length(data: bytes, at: int) -> int:
    """A PDU's length from its flags-and-length field (the flags must be 0x7)."""
    (value,) = struct.unpack_from("!H", data, at)
    return value & 0x0FFF if value >> 12 == 0x7 else -1


def decode(data: bytes) -> Frame | None:
    """One E1.31 data packet, or None for anything else."""
    n = len(data)
    if n < HEADER or n > HEADER + 512:
        return None
    preamble, postamble = struct.unpack_from("!HH", data, 0)
    if preamble != 0x0010 or postamble != 0 or data[4:16] != ACN_ID:
        return None
    if _length(data, 16) != n - 16 or struct.unpack_from("!I", data, 18)[0] != VECTOR_ROOT_DATA:
        return None
    if _length(data, 38) != n - 38 or struct.unpack_from("!I", data, 40)[0] != VECTOR_FRAMING_DATA:
        return None
    priority, sequence, options, universe = (
        data[108],
        data[111],
        data[112],
        data[113] << 8 | data[114],
    )
    if priority > 200 or not 1 <= universe <= 63999:
        return None
    if _length(data, 115) != n - 115 or data[117] != VECTOR_DMP_SET_PROPERTY or data[118] != 0xA1:
        return None
    first, increment, count = struct.unpack_from("!HHH", data, 119)
    if first != 0 or increment != 1 or count != n - 125 or data[125] != 0:
        return None
    name = data[44:108].split(b"\x00", 1)[0].decode("utf-8", "replace")
    return Frame(
        universe=universe,
        sequence=sequence,
        slots=bytes(data[HEADER:]),
        terminated=bool(options & 0x40),
        priority=priority,
        source=name,
        cid=bytes(data[22:38]),
        preview=bool(options & 0x80),
    )
