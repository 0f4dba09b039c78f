"""The link protocol of ``firmware/PROTOCOL.md``: frames, the CRC, commands and replies.

Pure functions and a resynchronising parser; the serial driver sits on top. The C firmware
implements the same document (``firmware/src/core/link.c``); ``firmware/vectors.txt`` holds the
byte-exact examples both run.
"""

from __future__ import annotations

import struct
from collections.abc import Iterator, Sequence
from dataclasses import dataclass

SYNC = 0x7E
MIN_LEN, MAX_LEN = 5, 64
MAX_PAYLOAD = MAX_LEN - MIN_LEN
PROTOCOL_VERSION = 1

IDENTIFY, CONFIG_CHANNEL, SET_TARGETS, HOLD, RELAX, STATUS, FAILSAFE = range(1, 8)
IMAGE_WRITE, IMAGE_COMMIT, IMAGE_CLEAR = 8, 9, 10  # firmware 0.3 on: a show image into EEPROM
ERR_UNKNOWN, ERR_ARGUMENTS, ERR_CHANNEL, ERR_BUSY, ERR_IMAGE = 1, 2, 3, 4, 5
EEPROM_BYTES = 1024
MAX_IMAGE_WRITE = MAX_PAYLOAD - 3  # a command byte and an offset before the bytes
SHOW_STATUS = {  # STATUS_REPORT's ``show``: the image's status (SHOWIMAGE.md)
    0: "an image that plays",
    1: "no image",
    2: "not a show image",
    3: "an image of a version it does not read",
    4: "an image whose header breaks a rule",
    5: "an image whose CRC does not match",
    6: "an image whose channel table breaks a rule",
    7: "an image whose key stream breaks a rule",
    8: "an image whose cue table breaks a rule",
}
ACK, IDENTITY, STATUS_REPORT, ERROR = 0x80, 0x81, 0x86, 0x8F
NAMES = {
    IDENTIFY: "IDENTIFY",
    CONFIG_CHANNEL: "CONFIG_CHANNEL",
    SET_TARGETS: "SET_TARGETS",
    HOLD: "HOLD",
    RELAX: "RELAX",
    STATUS: "STATUS",
    FAILSAFE: "FAILSAFE",
    IMAGE_WRITE: "IMAGE_WRITE",
    IMAGE_COMMIT: "IMAGE_COMMIT",
    IMAGE_CLEAR: "IMAGE_CLEAR",
    ACK: "ACK",
    IDENTITY: "IDENTITY",
    STATUS_REPORT: "STATUS_REPORT",
    ERROR: "ERROR",
}
FAILSAFE_ACTIONS = {"hold": 0, "rest": 1, "relax": 2}


def _crc_byte(crc: int, byte: int) -> int:
    """One byte into the CRC, as avr-libc's ``_crc_ccitt_update`` does it."""
    b = (byte ^ crc) & 0xFF
    b = (b ^ (b << 4)) & 0xFF
    return (((b << 8) | (crc >> 8)) ^ (b >> 4) ^ (b << 3)) & 0xFFFF


# the update's effect of each byte value on the low byte, so that a byte is one lookup (the
# update is linear: crc' = (crc >> 8) ^ TABLE[(crc ^ byte) & 0xFF])
_CRC_TABLE = tuple(_crc_byte(0, i) for i in range(256))


def crc16(data: bytes | bytearray) -> int:
    """CRC-16/CCITT, bit-reflected, init 0xFFFF, no final xor (avr-libc ``_crc_ccitt_update``),
    a byte a table lookup (every frame's targets pass through it on their way to the wire)."""
    crc = 0xFFFF
    table = _CRC_TABLE
    for byte in data:
        crc = (crc >> 8) ^ table[(crc ^ byte) & 0xFF]
    return crc


def frame(seq: int, payload: bytes | bytearray) -> bytes:
    if len(payload) > MAX_PAYLOAD:
        raise ValueError(f"a payload holds at most {MAX_PAYLOAD} bytes, not {len(payload)}")
    head = bytes([MIN_LEN + len(payload), 0x10 | (seq & 0x0F)]) + bytes(payload)
    crc = crc16(head)
    return head + bytes([crc >> 8, crc & 0xFF, SYNC])


@dataclass(frozen=True)
class Frame:
    seq: int
    payload: bytes

    @property
    def command(self) -> int | None:
        return self.payload[0] if self.payload else None


