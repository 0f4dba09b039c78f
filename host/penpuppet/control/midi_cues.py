"""MIDI notes fire cues, and controllers move channels: a note-on (velocity above 0, any
channel) from a MIDI input (``control/midi.py``'s ports by spec: a port's name, ``virtual:NAME``
or ``tcp:HOST:PORT``) is queued for ``serve``'s loop as OSC's commands are, and there fires the
cue whose ``note`` it is (of the show served then: a show loaded over OSC brings its own notes).
A controller given a channel (``serve --midi-cc 7=jaw:0:35``) holds that channel live, as OSC's
``/penpuppet/channel`` does, its 0..127 spread over the fader's range: only its latest value
waits in the queue (a fader sends a stream; one of them queued at a time, read as it is taken),
so a moving fader never crowds the notes out. What is neither is counted and passed over.
"""

from __future__ import annotations

import threading
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from typing import Any

from penpuppet.control.midi import Input, MidiError
from penpuppet.control.osc import Command
from penpuppet.fileio import LIMIT

CONTROLLERS = range(120)  # 120 to 127 are the channel mode messages (all notes off...)


@dataclass(frozen=True)
class Fader:
    """A controller's 0..127 as ``channel``'s value from ``low`` (0) to ``high`` (127): a
    joint's in degrees, ``root_x``/``root_y``'s in rig units (OSC's ``/penpuppet/channel``)."""

    channel: str
    low: float
    high: float

    def value(self, cc_value: int) -> float:
        return self.low + (self.high - self.low) * cc_value / 127.0


def parse_fader(text: str) -> tuple[int, Fader]:
    """``CC=CHANNEL:LOW:HIGH`` (``7=jaw:0:35``); ValueError saying what is wrong."""
    cc, eq, rest = text.partition("=")
    parts = rest.split(":")
    if not eq or len(parts) != 3 or not parts[0]:
        raise ValueError(f"expected CC=CHANNEL:LOW:HIGH (7=jaw:0:35), got {text!r}")
    if not cc.strip().isdigit() or int(cc) not in CONTROLLERS:
        raise ValueError(f"{text!r}: a controller is a number from 0 to 119, not {cc!r}")
    try:
        low, high = float(parts[1]), float(parts[2])
    except ValueError:
        raise ValueError(f"{text!r}: LOW and HIGH are numbers") from None
    if not (abs(low) <= LIMIT and abs(high) <= LIMIT) or low == high:
        raise ValueError(f"{text!r}: LOW and HIGH are two different numbers within {LIMIT:g}")
    return int(cc), Fader(parts[0], low, high)


@dataclass
class MidiCounts:
    received: int = 0  # messages
    notes: int = 0  # note-ons, queued
    ignored: int = 0  # every other message
    controls: int = 0  # controller values received for a fader (queued, or folded into one)


class MidiCues:
    """Reads the input ``spec`` (on its port's thread); each note-on is given to ``submit`` as
    a ``note`` command (the note, and its sender ``("midi", channel)``), and each value of a
    controller in ``faders`` becomes its fader's: a ``fader`` command (the controller) asks for
    it with ``fader_value``. MidiError, one line, for an input that cannot be opened."""

    def __init__(
        self,
        spec: str,
        submit: Callable[[Command], bool],
        faders: Mapping[int, Fader] | None = None,
        say: Callable[[str], None] | None = None,
    ) -> None:
        if not spec.strip():
            raise MidiError(
                "--midi: expected a MIDI port (its name, virtual:NAME or tcp:HOST:PORT)"
            )
        self.submit = submit
        self.faders = dict(faders or {})
        self.counts = MidiCounts()
        self._lock = threading.Lock()
        self._latest: dict[int, int] = {}  # controller -> its latest value, not yet taken
        self.input = Input(spec, self._take, say=say)

    def _take(self, message: Any, arrival: float) -> None:
        self.handle(message)

    def handle(self, message: Any) -> None:
        self.counts.received += 1
        if message.type == "note_on" and message.velocity > 0:
            if self.submit(Command("note", (message.note,), ("midi", message.channel), False)):
                self.counts.notes += 1
            return
        if message.type == "control_change" and message.control in self.faders:
            self.counts.controls += 1
            with self._lock:
                queued = message.control in self._latest
                self._latest[message.control] = message.value
            if not queued and not self.submit(
                Command("fader", (message.control,), ("midi", message.channel), False)
            ):
                with self._lock:  # the queue is full: the next value tries again
                    self._latest.pop(message.control, None)
            return
        self.counts.ignored += 1

    def fader_value(self, cc: int) -> tuple[str, float]:
        """The fader's channel and the latest value its controller sent (KeyError: none
        waiting); from here on a new value queues again."""
        with self._lock:
            value = self._latest.pop(cc)
        fader = self.faders[cc]
        return fader.channel, fader.value(value)

    def close(self) -> None:
        self.input.close()
