"""Recording a take into a show file, journaled while it lasts (see ``journal``)."""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from pathlib import Path

import numpy as np

from penpuppet.fileio import FileProblem, output_target
from penpuppet.perform.layers import Layer
from penpuppet.perform.takes import ChannelSamples, ChannelTake, DirectTake, PenTake, Samples
from penpuppet.show.files import save_show
from penpuppet.show.journal import (
    MAX_START,
    MAX_VALUE,
    Journal,
    JournalError,
    Lock,
    journal_path,
    layer_header,
)
from penpuppet.show.model import Show


class NotSaved(FileProblem):
    """A take that could not be saved into its show; it is kept in the journal."""


class Recorder:
    """Records one take into ``layer`` of ``show``, saved at ``path``.

    The journal is locked first (``lock``: a lock the caller took before it loaded the show),
    so a second recorder of the same show is refused before anything is written; then the
    show (with the layer, if new) is saved, so that a journal always has its show. ``add``
    takes samples with times relative to the take's start; ``finish`` adds the take, saves
    the show atomically and removes the journal. If that save fails, the journal stays, whole,
    for ``penpuppet recover``.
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
        lock: Lock | None = None,
    ) -> None:
        if sum(x is not None for x in (key_set, joint, channels)) != 1:
            raise ValueError("a take drives a key set, a joint, or channels")
        if not (math.isfinite(start) and 0 <= start <= MAX_START):
            raise ValueError(f"a take starts from 0 to {MAX_START:g} s, not at {start:g}")
        self.channels = channels
        output_target(path)  # an output that cannot be written is refused before anything
        self.path = Path(path)
        self.start = start
        self.key_set, self.joint = key_set, joint
        self.layer_name = layer.name
        try:
            show.layer(layer.name)
        except KeyError:
            show = show.with_layer(layer)
        self.show = show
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
            show=self.path,
            lock=lock,
        )
        self.warning: str | None = None  # the take is safe, but something else went wrong
        try:
            save_show(show, self.path)
        except BaseException:
            self._journal.discard()
            raise
        self._rows: list[tuple[float, ...]] = []
        self.finished = False

    @property
    def journal(self) -> Journal:
        return self._journal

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
        """Adds a sample; one not later than the last, or not finite, is dropped (returns
        False). Values are kept within what the show format stores. Raises JournalError when
        the journal cannot be written (the recording must stop)."""
        if not all(math.isfinite(v) for v in (t, x, y, pressure, buttons, tilt_x, tilt_y)):
            return False
        if t < 0 or (self._rows and t <= self._rows[-1][0]):
            return False
        row = (
            t,
            min(max(x, -MAX_VALUE), MAX_VALUE),
            min(max(y, -MAX_VALUE), MAX_VALUE),
            min(max(pressure, 0.0), 1.0),
            float(min(max(int(buttons), 0), 255)),
            min(max(tilt_x, -90.0), 90.0),
            min(max(tilt_y, -90.0), 90.0),
        )
        self._journal.add(*row)
        self._rows.append(row)
        return True

    def add_values(self, t: float, values: list[float]) -> bool:
        """Adds a sample of a channel take: one value per channel, in pose units."""
        if not (math.isfinite(t) and all(math.isfinite(v) for v in values)):
            return False
        if t < 0 or (self._rows and t <= self._rows[-1][0]):
            return False
        row = (t, *(min(max(v, -MAX_VALUE), MAX_VALUE) for v in values))
        self._journal.add(*row)
        self._rows.append(row)
        return True

    def __len__(self) -> int:
        return len(self._rows)

    def finish(self) -> Show:
        """The show with the take added, saved; an empty take leaves the show as it was.
        Raises NotSaved (the journal kept, whole) when the show cannot be saved."""
        if self.finished:
            return self.show
        self._journal.seal()  # synced: from here the journal is the take's safe copy
        show = self.show
        if self._rows and self.channels is not None:
            rows = np.array(self._rows)
            take = ChannelTake(
                self.channels, self.start, ChannelSamples.of(rows[:, 0], rows[:, 1:])
            )
            show = show.with_take(self.layer_name, take)
        elif self._rows:
            samples = Samples.from_rows(self._rows)
            take = (
                PenTake(self.key_set, self.start, samples)
                if self.key_set is not None
                else DirectTake(self.joint or "", self.start, samples)
            )
            show = show.with_take(self.layer_name, take)
        if self._rows:
            try:
                save_show(show, self.path)
            except FileProblem as e:
                self._journal.close()
                raise NotSaved(
                    self.path,
                    None,
                    f"the take ({len(self._rows)} samples) could not be saved: {e.message}; it "
                    f"is kept in {self._journal.path.name}: `penpuppet recover {self.path}` adds "
                    "it once the show can be written",
                ) from None
        self.show = show
        self.finished = True
        if self._journal.error is not None:
            self.warning = (
                f"the journal could not be kept on disk ({self._journal.error.strerror}); the "
                "take is saved all the same"
            )
        try:
            self._journal.discard()
        except JournalError as e:
            self.warning = f"the take is saved; its journal {e.message}"
        return show
