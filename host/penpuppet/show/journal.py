"""Recording that survives a crash: samples go to a journal beside the show as they arrive.

The journal (``SHOW.json.journal``) is JSON lines: a header naming the layer and the take, then one
``[t, x, y, pressure, buttons, tilt_x, tilt_y]`` line a sample (``[t, v1, ..., vk]`` for a
channel take). It is flushed to disk at least every ``FLUSH_SECONDS``, so an abrupt kill loses at
most that much of the take. Finishing a take saves the show (atomically) and removes the journal;
opening a show that has a journal beside it recovers the take first (:func:`recover`), keeping
every whole line and dropping a torn last one. A recording holds a lock on its journal, so a show
opened while it records is read as it is, journal untouched.
"""

from __future__ import annotations

import contextlib
import fcntl
import json
import os
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

from penpuppet.perform.layers import Layer
from penpuppet.perform.takes import ChannelSamples, ChannelTake, DirectTake, PenTake, Samples, Take
from penpuppet.show.model import Show

JOURNAL_FORMAT = "penpuppet-journal"
FLUSH_SECONDS = 0.5


class Journal:
    """Appends samples to a journal file, syncing to disk at least every FLUSH_SECONDS."""

    def __init__(
        self, path: Path, header: dict[str, Any], clock: Callable[[], float] = time.monotonic
    ) -> None:
        self.path = path
        self._clock = clock
        self._file = open(path, "w", encoding="utf-8")  # noqa: SIM115 - kept open while recording
        # held while recording, so that opening the show elsewhere leaves a live journal alone
        fcntl.flock(self._file.fileno(), fcntl.LOCK_EX | fcntl.LOCK_NB)
        self._pending: list[str] = []
        self._file.write(json.dumps({"format": JOURNAL_FORMAT, "version": 1, **header}) + "\n")
        self._sync()

    def add(self, t: float, *values: float) -> None:
        self._pending.append("[" + ",".join(repr(float(v)) for v in (t, *values)) + "]\n")
        if self._clock() - self._synced_at >= FLUSH_SECONDS:
            self._sync()

    def _sync(self) -> None:
        if self._pending:
            self._file.write("".join(self._pending))
            self._pending.clear()
        self._file.flush()
        os.fsync(self._file.fileno())
        self._synced_at = self._clock()

    def close(self) -> None:
        if not self._file.closed:
            self._sync()
            self._file.close()

    def discard(self) -> None:
        self.close()
        with contextlib.suppress(FileNotFoundError):
            self.path.unlink()


def read_journal(path: Path) -> tuple[dict[str, Any], Samples | ChannelSamples | None]:
    """The header and the samples of a journal, up to its first torn or out-of-order line."""
    with open(path, "rb") as f:
        lines = f.read().split(b"\n")
    try:
        header = json.loads(lines[0])
    except (json.JSONDecodeError, UnicodeDecodeError, IndexError):
        raise ValueError(f"{path}: the journal's first line is not its header") from None
    if not isinstance(header, dict) or header.get("format") != JOURNAL_FORMAT:
        raise ValueError(f"{path}: not a penpuppet journal")
    take = header.get("take", {})
    width = 1 + len(take.get("channels", ())) if take.get("kind") == "channels" else 7
    rows: list[list[float]] = []
    for line in lines[1:]:
        try:
            row = json.loads(line)
        except (json.JSONDecodeError, UnicodeDecodeError):
            break
        if not (
            isinstance(row, list)
            and len(row) == width
            and all(isinstance(v, int | float) and not isinstance(v, bool) for v in row)
            and all(np.isfinite(row))
        ):
            break
        if rows and row[0] <= rows[-1][0]:
            break
        rows.append([float(v) for v in row])
    if not rows:
        return header, None
    a = np.array(rows)
    if take.get("kind") == "channels":
        return header, ChannelSamples.of(a[:, 0], a[:, 1:])
    a[:, 3] = np.clip(a[:, 3], 0.0, 1.0)
    a[:, 5:7] = np.clip(a[:, 5:7], -90.0, 90.0)
    return header, Samples.of(a[:, 0], a[:, 1], a[:, 2], a[:, 3], a[:, 4], a[:, 5], a[:, 6])


def take_from_header(header: dict[str, Any], samples: Samples | ChannelSamples) -> Take:
    take = header["take"]
    if take["kind"] == "channels":
        return ChannelTake(tuple(take["channels"]), float(take["start"]), samples)
    if take["kind"] == "pen":
        return PenTake(take["key_set"], float(take["start"]), samples)
    return DirectTake(take["joint"], float(take["start"]), samples)


def layer_from_header(header: dict[str, Any]) -> Layer:
    spec = header["layer"]
    mask = spec.get("mask")
    return Layer(
        spec["name"],
        (),
        None if mask is None else frozenset(mask),
        spec.get("mode", "override"),
        float(spec.get("weight", 1.0)),
        spec.get("weight_from"),
    )


def layer_header(layer: Layer) -> dict[str, Any]:
    return {
        "name": layer.name,
        "mask": None if layer.mask is None else sorted(layer.mask),
        "mode": layer.mode,
        "weight": layer.weight,
        "weight_from": layer.weight_from,
    }


def add_recorded(show: Show, header: dict[str, Any], samples: Samples) -> Show:
    name = header["layer"]["name"]
    try:
        layer = show.layer(name)
    except KeyError:
        layer = layer_from_header(header)
    return show.with_layer(layer.with_take(take_from_header(header, samples)))


def _being_written(path: Path) -> bool:
    """Whether a recording still holds the journal's lock."""
    with open(path, "rb") as f:
        try:
            fcntl.flock(f.fileno(), fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            return True
        fcntl.flock(f.fileno(), fcntl.LOCK_UN)
    return False


def recover(show_path: Path) -> int:
    """Fold a journal left beside ``show_path`` into the show; returns the samples recovered."""
    from penpuppet.show.files import journal_path, load_show_file, save_show

    jpath = journal_path(show_path)
    if not jpath.exists() or _being_written(jpath):
        return 0
    header, samples = read_journal(jpath)
    if samples is None:
        jpath.unlink()
        return 0
    show = load_show_file(show_path)
    save_show(add_recorded(show, header, samples), show_path)
    jpath.unlink()
    return len(samples)
