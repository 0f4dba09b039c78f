"""MIDI timecode: read it, chase it, send it. Pure: messages and their arrival times in, a show
time out; the ports are the caller's.

MTC carries a position as eight quarter-frame messages (``F1 0nnn dddd``: piece ``nnn`` of
frames, seconds, minutes and hours, the last piece with the rate), four a frame, so one
position takes two frames to send; the position is that of the frame its first piece was sent
in. A full-frame SysEx (``F0 7F 7F 01 01 hh mm ss ff F7``) locates without running (a sender
parked or cued). Rates: 24, 25, 29.97 drop-frame and 30 frames a second; the frame arithmetic
(drop-frame labels) is the ``timecode`` package's.

``Chase`` turns them into the show's time on this machine's clock:

- **waiting** until one whole position has come in order (8 quarter frames: at most 15 from
  any phase, 160 ms at 24 fps), then **locked**: the show time runs on the local clock from
  an offset that each quarter frame nudges (a small gain: a MIDI interface's millisecond of
  jitter does not shake the puppet) and resets at once when it is more than ``max_drift`` away
  (the sender jumped);
- **freewheel** when quarter frames stop (a cable, a stopped sender): the time runs on for
  ``freewheel`` seconds, then **stopped**, the time held where the timecode was last heard
  (not where freewheeling took it), until the next lock;
- a show crossing midnight runs on: show times are read within half a day of ``start``;
- **located** on a full frame: the time is that position, held;
- quarter frames running backwards (a sender rewinding) unlock it: the show does not play in
  reverse.

``Sender`` makes the quarter frames (and full frames) for a show's time, so that other tools
follow penpuppet.
"""

from __future__ import annotations

import functools
from collections.abc import Iterator
from dataclasses import dataclass
from typing import Any, Literal

from timecode import Timecode

QUARTER_FRAME = 0xF1
RATES = {0: "24", 1: "25", 2: "29.97", 3: "30"}  # the rate bits: the timecode package's names
FPS = {0: 24.0, 1: 25.0, 2: 30000 / 1001, 3: 30.0}
RATE_CODES = {"24": 0, "25": 1, "29.97": 2, "29.97df": 2, "30": 3}

State = Literal["waiting", "locked", "freewheel", "stopped", "located"]


@dataclass(frozen=True)
class Position:
    """A timecode: its fields, the rate bits, and the frame's count from 00:00:00:00."""

    hours: int
    minutes: int
    seconds: int
    frames: int
    rate: int

    @property
    def frame_number(self) -> int:
        label = f"{self.hours:02d}:{self.minutes:02d}:{self.seconds:02d}:{self.frames:02d}"
        return int(Timecode(RATES[self.rate], label).frame_number)

    @property
    def time(self) -> float:
        """Seconds from 00:00:00:00 to this frame's start."""
        return self.frame_number / FPS[self.rate]

    def __str__(self) -> str:
        sep = ";" if self.rate == 2 else ":"
        return f"{self.hours:02d}:{self.minutes:02d}:{self.seconds:02d}{sep}{self.frames:02d}"


def position_of(frame_number: int, rate: int) -> Position:
    """The timecode of a frame counted from 00:00:00:00 (drop-frame labels at 29.97)."""
    tc = Timecode(RATES[rate], frames=frame_number % frames_a_day(rate) + 1)
    return Position(int(tc.hrs), int(tc.mins), int(tc.secs), int(tc.frs), rate)


@functools.cache
def frames_a_day(rate: int) -> int:
    return int(Timecode(RATES[rate], "23:59:59:00").frame_number) + round(FPS[rate])


def parse_position(text: str, rate: int) -> Position:
    """``HH:MM:SS:FF`` (``;`` before the frames is accepted too); ValueError says why not."""
    if ";" in text and rate != 2:
        raise ValueError(f"timecode {text!r}: ';' marks drop-frame timecode, which is 29.97")
    parts = text.replace(";", ":").split(":")
    if len(parts) != 4 or not all(p.isdigit() for p in parts):
        raise ValueError(f"timecode {text!r}: expected HH:MM:SS:FF")
    h, m, s, f = (int(p) for p in parts)
    if h > 23 or m > 59 or s > 59 or f >= round(FPS[rate]):
        raise ValueError(f"timecode {text!r}: a field is out of range at {FPS[rate]:g} fps")
    if rate == 2 and m % 10 != 0 and s == 0 and f < 2:
        raise ValueError(f"timecode {text!r}: frames 0 and 1 are dropped at this minute")
    return Position(h, m, s, f, rate)


def quarter_frames(p: Position) -> list[int]:
    """The eight data bytes of a position's quarter frames, piece 0 first."""
    nibbles = [
        p.frames & 0x0F,
        p.frames >> 4 & 0x01,
        p.seconds & 0x0F,
        p.seconds >> 4 & 0x03,
        p.minutes & 0x0F,
        p.minutes >> 4 & 0x03,
        p.hours & 0x0F,
        (p.hours >> 4 & 0x01) | p.rate << 1,
    ]
    return [piece << 4 | value for piece, value in enumerate(nibbles)]


