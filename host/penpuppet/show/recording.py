"""Recording a take into a show file, journaled while it lasts (see ``journal``)."""

from __future__ import annotations

import time
from collections.abc import Callable
from pathlib import Path

import numpy as np

from penpuppet.perform.layers import Layer
from penpuppet.perform.takes import ChannelSamples, ChannelTake, DirectTake, PenTake, Samples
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
        channels: tuple[str, ...] | None = None,
        clock: Callable[[], float] = time.monotonic,
    ) -> None:
        if sum(x is not None for x in (key_set, joint, channels)) != 1:
            raise ValueError("a take drives a key set, a joint, or channels")
        self.channels = channels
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
        if channels is not None:
            take = {"kind": "channels", "channels": list(channels), "start": start}
        elif key_set is not None:
            take = {"kind": "pen", "key_set": key_set, "start": start}
        else:
            take = {"kind": "direct", "joint": joint, "start": start}
        self._journal = Journal(
            journal_path(self.path),
            {"layer": layer_header(show.layer(layer.name)), "take": take},
            clock,
        )
        self._rows: list[tuple[float, ...]] = []

    def add(
        self,
        t: float,
        x: float,
        y: float,
        pressure: float,
        buttons: int,
        tilt_x: float = 0.0,
        tilt_y: float = 0.0,
    ) -> bool:
        """Adds a sample; one not later than the last is dropped (returns False)."""
        if self._rows and t <= self._rows[-1][0]:
            return False
        self._rows.append((t, x, y, pressure, buttons, tilt_x, tilt_y))
        self._journal.add(t, x, y, pressure, buttons, tilt_x, tilt_y)
        return True

    def add_values(self, t: float, values: list[float]) -> bool:
        """Adds a sample of a channel take: one value per channel, in pose units."""
        if self._rows and t <= self._rows[-1][0]:
            return False
        self._rows.append((t, *values))
        self._journal.add(t, *values)
        return True

    def __len__(self) -> int:
        return len(self._rows)

    def finish(self) -> Show:
        """The show with the take added, saved; an empty take leaves the show as it was."""
        if self._rows and self.channels is not None:
            rows = np.array(self._rows)
            take = ChannelTake(
                self.channels, self.start, ChannelSamples.of(rows[:, 0], rows[:, 1:])
            )
            self.show = self.show.with_take(self.layer_name, take)
            save_show(self.show, self.path)
        elif self._rows:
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
