"""Take files: written whole and read back exactly, every problem located (issue 17)."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from penpuppet.fileio import FormatError
from penpuppet.perform.takes import ChannelSamples, ChannelTake
from penpuppet.show.takefile import (
    TakeFile,
    dumps_take_file,
    load_take_file,
    save_take_file,
    take_file_from_dict,
)

TAKE = ChannelTake(
    ("jaw",), 0.5, ChannelSamples.of(np.arange(5) * 0.01, -np.linspace(0.6, 1.1, 5).reshape(-1, 1))
)
FILE = TakeFile(TAKE, "skull", "voice.wav", "shapes", "Hello.", ((0.0, "X"), (0.02, "D")))


def test_a_take_file_round_trips_exactly(tmp_path: Path) -> None:
    path = tmp_path / "take.json"
    save_take_file(FILE, path)
    again = load_take_file(path)
    assert again.take.samples.equals(TAKE.samples) and again.take.start == 0.5
    assert (again.rig, again.audio, again.method, again.text) == (
        "skull",
        "voice.wav",
        "shapes",
        "Hello.",
    )
    assert again.shapes == FILE.shapes
    assert path.read_text() == dumps_take_file(again)


def problems(data: object) -> list[str]:
    with pytest.raises(FormatError) as err:
        take_file_from_dict(data, "bad.json")
    return [str(p) for p in err.value.problems]


def test_every_problem_is_located() -> None:
    good = json.loads(dumps_take_file(FILE))
    bad = {**good, "version": 2}
    assert problems(bad) == ["$.version: version 2 is newer than this penpuppet reads (1)"]
    bad = {**good, "method": "guess", "extra": 1}
    assert problems(bad) == [
        "$.extra: unknown key",
        "$.method: expected one of shapes, loudness, got 'guess'",
    ]
    bad = {
        **good,
        "shapes": [{"t": 0.1, "shape": "X"}, {"t": 0.05, "shape": "Q"}, {"t": 0.0, "shape": "A"}],
    }
    assert problems(bad) == [
        "$.shapes[1].shape: expected one of A, B, C, D, E, F, G, H, X, got 'Q'",
        "$.shapes[2].t: cues must come in increasing time",
    ]
    bad = {**good, "take": {**good["take"], "kind": "pen"}}
    assert problems(bad) == ["$.take.kind: expected 'channels', got 'pen'"]
    samples = {**good["take"]["samples"], "count": 4}
    bad = {**good, "take": {**good["take"], "samples": samples}}
    assert problems(bad) == [
        "$.take.samples.t: holds 5 values, expected 4",
        "$.take.samples.values: holds 5 values, expected 4",
    ]
    del bad["rig"]
    assert "$.rig: missing" in problems(bad)