def full_frame(p: Position) -> list[int]:
    """The full-frame SysEx's data (without F0 and F7)."""
    return [0x7F, 0x7F, 0x01, 0x01, p.rate << 5 | p.hours, p.minutes, p.seconds, p.frames]


def _decode(nibbles: list[int]) -> Position | None:
    if nibbles[1] & 0x0E or nibbles[3] & 0x0C or nibbles[5] & 0x0C or nibbles[7] & 0x08:
        return None  # bits MTC keeps at 0 (a frame count of 40 is no timecode): ignored
    frames = nibbles[0] | (nibbles[1] & 0x01) << 4
    seconds = nibbles[2] | (nibbles[3] & 0x03) << 4
    minutes = nibbles[4] | (nibbles[5] & 0x03) << 4
    hours = nibbles[6] | (nibbles[7] & 0x01) << 4
    rate = nibbles[7] >> 1 & 0x03
    if hours > 23 or minutes > 59 or seconds > 59 or frames >= round(FPS[rate]):
        return None  # not a timecode: ignored
    if rate == 2 and minutes % 10 != 0 and seconds == 0 and frames < 2:
        return None  # a dropped label
    return Position(hours, minutes, seconds, frames, rate)


class Chase:
    """The show's time from MTC messages, on the caller's clock (see the module's docstring).

    ``start`` is the timecode at the show's zero (01:00:00:00 is common); ``max_drift`` and
    ``freewheel`` are in seconds. Feed every MIDI message with its arrival time (``feed``);
    ask the time at any moment (``time``)."""

    GAIN = 0.05  # of each quarter frame's error taken into the offset

    def __init__(self, start: float = 0.0, max_drift: float = 0.1, freewheel: float = 0.5) -> None:
        if not (max_drift > 0 and freewheel >= 0):
            raise ValueError("max drift must be above 0 and freewheel at least 0")
        self.start = start
        self.max_drift = max_drift
        self.freewheel = freewheel
        self.state: State = "waiting"
        self.rate: int | None = None
        self.position: Position | None = None  # the last whole one read
        self.locks = 0  # times it locked
        self.jumps = 0  # resets beyond max_drift while locked
        self.ignored = 0  # messages that were not MTC or not a timecode
        self.first_at: float | None = None  # the first quarter frame's arrival
        self.locked_at: float | None = None  # when it first locked
        self._nibbles: list[int | None] = [None] * 8
        self._last_piece: int | None = None
        self._complete = False  # every piece of this position so far came, from piece 0 on
        self._base = 0.0  # while locked: the show time of this position's piece 0
        self._offset = 0.0  # show time = arrival + offset, while running
        self._heard = 0.0  # the last quarter frame's arrival
        self._held = 0.0  # the time while stopped or located

    # -- in --------------------------------------------------------------------------------

    def feed(self, message: Any, at: float) -> None:
        """One MIDI message (a ``mido.Message``), as it came at ``at``; anything but MTC is
        ignored (and counted)."""
        kind = getattr(message, "type", None)
        if kind == "quarter_frame":
            self._quarter(int(message.frame_type) & 7, int(message.frame_value) & 15, at)
        elif kind == "sysex":
            data = list(message.data)
            if len(data) == 8 and data[:4] == [0x7F, 0x7F, 0x01, 0x01]:
                self._full(data[4:], at)
            else:
                self.ignored += 1
        else:
            self.ignored += 1

    def _full(self, fields: list[int], at: float) -> None:
        if fields[0] & 0x80 or fields[1] > 59 or fields[2] > 59 or fields[3] > 29:
            self.ignored += 1  # a field out of its range (seconds 70): no position
            return
        rate = fields[0] >> 5 & 0x03
        nibbles = [
            fields[3] & 0x0F,
            fields[3] >> 4,
            fields[2] & 0x0F,
            fields[2] >> 4,
            fields[1] & 0x0F,
            fields[1] >> 4,
            fields[0] & 0x0F,
            (fields[0] >> 4 & 0x01) | rate << 1,
        ]
        p = _decode(nibbles)
        if p is None:
            self.ignored += 1
            return
        self.position, self.rate, self.state = p, p.rate, "located"
        self._held = self._show_time(p.time, p.rate)
        self._complete, self._last_piece = False, None
        self._nibbles = [None] * 8

    def _quarter(self, piece: int, value: int, at: float) -> None:
        if self.first_at is None:
            self.first_at = at
        last, self._last_piece = self._last_piece, piece
        if last is not None and piece == (last - 1) % 8:
            self._unlock(at)  # running backwards
            return
        if piece == 0:
            self._nibbles = [None] * 8
            self._complete = True
        elif last is None or piece != (last + 1) % 8:
            self._complete = False  # a piece lost: this position cannot be read
        self._nibbles[piece] = value
        if self.state == "locked" and self.rate is not None:
            fps = FPS[self.rate]
            if at - self._heard > 1.5 / fps:
                self.state = "freewheel"  # a gap: the count of quarter frames is lost
            elif piece != 7:  # (piece 7 is checked against the position it completes)
                self._nudge(self._base + piece / (4 * fps), at)
        if piece == 7 and self._complete:
            nibbles = [n for n in self._nibbles if n is not None]
            p = _decode(nibbles) if len(nibbles) == 8 else None
            if p is None:
                self.ignored += 1
                return
            self._whole(p, at)

    def _whole(self, p: Position, at: float) -> None:
        """A whole position read at its piece 7 (sent 7/4 frames after its frame began)."""
        fps = FPS[p.rate]
        self.position, self.rate = p, p.rate
        base = self._show_time(p.time, p.rate)
        here = base + 7 / (4 * fps)
        if self.state == "locked":
            self._nudge(here, at)
        else:  # (again) from waiting, freewheel, stopped or located: on from here
            self.state = "locked"
            self.locks += 1
            if self.locked_at is None:
                self.locked_at = at
            self._offset = here - at
            self._heard = at
        self._base = base + 2 / fps  # the next position's piece 0: two frames on

    def frame(self, p: Position, at: float, heard: float | None = None) -> None:
        """A whole position whose frame began at ``at`` (LTC: each frame decoded, and when
        its first bit was heard), and came whole at ``heard`` (its last bit: what says the
        timecode still runs): it locks, nudges and jumps as MTC's positions do."""
        self._nibbles, self._last_piece, self._complete = [None] * 8, None, False
        self.position, self.rate = p, p.rate
        here = self._show_time(p.time, p.rate)
        if self.first_at is None:
            self.first_at = at
        if self.state == "locked":
            self._nudge(here, at)
        else:
            self.state = "locked"
            self.locks += 1
            if self.locked_at is None:
                self.locked_at = at
            self._offset = here - at
            self._heard = at
        if heard is not None:
            self._heard = max(self._heard, heard)

    def backwards(self, at: float) -> None:
        """The timecode runs backwards (a deck rewinding): unlocked, held, as MTC's do."""
        self._unlock(at)

    def _show_time(self, timecode: float, rate: int) -> float:
        """A timecode's show time, within half a day of the start: timecode wraps at
        midnight, and a show that crosses it runs on (23:59:59:00 is a second before a show
        that starts at 00:00:00:00, not a day into it). A drop-frame day is 86.4 ms short
        of 86400 s."""
        day = frames_a_day(rate) / FPS[rate]
        return (timecode - self.start + day / 2) % day - day / 2

    def _nudge(self, here: float, at: float) -> None:
        self._heard = at
        error = here - (at + self._offset)
        if abs(error) > self.max_drift:
            self._offset += error  # the sender jumped: follow at once
            self.jumps += 1
        else:
            self._offset += self.GAIN * error

    def _unlock(self, at: float) -> None:
        if self.state in ("locked", "freewheel"):
            self._held = at + self._offset
            self.state = "stopped"
        self._complete = False

    # -- out -------------------------------------------------------------------------------

    def time(self, now: float) -> float | None:
        """The show's time at ``now`` (None before any lock or locate)."""
        if self.state in ("locked", "freewheel"):
            fps = FPS[self.rate] if self.rate is not None else 25.0
            silent = now - self._heard
            if silent > 1.5 / fps:  # more than a frame and a half without a quarter frame
                if silent > 1.5 / fps + self.freewheel:  # the sender stopped: where it did
                    self._held = self._heard + self._offset
                    self.state = "stopped"
                    self._complete = False
                    return self._held
                self.state = "freewheel"
            return now + self._offset
        if self.state in ("stopped", "located"):
            return self._held
        return None


