"""MIDI notes fire cues: a note-on (velocity above 0, any channel) from a MIDI input
(``control/midi.py``'s ports by spec: a port's name, ``virtual:NAME`` or ``tcp:HOST:PORT``) is
queued for ``serve``'s loop as OSC's commands are, and there fires the cue whose ``note`` it is
(of the show served then: a show loaded over OSC brings its own notes). What is not a note-on is
counted and passed over.
"""

from __future__ import annotations

import os
import sys
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

from penpuppet.control.midi import Input, MidiError
from penpuppet.control.osc import Command

ALSA_SEQUENCER = "/dev/snd/seq"


@dataclass
class MidiCounts:
    received: int = 0  # messages
    notes: int = 0  # note-ons, queued
    ignored: int = 0  # every other message


class MidiCues:
    """Reads the input ``spec`` (on its port's thread); each note-on is given to ``submit`` as
    a ``note`` command (the note, and its sender ``("midi", channel)``). MidiError, one line,
    for an input that cannot be opened."""

    def __init__(self, spec: str, submit: Callable[[Command], bool]) -> None:
        if (
            not spec.startswith("tcp:")
            and sys.platform.startswith("linux")
            and not os.path.exists(ALSA_SEQUENCER)
        ):  # asked anyway, ALSA would print a complaint of its own on stderr first
            raise MidiError(
                f"{spec}: no MIDI system here (ALSA's sequencer, {ALSA_SEQUENCER}, is missing: "
                "modprobe snd-seq, or use tcp:HOST:PORT)"
            )
        self.submit = submit
        self.counts = MidiCounts()
        self.input = Input(spec, self._take)

    def _take(self, message: Any, arrival: float) -> None:
        self.handle(message)

    def handle(self, message: Any) -> None:
        self.counts.received += 1
        if message.type == "note_on" and message.velocity > 0:
            if self.submit(Command("note", (message.note,), ("midi", message.channel), False)):
                self.counts.notes += 1
            return
        self.counts.ignored += 1

    def close(self) -> None:
        self.input.close()
