"""The show image of ``firmware/SHOWIMAGE.md``: encode, decode with every rule checked, and play.

Pure functions on plain data; ``build`` makes an image from a show. The firmware's C reader
implements the same document; ``firmware/showimage-vectors.txt`` holds byte-exact examples.
"""

from __future__ import annotations

import re
import struct
from collections.abc import Sequence
from dataclasses import dataclass

from penpuppet.puppet.link.protocol import crc16

MAGIC = b"PPSI"
VERSION = 1
TICK_MS = 20
MAX_CHANNELS = 12
MAX_CUES = 16
MAX_LENGTH = 32_768
MAX_DURATION = 0xFFFF
MAX_DT = 255
HEADER = struct.Struct("<4sBBBBHH")
CHANNEL = struct.Struct("<BBHHHHHH")
CUE = struct.Struct("<8sHHBB")
LOOP, POWER_UP, IDLE = 1, 2, 4
PINS = range(2, 14)  # a channel's, as CONFIG_CHANNEL
TRIGGER_PINS = range(2, 20)  # 14..19 are A0..A5
NAME = re.compile(r"[A-Za-z0-9_-]{1,8}")


class ImageError(ValueError):
    """An image that breaks a rule of SHOWIMAGE.md: says which, and where."""


@dataclass(frozen=True)
class ChannelConfig:
    ch: int
    pin: int
    min_us: int
    max_us: int
    max_speed: int  # us per second, 0: no limit
    rest_us: int


@dataclass(frozen=True)
class Cue:
    name: str
    start: int  # ticks
    end: int
    loop: bool = False
    power_up: bool = False
    idle: bool = False
    trigger: int = 0  # the pin that starts it when pulled low; 0 none

    @property
    def flags(self) -> int:
        return (
            (LOOP if self.loop else 0)
            | (POWER_UP if self.power_up else 0)
            | (IDLE if self.idle else 0)
        )


@dataclass(frozen=True)
class Keys:
    """A channel's keys: ticks (rising, from 0 to the duration) and pulses in half-us."""

    ticks: tuple[int, ...]
    values: tuple[int, ...]


@dataclass(frozen=True)
class ShowImage:
    channels: tuple[ChannelConfig, ...]
    keys: tuple[Keys, ...]  # one per channel, in the same order
    cues: tuple[Cue, ...]
    duration: int  # ticks
    tick_ms: int = TICK_MS

    def pulse(self, index: int, tick: int) -> int:
        """Channel ``index``'s pulse (half-us) at ``tick`` of the show, as a player computes it."""
        k = self.keys[index]
        tick = min(max(tick, 0), self.duration)
        lo, hi = 0, len(k.ticks) - 1
        while hi - lo > 1:  # the key at or before tick
            mid = (lo + hi) // 2
            if k.ticks[mid] <= tick:
                lo = mid
            else:
                hi = mid
        if k.ticks[lo] == tick or lo == len(k.ticks) - 1:
            return k.values[lo]
        a, b = k.ticks[lo], k.ticks[lo + 1]
        return k.values[lo] + _div_round((k.values[lo + 1] - k.values[lo]) * (tick - a), b - a)

    def pulses(self, tick: int) -> list[int]:
        return [self.pulse(i, tick) for i in range(len(self.channels))]


def _div_round(x: int, y: int) -> int:
    """x / y (y > 0) rounded half away from zero, as the C player computes it."""
    q = (2 * abs(x) + y) // (2 * y)
    return q if x >= 0 else -q


# -- encoding ---------------------------------------------------------------------------------


def _delta(d: int) -> bytes:
    if -64 <= d <= 63:
        return bytes([d & 0x7F])
    if not -16384 <= d <= 16383:
        raise ImageError(f"a delta of {d} half-us does not fit 15 bits")
    u = d & 0x7FFF
    return bytes([0x80 | (u >> 8), u & 0xFF])


def _stream(keys: Keys) -> bytes:
    out = bytearray(struct.pack("<H", keys.values[0]))
    for i in range(1, len(keys.ticks)):
        dt = keys.ticks[i] - keys.ticks[i - 1]
        if not 1 <= dt <= MAX_DT:
            raise ImageError(f"keys {dt} ticks apart: 1 to {MAX_DT}")
        out.append(dt)
        out += _delta(keys.values[i] - keys.values[i - 1])
    return bytes(out)