class Sender:
    """MTC for a show's time: ``messages(t)`` gives the quarter frames due up to show time t
    (call it as the show plays, at least every quarter frame), ``locate(t)`` a full frame.
    ``start`` is the timecode at the show's zero."""

    def __init__(self, rate: int = 1, start: float = 0.0) -> None:
        if rate not in FPS:
            raise ValueError(f"MTC rate bits {rate}: expected 0 (24), 1 (25), 2 (29.97) or 3 (30)")
        self.rate, self.start = rate, start
        self._next: int | None = None  # the next quarter frame's count from zero
        self._bytes: list[int] = []

    def locate(self, t: float) -> list[int]:
        """The full frame's data for show time t; the quarter frames go on from there."""
        frame = int((t + self.start) * FPS[self.rate] + 1e-9)
        self._next = None
        return full_frame(position_of(frame, self.rate))

    def position_now(self, t: float) -> list[int]:
        """The full frame's data for show time t, the quarter frames going on as they were
        (for a receiver that joins midway)."""
        return full_frame(position_of(int((t + self.start) * FPS[self.rate] + 1e-9), self.rate))

    def messages(self, t: float) -> Iterator[tuple[float, int]]:
        """(show time it is due, data byte) of each quarter frame due by show time t."""
        fps = FPS[self.rate]
        quarter = int((t + self.start) * 4 * fps + 1e-9)
        if self._next is None:
            self._next = (quarter + 7) // 8 * 8  # begin at a whole position's first piece
        while self._next <= quarter:
            q = self._next
            piece = q % 8
            if piece == 0:
                self._bytes = quarter_frames(position_of(q // 4, self.rate))
            if self._bytes:
                yield q / (4 * fps) - self.start, self._bytes[piece]
            self._next += 1
