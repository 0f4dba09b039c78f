"""A take being recorded in the app, and where its samples go as they are performed.

A take is handed, sample by sample, to a :class:`TakeSink` that the app gives the session
(``Session.recorder``): the app's sink is the show journal, so that a crash loses nothing that
was performed. Without one (the tests, a script) the take lives in memory only.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any, Protocol

from penpuppet.gui.document import State
from penpuppet.perform.layers import Layer
from penpuppet.show.model import Show


class TakeSink(Protocol):
    """Where a take's samples go as they are performed (the app's: the show journal)."""

    def add(self, t: float, *values: float) -> None:
        """One sample: the time from the take's start, then x, y, pressure, buttons, tilt."""

    def finish(self, show: Show | None) -> None:
        """The recording ended: ``show`` is the document with the take in it (None: no take
        was kept, or the document is not a show)."""


# the app's recorder: given the show as the take starts (its layer made), the layer, and what
# the take drives (``{"kind": "pen", "key_set": ..., "start": ...}`` or ``{"kind": "direct",
# "joint": ..., "start": ...}``, as a journal header has it), a sink, or None to record in memory
Recorder = Callable[[Show, Layer, dict[str, Any]], "TakeSink | None"]


@dataclass
class Recording:
    """A take being recorded: its layer, what it drives, where it starts, its samples so far,
    and the document and undo depth from before it (the whole recording is one edit).
    ``armed``: nothing performed yet; the take's clock starts at the first stroke."""

    layer: str
    start: float
    key_set: str | None = None
    joint: str | None = None
    state0: State | None = None
    depth: int = 0
    redo: list[State] = field(default_factory=list)
    rows: list[tuple[float, ...]] = field(default_factory=list)
    sink: TakeSink | None = None
    armed: bool = True