def encode(image: ShowImage) -> bytes:
    """The image's bytes; ``decode`` of them gives ``image`` back (every rule is checked)."""
    n, m = len(image.channels), len(image.cues)
    streams = [_stream(k) for k in image.keys]
    at = HEADER.size + CHANNEL.size * n + CUE.size * m
    table = bytearray()
    for c, s in zip(image.channels, streams, strict=True):
        table += CHANNEL.pack(c.ch, c.pin, c.min_us, c.max_us, c.max_speed, c.rest_us, at, len(s))
        at += len(s)
    for cue in image.cues:
        if not NAME.fullmatch(cue.name):  # packing would cut it to 8 bytes unseen
            raise ImageError(f"cue name {cue.name!r}: 1 to 8 of A-Z a-z 0-9 - _")
        table += CUE.pack(cue.name.encode("ascii"), cue.start, cue.end, cue.flags, cue.trigger)
    length = at + 2
    if length > MAX_LENGTH:
        raise ImageError(f"the image would be {length} bytes: at most {MAX_LENGTH}")
    body = (
        HEADER.pack(MAGIC, VERSION, n, image.tick_ms, m, length, image.duration)
        + bytes(table)
        + b"".join(streams)
    )
    crc = crc16(body)
    data = body + bytes([crc >> 8, crc & 0xFF])
    decode(data)  # what we write, we can read: the rules hold
    return data


# -- decoding ---------------------------------------------------------------------------------


def decode(data: bytes) -> ShowImage:
    """The image in ``data``, every rule of SHOWIMAGE.md checked: ImageError names the first
    broken one and its byte offset."""
    if len(data) < HEADER.size + 2:
        raise ImageError(f"{len(data)} bytes: too short for an image (at least {HEADER.size + 2})")
    magic, version, n, tick_ms, m, length, duration = HEADER.unpack_from(data)
    if magic != MAGIC:
        raise ImageError(f"byte 0: not a show image (magic {magic!r}, not {MAGIC!r})")
    if version != VERSION:
        raise ImageError(f"byte 4: version {version}; this reads version {VERSION}")
    if not 1 <= n <= MAX_CHANNELS:
        raise ImageError(f"byte 5: {n} channels: 1 to {MAX_CHANNELS}")
    if tick_ms != TICK_MS:
        raise ImageError(f"byte 6: a tick of {tick_ms} ms: {TICK_MS}")
    if m > MAX_CUES:
        raise ImageError(f"byte 7: {m} cues: at most {MAX_CUES}")
    if length != len(data):
        raise ImageError(f"byte 8: length {length}, but the image holds {len(data)} bytes")
    if length > MAX_LENGTH:
        raise ImageError(f"byte 8: length {length}: at most {MAX_LENGTH}")
    want = crc16(data[:-2])
    got = (data[-2] << 8) | data[-1]
    if got != want:
        raise ImageError(f"byte {length - 2}: CRC 0x{got:04x}, the bytes give 0x{want:04x}")
    if duration < 1:
        raise ImageError("byte 10: a duration of 0 ticks")
    tables_end = HEADER.size + CHANNEL.size * n + CUE.size * m
    if tables_end > length - 2:
        raise ImageError(f"byte {HEADER.size}: the tables run past the image's end")
    channels, keys = _channels(data, n, duration, tables_end, length - 2)
    cues = _cues(data, HEADER.size + CHANNEL.size * n, m, duration, {c.pin for c in channels})
    return ShowImage(tuple(channels), tuple(keys), tuple(cues), duration, tick_ms)


def validate(data: bytes) -> None:
    """``decode``'s checks alone, for a writer that must not write what cannot be read."""
    decode(data)


def _channels(
    data: bytes, n: int, duration: int, streams_at: int, streams_end: int
) -> tuple[list[ChannelConfig], list[Keys]]:
    channels: list[ChannelConfig] = []
    keys: list[Keys] = []
    expected = streams_at
    for i in range(n):
        at = HEADER.size + CHANNEL.size * i
        ch, pin, lo, hi, speed, rest, offset, size = CHANNEL.unpack_from(data, at)
        where = f"channel entry {i} (byte {at})"
        if ch >= MAX_CHANNELS or (channels and ch <= channels[-1].ch):
            raise ImageError(f"{where}: channel {ch}: 0 to 11, rising, each once")
        if pin not in PINS or any(c.pin == pin for c in channels):
            raise ImageError(f"{where}: pin {pin}: 2 to 13, each channel its own")
        if lo < 100 or hi > 3000 or lo >= hi or not lo <= rest <= hi:
            raise ImageError(
                f"{where}: range {lo}..{hi} us, rest {rest}: min at least 100, max at most "
                "3000, min below max, rest between"
            )
        if offset != expected or offset + size > streams_end:
            raise ImageError(
                f"{where}: its stream at byte {offset}, {size} bytes: the streams follow the "
                f"tables in channel order, each right after the one before, within the image"
            )
        expected = offset + size
        config = ChannelConfig(ch, pin, lo, hi, speed, rest)
        channels.append(config)
        keys.append(_read_stream(data, offset, size, duration, config, i))
    if expected != streams_end:
        raise ImageError(f"byte {expected}: {streams_end - expected} bytes after the streams")
    return channels, keys