class Parser:
    """Frames out of a byte stream; a bad frame is dropped up to the next 0x7E (a resync)."""

    def __init__(self) -> None:
        self._buf = bytearray()
        self.good = 0
        self.bad = 0
        self.resyncs = 0

    def feed(self, data: bytes | bytearray) -> Iterator[Frame]:
        buf = self._buf
        buf += data
        while buf:
            if buf[0] == SYNC:  # stray syncs between frames
                del buf[0]
                continue
            n = buf[0]
            if not MIN_LEN <= n <= MAX_LEN:
                self._resync()
                continue
            if len(buf) < n:
                return
            if (
                buf[n - 1] != SYNC
                or crc16(buf[: n - 3]) != (buf[n - 3] << 8 | buf[n - 2])
                or buf[1] & 0xF0 != 0x10
            ):
                self._resync()
                continue
            self.good += 1
            yield Frame(buf[1] & 0x0F, bytes(buf[2 : n - 3]))
            del buf[:n]

    def _resync(self) -> None:
        self.bad += 1
        self.resyncs += 1
        buf = self._buf
        at = buf.find(SYNC)
        del buf[: at + 1 if at >= 0 else len(buf)]


# -- commands ------------------------------------------------------------------------------------


def identify() -> bytes:
    return bytes([IDENTIFY])


def config_channel(
    ch: int, pin: int, min_us: int, max_us: int, max_speed: int, rest_us: int
) -> bytes:
    return struct.pack("<BBBHHHH", CONFIG_CHANNEL, ch, pin, min_us, max_us, max_speed, rest_us)


def set_targets(half_us: Sequence[int]) -> bytes:
    if len(half_us) > 28:
        raise ValueError("one frame carries at most 28 targets")
    return struct.pack(f"<BB{len(half_us)}H", SET_TARGETS, len(half_us), *half_us)


def hold() -> bytes:
    return bytes([HOLD])


def relax() -> bytes:
    return bytes([RELAX])


def status() -> bytes:
    return bytes([STATUS])


def failsafe(timeout_ms: int, action: str) -> bytes:
    return struct.pack("<BHB", FAILSAFE, timeout_ms, FAILSAFE_ACTIONS[action])


def image_write(offset: int, data: bytes) -> bytes:
    if not 1 <= len(data) <= MAX_IMAGE_WRITE:
        raise ValueError(f"an IMAGE_WRITE carries 1 to {MAX_IMAGE_WRITE} bytes, not {len(data)}")
    return struct.pack("<BH", IMAGE_WRITE, offset) + bytes(data)


def image_commit(length: int) -> bytes:
    return struct.pack("<BH", IMAGE_COMMIT, length)


def image_clear() -> bytes:
    return bytes([IMAGE_CLEAR])


# -- replies -------------------------------------------------------------------------------------


@dataclass(frozen=True)
class Identity:
    protocol: int
    fw_major: int
    fw_minor: int
    mcu: int
    channels: int
    build_id: int


FLAG_CONFIGURED, FLAG_FAILSAFE, FLAG_RELAXED = 1, 2, 4  # STATUS_REPORT's flags byte


@dataclass(frozen=True)
class StatusReport:
    good: int
    bad: int
    resyncs: int
    failsafes: int
    watchdog_resets: int
    uptime_ms: int
    flags: int
    replies_dropped: int = 0  # firmware 0.2 on; an older firmware's report ends before it
    # firmware 0.3 on (None before): standalone playback (SHOWIMAGE.md)
    show: int | None = None  # the image's status: 0 playable, 1 none, 2.. the rule it breaks
    cue: int | None = None  # the cue playing, 255 none
    show_tick: int = 0  # where it is, in 20 ms ticks of the show
    show_flags: int = 0  # bit 0 a cue plays, bit 1 paused (a host has the channels), bit 2 held

    @property
    def configured(self) -> bool:
        return bool(self.flags & FLAG_CONFIGURED)


Reply = bool | Identity | StatusReport | tuple[str, int]  # ACK, IDENTITY, STATUS_REPORT, ERROR


def parse_reply(payload: bytes) -> Reply:
    """ACK -> True, IDENTITY -> Identity, STATUS_REPORT -> StatusReport, ERROR -> ("error", n)."""
    if not payload:
        raise ValueError("an empty reply")
    code, rest = payload[0], payload[1:]
    try:
        if code == ACK and not rest:
            return True
        if code == IDENTITY:
            return Identity(*struct.unpack("<BBBBBI", rest))
        if code == STATUS_REPORT:  # fields may be appended: the ones known are read
            if len(rest) >= 28:
                return StatusReport(*struct.unpack_from("<IIIHHIBHBBHB", rest))
            if len(rest) >= 23:
                return StatusReport(*struct.unpack_from("<IIIHHIBH", rest))
            return StatusReport(*struct.unpack("<IIIHHIB", rest))
        if code == ERROR:
            (err,) = struct.unpack("<B", rest)
            return ("error", err)
    except struct.error:
        raise ValueError(f"reply 0x{code:02x} has {len(rest)} argument bytes") from None
    raise ValueError(f"unknown reply 0x{code:02x}")
