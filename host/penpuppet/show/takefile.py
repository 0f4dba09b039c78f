"""Take files (``penpuppet-take``): one take on its own, as ``penpuppet lipsync`` writes it, with
what it was made from and, for lip sync, the mouth shapes. The take is stored exactly as a show
stores one (``samples.take_to_dict``), so adding it to a show changes nothing in it."""

from __future__ import annotations

import os
from dataclasses import dataclass
from typing import Any

from penpuppet.fileio import Checker, dumps, read_document, write_atomic
from penpuppet.fileio.read import parse_json, shown_path
from penpuppet.perform.takes import ChannelTake
from penpuppet.show.samples import TIME_LIMIT, decode_channel_take, take_to_dict

TAKE_FORMAT = "penpuppet-take"
VERSION = 1
METHODS = ("shapes", "loudness")  # lip sync's mouth shapes, or the loudness jaw
SHAPE_NAMES = "ABCDEFGHX"
MAX_TEXT = 100_000  # characters of a line's text


@dataclass(frozen=True)
class TakeFile:
    take: ChannelTake
    rig: str  # the rig's name the take was made for
    audio: str  # the sound it was made from, as it was given
    method: str  # one of METHODS
    text: str | None = None  # the line's text it was aligned to, if any
    shapes: tuple[tuple[float, str], ...] = ()  # (t, shape) cues of lip sync


def take_file_to_dict(tf: TakeFile) -> dict[str, Any]:
    return {
        "format": TAKE_FORMAT,
        "version": VERSION,
        "rig": tf.rig,
        "audio": tf.audio,
        "method": tf.method,
        "text": tf.text,
        "shapes": [{"t": t, "shape": s} for t, s in tf.shapes],
        "take": take_to_dict(tf.take),
    }


def take_file_from_dict(data: Any, source: str | None = None) -> TakeFile:
    check = Checker()
    if not check.header(data, TAKE_FORMAT, VERSION):
        raise check.error(source)
    keys = {"format", "version", "rig", "audio", "method", "text", "shapes", "take"}
    check.unknown_keys(data, keys, "$")
    for key in keys - set(data):
        check.add(f"$.{key}", "missing")
    rig, audio, method, text = (data.get(k) for k in ("rig", "audio", "method", "text"))
    check.name(rig, "$.rig")
    if not (isinstance(audio, str) and 0 < len(audio) <= 4096 and "\0" not in audio):
        check.add("$.audio", "expected the sound's path (1 to 4096 characters)")
    if method not in METHODS:
        check.add("$.method", f"expected one of {', '.join(METHODS)}, got {method!r}")
    if text is not None and not (isinstance(text, str) and len(text) <= MAX_TEXT):
        check.add("$.text", f"expected null or a text of at most {MAX_TEXT} characters")
    shapes: list[tuple[float, str]] = []
    for i, cue in enumerate(check.list_of(data.get("shapes", []), "$.shapes")):
        here = f"$.shapes[{i}]"
        if not check.obj(cue, here, {"t", "shape"}):
            continue
        t, shape = cue.get("t"), cue.get("shape")
        if shape not in tuple(SHAPE_NAMES):
            check.add(f"{here}.shape", f"expected one of {', '.join(SHAPE_NAMES)}, got {shape!r}")
        elif check.number(t, f"{here}.t", 0.0, TIME_LIMIT):
            if shapes and t <= shapes[-1][0]:
                check.add(f"{here}.t", "cues must come in increasing time")
            shapes.append((float(t), shape))
    take = None
    raw = data.get("take")
    if check.obj(raw, "$.take", {"kind", "channels", "start", "samples"}):
        if raw.get("kind") != "channels":
            check.add("$.take.kind", f"expected 'channels', got {raw.get('kind')!r}")
        elif check.number(raw.get("start", 0.0), "$.take.start", 0.0, TIME_LIMIT):
            found = decode_channel_take(check, None, raw, "$.take")
            take = found if isinstance(found, ChannelTake) else None
    check.raise_any(source)
    assert take is not None and isinstance(rig, str) and isinstance(audio, str)
    return TakeFile(take, rig, audio, str(method), text, tuple(shapes))


def dumps_take_file(tf: TakeFile) -> str:
    return dumps(take_file_to_dict(tf))


def load_take_file(path: str | os.PathLike[str]) -> TakeFile:
    return take_file_from_dict(read_document(path), shown_path(path))


def save_take_file(tf: TakeFile, path: str | os.PathLike[str]) -> None:
    """Written whole or not at all, checked first by the reader; only a take file is replaced."""
    shown = shown_path(path)

    def validate(raw: bytes) -> None:
        take_file_from_dict(parse_json(raw.decode("utf-8"), shown), shown)

    write_atomic(path, dumps_take_file(tf), validate, kind=TAKE_FORMAT)
