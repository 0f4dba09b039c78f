"""MIDI 1.0 bytes as they come off a cable or a socket, parsed into messages.

The rules a parser of a live stream must keep (MIDI 1.0, "Data Format"): a system real-time
byte (F8 to FF: clock, start, active sensing...) may come anywhere, even between the bytes of
another message, which goes on around it; channel messages may omit their status byte while it
repeats (running status), which system common messages and SysEx cancel; a status byte cuts
short a message (a SysEx too) that is not complete; data bytes with no status are dropped.

Only the kinds a caller asks for become ``mido.Message`` objects (building one costs
microseconds, and a flood of notes must not starve a timecode); the rest are counted.
"""

from __future__ import annotations

from collections.abc import Collection, Iterator
from typing import Any

import mido

# status byte (high nibble for channel messages) -> (mido's type, data bytes)
_CHANNEL = {
    0x80: ("note_off", 2),
    0x90: ("note_on", 2),
    0xA0: ("polytouch", 2),
    0xB0: ("control_change", 2),
    0xC0: ("program_change", 1),
    0xD0: ("aftertouch", 1),
    0xE0: ("pitchwheel", 2),
}
_COMMON = {0xF1: ("quarter_frame", 1), 0xF2: ("songpos", 2), 0xF3: ("song_select", 1)}
_COMMON_EMPTY = {0xF6: "tune_request"}
_REAL_TIME = {
    0xF8: "clock",
    0xFA: "start",
    0xFB: "continue",
    0xFC: "stop",
    0xFE: "active_sensing",
    0xFF: "reset",
}
SYSEX_MAX = 4096  # bytes: a longer SysEx is dropped (none of ours is longer than 10)


class WireParser:
    """``feed(data)`` yields the messages of the kinds in ``kinds`` (mido's type names; all
    kinds when None), in the order their last byte came; ``skipped`` counts the others,
    ``dropped`` the bytes that made no message."""

    def __init__(self, kinds: Collection[str] | None = None) -> None:
        self.kinds = None if kinds is None else frozenset(kinds)
        self.skipped = 0
        self.dropped = 0
        self._status = 0  # the message being read (0: none)
        self._running = 0  # the channel status that data bytes may repeat
        self._need = 0
        self._data: list[int] = []
        self._sysex: list[int] | None = None

    def _wanted(self, kind: str) -> bool:
        if self.kinds is None or kind in self.kinds:
            return True
        self.skipped += 1
        return False

    def feed(self, data: bytes) -> Iterator[Any]:
        for byte in data:
            if byte >= 0xF8:  # real time: anywhere, alone, nothing else disturbed
                kind = _REAL_TIME.get(byte)
                if kind is None:
                    self.dropped += 1
                elif self._wanted(kind):
                    yield mido.Message(kind)
                continue
            if self._sysex is not None:
                if byte < 0x80:
                    if len(self._sysex) < SYSEX_MAX:
                        self._sysex.append(byte)
                    continue
                sysex, self._sysex = self._sysex, None
                if byte == 0xF7:
                    if len(sysex) < SYSEX_MAX and self._wanted("sysex"):
                        yield mido.Message("sysex", data=sysex)
                    elif len(sysex) >= SYSEX_MAX:
                        self.dropped += len(sysex)
                    continue
                self.dropped += len(sysex) + 1  # cut short by a status byte: read it below
            if byte >= 0x80:
                if self._status:
                    self.dropped += 1 + len(self._data)  # cut short
                self._status, self._data = 0, []
                if byte == 0xF0:
                    self._sysex, self._running = [], 0
                elif byte < 0xF0:
                    self._status = self._running = byte
                    self._need = _CHANNEL[byte & 0xF0][1]
                elif byte in _COMMON:
                    self._status, self._need, self._running = byte, _COMMON[byte][1], 0
                elif byte in _COMMON_EMPTY:
                    self._running = 0
                    if self._wanted(_COMMON_EMPTY[byte]):
                        yield mido.Message(_COMMON_EMPTY[byte])
                else:  # F4, F5 (undefined) or a stray F7
                    self._running = 0
                    self.dropped += 1
                continue
            if not self._status:
                if not self._running:
                    self.dropped += 1
                    continue
                self._status = self._running  # running status
                self._need = _CHANNEL[self._running & 0xF0][1]
            self._data.append(byte)
            if len(self._data) < self._need:
                continue
            status, data_bytes = self._status, self._data
            self._status, self._data = 0, []
            kind = (_CHANNEL[status & 0xF0] if status < 0xF0 else _COMMON[status])[0]
            if self._wanted(kind):
                yield mido.Message.from_bytes([status, *data_bytes])