def _read_stream(
    data: bytes, offset: int, size: int, duration: int, c: ChannelConfig, index: int
) -> Keys:
    end = offset + size
    where = f"channel {c.ch}'s stream"
    if size < 2:
        raise ImageError(f"{where} (byte {offset}): {size} bytes, no first value")
    value = data[offset] | (data[offset + 1] << 8)
    ticks, values = [0], [value]
    at, tick = offset + 2, 0
    while True:
        if not 2 * c.min_us <= value <= 2 * c.max_us:
            raise ImageError(
                f"{where}, byte {at}: pulse {value / 2:g} us at tick {tick}, outside "
                f"{c.min_us}..{c.max_us} us"
            )
        if at == end:
            break
        dt = data[at]
        if dt == 0:
            raise ImageError(f"{where}, byte {at}: a key 0 ticks after the one before")
        if at + 1 >= end:
            raise ImageError(f"{where}, byte {at}: a key cut short at the stream's end")
        b = data[at + 1]
        if b < 0x80:
            d, step = (b ^ 0x40) - 0x40, 2
        else:
            if at + 2 >= end:
                raise ImageError(f"{where}, byte {at}: a key cut short at the stream's end")
            u = ((b & 0x7F) << 8) | data[at + 2]
            d, step = (u ^ 0x4000) - 0x4000, 3
        tick += dt
        if tick > duration:
            raise ImageError(f"{where}, byte {at}: a key at tick {tick}, past the show's end")
        value += d
        ticks.append(tick)
        values.append(value)
        at += step
    if tick != duration:
        raise ImageError(f"{where}: its keys end at tick {tick}, the show at {duration}")
    return Keys(tuple(ticks), tuple(values))


def _cues(data: bytes, at0: int, m: int, duration: int, channel_pins: set[int]) -> list[Cue]:
    cues: list[Cue] = []
    for i in range(m):
        at = at0 + CUE.size * i
        raw, start, end, flags, trigger = CUE.unpack_from(data, at)
        where = f"cue entry {i} (byte {at})"
        name = raw.rstrip(b"\0")
        if b"\0" in name or not NAME.fullmatch(name.decode("latin-1")):
            shown = raw.decode("latin-1").rstrip("\0").encode("unicode_escape").decode()
            raise ImageError(f"{where}: name '{shown}': 1 to 8 of A-Z a-z 0-9 - _, NUL-padded")
        if not start < end <= duration:
            raise ImageError(
                f"{where}: ticks {start}..{end}: start below end, end at most "
                f"the duration {duration}"
            )
        if flags & ~(LOOP | POWER_UP | IDLE):
            raise ImageError(f"{where}: flags 0x{flags:02x}: only bits 0, 1 and 2")
        if trigger and (trigger not in TRIGGER_PINS or trigger in channel_pins):
            raise ImageError(f"{where}: trigger pin {trigger}: 2 to 19 and not a channel's pin")
        cue = Cue(
            name.decode("ascii"),
            start,
            end,
            bool(flags & LOOP),
            bool(flags & POWER_UP),
            bool(flags & IDLE),
            trigger,
        )
        for other in cues:
            if other.name == cue.name:
                raise ImageError(f"{where}: a second cue named {cue.name!r}")
            if cue.trigger and other.trigger == cue.trigger:
                raise ImageError(f"{where}: pin {cue.trigger} already starts cue {other.name!r}")
            if cue.power_up and other.power_up:
                raise ImageError(f"{where}: a second power-up cue ({other.name!r} is one)")
            if cue.idle and other.idle:
                raise ImageError(f"{where}: a second idle cue ({other.name!r} is one)")
        cues.append(cue)
    return cues


def describe(image: ShowImage) -> Sequence[str]:
    """Lines for a person: what the image holds."""
    seconds = image.duration * image.tick_ms / 1000
    cues = f"{len(image.cues)} cue" + ("" if len(image.cues) == 1 else "s")
    channels = f"{len(image.channels)} channel" + ("" if len(image.channels) == 1 else "s")
    lines = [f"{channels}, {seconds:.2f} s, {cues}"]
    for c in image.cues:
        how = [w for w, on in (("loop", c.loop), ("power-up", c.power_up), ("idle", c.idle)) if on]
        if c.trigger:
            how.append(f"pin {c.trigger} low")
        start, end = c.start * image.tick_ms / 1000, c.end * image.tick_ms / 1000
        lines.append(
            f"cue {c.name}: {start:.2f}-{end:.2f} s" + (f" ({', '.join(how)})" if how else "")
        )
    return lines
