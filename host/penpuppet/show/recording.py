"""Recording a take into a show file, journaled while it lasts (see ``journal``)."""

from __future__ import annotations

import time
from collections.abc import Callable
from pathlib import Path

from penpuppet.perform.layers import Layer
from penpuppet.perform.takes import DirectTake, PenTake, Samples
from penpuppet.show.files import journal_path, save_show
from penpuppet.show.journal import Journal, layer_header
from penpuppet.show.model import Show


class Recorder:
    """Records one take into ``layer`` of ``show``, saved at ``path``.

    The show (with the layer, if new) is saved first, so that a journal always has its show.
    ``add`` takes samples with times relative to the take's start; ``finish`` adds the take,
    saves the show atomically and removes the journal.
    """

    def __init__(
        self,
        show: Show,
        path: str | Path,
        layer: Layer,
        *,
        start: float,
        key_set: str | None = None,
        joint: str | None = None,
        clock: Callable[[], float] = time.monotonic,
    ) -> None:
        if (key_set is None) == (joint is None):
            raise ValueError("a take drives either a key set or a joint")
        self.path = Path(path)
        self.start = start
        self.key_set, self.joint = key_set, joint
        self.layer_name = layer.name
        try:
            show.layer(layer.name)
        except KeyError:
            show = show.with_layer(layer)
        self.show = show
        save_show(show, self.path)
        take = (
            {"kind": "pen", "key_set": key_set, "start": start}
            if key_set is not None
            else {"kind": "direct", "joint": joint, "start": start}
        )
        self._journal = Journal(
            journal_path(self.path),
            {"layer": layer_header(show.layer(layer.name)), "take": take},
            clock,
        )
        self._rows: list[tuple[float, float, float, float, int]] = []

    def add(self, t: float, x: float, y: float, pressure: float, buttons: int) -> bool:
        """Adds a sample; one not later than the last is dropped (returns False)."""
        if self._rows and t <= self._rows[-1][0]:
            return False
        self._rows.append((t, x, y, pressure, buttons))
        self._journal.add(t, x, y, pressure, buttons)
        return True

    def __len__(self) -> int:
        return len(self._rows)

    def finish(self) -> Show:
        """The show with the take added, saved; an empty take leaves the show as it was."""
        if self._rows:
            samples = Samples.from_rows(self._rows)
            take = (
                PenTake(self.key_set, self.start, samples)
                if self.key_set is not None
                else DirectTake(self.joint or "", self.start, samples)
            )
            self.show = self.show.with_take(self.layer_name, take)
            save_show(self.show, self.path)
        self._journal.discard()
        return self.show
