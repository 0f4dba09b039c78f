"""A seeded mutational fuzzer over every file kind penpuppet reads, and the commands that read them.

Each case takes a seed file of one kind (a bundled show or rig, a file the program wrote itself,
a real tablet's recording from ``../shared/tablets``), mutates it (byte flips, truncation,
splices, and mutations that know JSON, base64 sample columns, hid-recorder lines, PNG chunks and
SVG markup; audio files by their bytes), puts it in a fresh folder and runs one command on it in
this process, through ``penpuppet.cli.main``. It asserts what the program promises of bad input:

- ``main`` returns an exit code (an exception escaping it is a traceback), 0 or 1, within a
  generous time (a hang detector, not a measure);
- a failure says so in a ``penpuppet:`` line naming a file of the case, and never prints a
  traceback;
- no file is changed, added or removed unless that is the command's job (the export's output,
  the show ``live --record`` or ``recover`` saves, its journal), and a show a command saved
  loads.

Case ``i`` of run ``seed`` depends on nothing else, so a failure reproduces alone:
``python tests/fuzzing.py --seed SEED --case I`` runs it and keeps its folder.
``python tests/fuzzing.py N`` (``./dev fuzz N``) runs N cases.
"""

from __future__ import annotations

import argparse
import base64
import contextlib
import copy
import dataclasses
import hashlib
import io
import json
import math
import os
import random
import re
import resource
import shutil
import signal
import struct
import sys
import tempfile
import time
import traceback
import warnings
import zlib
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parent.parent
HOST = ROOT / "host" / "penpuppet"
SHARED = ROOT.parent / "shared" / "tablets" / "descriptors.md"
MEMORY_BYTES = 8 << 30  # address space while fuzzing: a case that wants more fails, alone
HANG_SECONDS = 20.0  # a case that takes this long is stuck: generous, only a hang detector
RUNTIME_WARNING = "fuzzing: RuntimeWarning"
KINDS = ("show", "rig", "pose", "puppet", "trace", "hidrec", "journal", "png", "svg", "audio")
VOICES = ("voice.wav", "voice.flac", "voice.ogg", "voice.mp3")  # the voiced show's tracks


class Hang(BaseException):
    """Raised by the timer in a case that runs past HANG_SECONDS."""


@dataclasses.dataclass(frozen=True)
class Seed:
    kind: str
    name: str
    data: bytes


@dataclasses.dataclass
class Case:
    """One mutant and the command run on it."""

    seed: int
    index: int
    kind: str
    origin: str  # the seed file's name
    mutations: list[str]
    data: bytes
    argv: list[str] = dataclasses.field(default_factory=list)

    def describe(self) -> str:
        shown = self.data[:300]
        more = f" ... ({len(self.data)} bytes)" if len(self.data) > 300 else ""
        return (
            f"case --seed {self.seed} --case {self.index}: {self.kind} from {self.origin}, "
            f"mutations {self.mutations}\n  argv: {self.argv}\n  mutant: {shown!r}{more}\n"
            f"  reproduce: .venv/bin/python tests/fuzzing.py --seed {self.seed} "
            f"--case {self.index}"
        )


@dataclasses.dataclass
class Outcome:
    case: Case
    code: int | None
    stdout: str
    stderr: str
    problems: list[str]
    seconds: float
    folder: Path

    @property
    def failed(self) -> bool:
        return bool(self.problems)

    def report(self) -> str:
        lines = [self.case.describe(), f"  exit {self.code} after {self.seconds:.2f} s"]
        lines += [f"  FAIL: {p}" for p in self.problems]
        lines.append("  stderr: " + self.stderr.strip().replace("\n", "\n          ")[-3000:])
        return "\n".join(lines)


# -- seeds ---------------------------------------------------------------------------------------


def _walk_with_skins(folder: Path) -> bytes:
    """A show the program writes itself: the walk with a PNG and an SVG skin, saved."""
    from penpuppet.show.codec import dumps_show
    from penpuppet.show.files import load_show
    from penpuppet.show.model import Skin

    show = load_show("walk")
    skins = (
        Skin(("elbow_l", "hand_l"), "skin.png", (15.0, 0.0), 10.0, 0.5, 0),
        Skin(("neck", "head"), "skin.svg", (8.0, 0.0), 0.0, 0.4, 1),
    )
    return dumps_show(dataclasses.replace(show, skins=skins, folder=str(folder))).encode()


def _walk_with_voices(folder: Path) -> bytes:
    """A show the program writes itself: the walk with a track of each kind of audio file."""
    from penpuppet.show.codec import dumps_show
    from penpuppet.show.files import load_show
    from penpuppet.show.model import AudioTrack

    tracks = tuple(
        AudioTrack(name, 0.5 * i - 0.25, -3.0 * i, i == 2) for i, name in enumerate(VOICES)
    )
    show = dataclasses.replace(load_show("walk"), audio=tracks, folder=str(folder))
    return dumps_show(show).encode()


def _voice(name: str) -> bytes:
    """A short sound in the file kind ``name`` ends with, as soundfile writes it."""
    import numpy as np
    import soundfile

    rate = 8000
    t = np.arange(int(0.3 * rate)) / rate
    wave = np.stack([0.3 * np.sin(2 * np.pi * 300 * t), 0.2 * np.sin(2 * np.pi * 450 * t)], 1)
    kind = name.rsplit(".", 1)[1]
    subtype = {"wav": "PCM_16", "flac": "PCM_16", "ogg": "VORBIS", "mp3": "MPEG_LAYER_III"}[kind]
    out = io.BytesIO()
    soundfile.write(out, wave, rate, subtype=subtype, format=kind.upper())
    return out.getvalue()


def _trace_lines(n: int = 40) -> bytes:
    lines = []
    for k in range(n):
        a = k / n
        sample = {
            "t": round(100.0 + k * 0.01, 6),
            "x": round(0.2 + 0.6 * a, 6),
            "y": round(0.5 + 0.3 * math.sin(6 * a), 6),
            "pressure": round(0.3 + 0.5 * a, 6),
            "buttons": 1,
            "tilt_x": 10,
            "tilt_y": -5,
        }
        if k % 7 == 3:
            del sample["tilt_x"], sample["pressure"]
        lines.append(json.dumps(sample))
    return ("\n".join(lines) + "\n").encode()


def _tablet_recordings() -> list[Seed]:
    """hid-recorder files of the real tablets in ../shared/tablets (read there, never copied)."""
    if not SHARED.exists():
        return []
    from penpuppet.pen.hid.recording import RecordedDevice, format_recording

    sys.path.insert(0, str(ROOT / "tests"))
    try:
        import tablets  # the tests' own reader of descriptors.md
    finally:
        sys.path.pop(0)
    seeds = []
    for device in _load_tablets(tablets):
        if not device.reports:
            continue
        events = [(round(0.004 * k, 6), r) for k, (r, _) in enumerate(device.reports[:40])]
        for d, descriptor in enumerate(device.descriptors[:2]):
            rec = RecordedDevice(0, device.title[:60], "", 3, device.vid, device.pid)
            rec.descriptor, rec.events = descriptor, events
            name = re.sub(r"[^a-z0-9]+", "-", device.title.lower()).strip("-")[:40]
            seeds.append(Seed("hidrec", f"{name}-{d}.hid", format_recording(rec).encode()))
    return seeds


def _load_tablets(module: Any) -> list[Any]:
    try:
        return module.load()
    except BaseException:  # pytest.skip when the folder is gone: no tablet seeds then
        return []


def _pen_recording() -> bytes:
    from penpuppet.pen.hid.recording import RecordedDevice, format_recording

    descriptor = bytes.fromhex(
        "05 0d 09 02 a1 01 85 02 09 20 a1 00 09 42 09 32 15 00 25 01 75 01 95 02 81 02"
        " 75 06 81 03 05 01 09 30 09 31 15 00 26 e8 03 75 10 95 02 81 02"
        " 05 0d 09 30 26 ff 03 95 01 81 02 c0 c0"
    )
    events = [
        (round(0.01 * k, 6), bytes([2, 3]) + struct.pack("<HHH", 100 + 20 * k, 500, 10 * k))
        for k in range(30)
    ]
    rec = RecordedDevice(0, "fuzz pen", "usb-1/input0", 3, 0x1234, 0x5678, descriptor, events)
    return format_recording(rec).encode()


def _journal(folder: Path) -> bytes:
    """A journal written by the program's own recorder and cut off (never finished)."""
    from penpuppet.show.files import load_show
    from penpuppet.show.journal import layer_header
    from penpuppet.show.recording import Journal

    show = load_show("walk")
    layer = show.layers[0]
    path = folder / "seed.json.journal"
    take = {"kind": "pen", "key_set": show.key_sets[0].name, "start": 1.5}
    journal = Journal(path, {"layer": layer_header(layer), "take": take}, show=folder / "s.json")
    for k in range(40):
        journal.add(k * 0.01, 0.2 + k / 80, 0.5, 0.7, 1, 0.0, 0.0)
    journal.close()
    lines = path.read_bytes().split(b"\n")
    head = json.loads(lines[0])
    head.update(pid=999_999, host="fuzz", started=0.0)  # the same bytes on every run
    path.unlink()
    return b"\n".join([json.dumps(head).encode(), *lines[1:]])


def _png(w: int, h: int, mode: str = "RGBA") -> bytes:
    from PIL import Image, ImageDraw

    img = Image.new(mode, (w, h), (0, 0, 0, 0) if mode == "RGBA" else 0)
    ImageDraw.Draw(img).ellipse(
        (1, 1, w - 2, h - 2), fill=(200, 40, 40, 255) if mode == "RGBA" else 200
    )
    buf = io.BytesIO()
    img.save(buf, format="PNG")
    return buf.getvalue()


SVG_SEEDS = {
    "rect.svg": '<svg xmlns="http://www.w3.org/2000/svg" width="40" height="12">'
    '<rect width="40" height="12" rx="3" fill="#cc3333"/></svg>',
    "shapes.svg": '<?xml version="1.0" encoding="UTF-8"?>\n'
    '<svg xmlns="http://www.w3.org/2000/svg" xmlns:xlink="http://www.w3.org/1999/xlink" '
    'width="64" height="32" viewBox="0 0 64 32">\n'
    '  <defs><linearGradient id="g"><stop offset="0" stop-color="#f00"/>'
    '<stop offset="1" stop-color="#00f"/></linearGradient>'
    '<circle id="c" cx="8" cy="8" r="6"/></defs>\n'
    '  <g transform="rotate(10 32 16)" style="fill:url(#g)">\n'
    '    <path d="M2 2 L60 4 Q62 30 4 28 Z"/><use xlink:href="#c" x="20"/>\n'
    '    <ellipse cx="40" cy="16" rx="10" ry="5" opacity="0.5"/></g>\n</svg>\n',
}


def seeds(folder: Path) -> dict[str, list[Seed]]:
    """Every seed, by kind: the bundled files, files the program writes, real recordings."""
    from penpuppet.fileio import dumps
    from penpuppet.puppet import default_puppet
    from penpuppet.puppet.files import save_puppet
    from penpuppet.rig import load_rig
    from penpuppet.rig.files import pose_to_dict

    out: dict[str, list[Seed]] = {k: [] for k in KINDS}
    for p in sorted((HOST / "show" / "library").glob("*.json")):
        out["show"].append(Seed("show", p.name, p.read_bytes()))
    out["show"].append(Seed("show", "walk-skinned.json", _walk_with_skins(folder)))
    out["show"].append(Seed("show", "walk-voiced.json", _walk_with_voices(folder)))
    recorded = _recorded_show(folder)
    if recorded is not None:
        out["show"].append(Seed("show", "recorded.json", recorded))
    for p in sorted((HOST / "rig" / "library").glob("*.json")):
        out["rig"].append(Seed("rig", p.name, p.read_bytes()))
    child = load_rig("child")
    out["pose"].append(Seed("pose", "rest.json", dumps(pose_to_dict(child, child.rest)).encode()))
    bent = child.rest.values.copy()
    bent[2:] += 0.3
    from penpuppet.rig.pose import Pose

    out["pose"].append(Seed("pose", "bent.json", dumps(pose_to_dict(child, Pose(bent))).encode()))
    for backend in ("pca9685", "feetech"):
        path = folder / f"child-{backend}.puppet.json"
        save_puppet(default_puppet(child, backend), "child", path)
        out["puppet"].append(Seed("puppet", path.name, path.read_bytes()))
    out["trace"].append(Seed("trace", "stroke.jsonl", _trace_lines()))
    out["trace"].append(Seed("trace", "short.jsonl", b'{"t": 0, "x": 0.5, "y": 0.5}\n'))
    out["hidrec"].append(Seed("hidrec", "pen.hid", _pen_recording()))
    out["hidrec"] += _tablet_recordings()
    out["journal"].append(Seed("journal", "cut.json.journal", _journal(folder)))
    out["png"] += [Seed("png", "skin.png", _png(40, 12)), Seed("png", "grey.png", _png(9, 31, "L"))]
    out["svg"] += [Seed("svg", n, t.encode()) for n, t in SVG_SEEDS.items()]
    out["audio"] += [Seed("audio", name, _voice(name)) for name in VOICES]
    return out


def _recorded_show(folder: Path) -> bytes | None:
    """A show saved by ``live --record`` from a trace: the program's own writing of a take."""
    trace = folder / "seed-stroke.jsonl"
    trace.write_bytes(_trace_lines())
    target = folder / "seed-recorded.json"
    target.unlink(missing_ok=True)
    code, _, err = call(
        ["live", "--fast", "--pen", f"trace:{trace}", "--show", "walk", "--record", str(target)]
    )
    if code != 0 or not target.exists():
        print(f"fuzzing: no recorded seed ({err.strip()})", file=sys.stderr)
        return None
    return target.read_bytes()


# -- mutations -----------------------------------------------------------------------------------

BOUNDARY = (1e6, -1e6, 999_999, 1e7, 9_999_999.5, 1e-6, 1e-300, 1e9, 2**31, 255, 256, 64, 65)
HUGE_INTS = (10**20, 10**400, -(10**400), 2**63, 2**64 + 1)
ODD_VALUES: tuple[Any, ...] = (
    *HUGE_INTS,
    math.nan,
    math.inf,
    -math.inf,
    1e308,
    -1e308,
    1e-320,
    0,
    -1,
    0.5,
    1e6 + 1,
    1e7 + 1,
    # at the limits the readers allow: accepted, so they must play, export and draw too
    *BOUNDARY,
    True,
    False,
    None,
    "",
    "x" * 10_000,
    "a\x00b",
    "a\nb",
    "../../../../etc/passwd",
    "/dev/zero",
    "\u202e\ud800",
    [],
    {},
    [[]],
    {"": None},
    "root_x",
    "neck",
)


def _json_paths(node: Any, path: tuple = ()) -> Iterator[tuple[tuple, Any]]:
    yield path, node
    if isinstance(node, dict):
        for k, v in node.items():
            yield from _json_paths(v, (*path, k))
    elif isinstance(node, list):
        for i, v in enumerate(node[:50]):
            yield from _json_paths(v, (*path, i))


def _set_at(root: Any, path: tuple, value: Any) -> Any:
    if not path:
        return value
    target = root
    for k in path[:-1]:
        target = target[k]
    target[path[-1]] = value
    return root


DEEP = "\u0000deep:"  # a marker that _dump turns into brackets nested that deep


def _deep(depth: int) -> str:
    return f"{DEEP}{depth}"


def _mutate_column(rng: random.Random, text: str) -> tuple[str, str]:
    """A base64 column of samples, decoded, changed as numbers and encoded again."""
    try:
        raw = bytearray(base64.b64decode(text, validate=True))
    except ValueError:
        return text, "column unchanged"
    if not raw:
        return text, "column empty"
    size = rng.choice((8, 4, 1))
    what = rng.choice(
        ("nan", "inf", "huge", "negative", "swap", "zero", "bytes", "shorter", "edge", "edge")
    )
    i = rng.randrange(max(1, len(raw) // size)) * size
    if what == "shorter":
        raw = raw[: max(0, len(raw) - size * rng.randint(1, 3))]
    elif what == "bytes":
        raw[rng.randrange(len(raw))] = rng.randrange(256)
    elif what == "swap" and len(raw) >= 2 * size:
        j = rng.randrange(len(raw) // size) * size
        raw[i : i + size], raw[j : j + size] = raw[j : j + size], raw[i : i + size]
    else:
        value = {"nan": math.nan, "inf": math.inf, "huge": 1e30, "negative": -5.0, "zero": 0.0}
        value.update(edge=rng.choice((1e6, -1e6, 9.9e6, 1e-6, 0.999)))
        v = value.get(what, 0.0)
        fmt = {8: "<d", 4: "<f", 1: "<B"}[size]
        try:
            packed = struct.pack(fmt, v) if size != 1 else bytes([0xFF])
        except (OverflowError, struct.error):
            packed = b"\xff" * size
        raw[i : i + size] = packed[: len(raw) - i]
    return base64.b64encode(bytes(raw)).decode(), f"column {what} at {i}"


def mutate_json(rng: random.Random, data: Any, pool: list[Any]) -> tuple[Any, str]:
    data = copy.deepcopy(data)
    paths = list(_json_paths(data))
    path, node = rng.choice(paths)
    where = "$" + "".join(f"[{k!r}]" for k in path)
    choice = rng.random()
    if isinstance(node, str) and len(node) > 40 and choice < 0.5:
        column, what = _mutate_column(rng, node)
        return _set_at(data, path, column), f"{what} of {where}"
    if choice < 0.45:
        value = rng.choice(ODD_VALUES)
        return _set_at(data, path, copy.deepcopy(value)), f"{where} = {_short(value)}"
    if choice < 0.55:
        return _set_at(data, path, _deep(rng.choice((50, 200, 3000)))), f"{where} nested deep"
    if choice < 0.65 and pool:
        other = rng.choice(list(_json_paths(rng.choice(pool))))[1]
        return _set_at(data, path, copy.deepcopy(other)), f"{where} = another file's value"
    if choice < 0.75 and path:
        parent = data
        for k in path[:-1]:
            parent = parent[k]
        if isinstance(parent, dict):
            del parent[path[-1]]
            return data, f"{where} removed"
        if isinstance(parent, list):
            parent.insert(path[-1], copy.deepcopy(parent[path[-1]]))
            return data, f"{where} doubled"
    if choice < 0.82 and isinstance(node, dict):
        node[rng.choice(("extra", "name", "format", "version", "t", ""))] = rng.choice(ODD_VALUES)
        return data, f"{where} got a key"
    if choice < 0.9 and isinstance(node, list) and node:
        n = rng.choice((0, 1, 100, 2000))
        _set_at(data, path, [copy.deepcopy(node[0]) for _ in range(n)] if n else [])
        return data, f"{where} made {n} long"
    if isinstance(node, int | float) and not isinstance(node, bool):
        with contextlib.suppress(OverflowError):  # an int of hundreds of digits, already
            value = rng.choice(
                (node * 1e30, -node, node + 1, node * 1000, node / 1000, node * 10**300, *BOUNDARY)
            )
            return _set_at(data, path, value), f"{where} = {_short(value)}"
    value = rng.choice(ODD_VALUES)
    return _set_at(data, path, copy.deepcopy(value)), f"{where} = {_short(value)}"


def _parse(data: bytes) -> Any:
    """JSON, or None for what is not (or is nested too deeply for the mutations)."""
    try:
        return json.loads(data)
    except (ValueError, RecursionError):
        return None


def _short(value: Any) -> str:
    text = repr(value)
    return text if len(text) <= 40 else text[:30] + f"...({len(text)})"


def _dump(rng: random.Random, data: Any) -> bytes:
    text = json.dumps(data, indent=rng.choice((None, 2)))
    text = re.sub(r'"\\u0000deep:(\d+)"', lambda m: "[" * int(m[1]) + "0" + "]" * int(m[1]), text)
    return text.encode("utf-8", "surrogatepass")


INTERESTING_BYTES = b'\x00\xff"[]{}\n,:0-9eE.\\ \x7f\x80'


def mutate_bytes(rng: random.Random, data: bytes, pool: list[bytes]) -> tuple[bytes, str]:
    buf = bytearray(data)
    what = rng.choice(("flip", "byte", "delete", "duplicate", "insert", "truncate", "splice"))
    if not buf:
        return bytes(rng.randrange(256) for _ in range(rng.randint(1, 16))), "random bytes"
    i = rng.randrange(len(buf))
    if what == "flip":
        for _ in range(rng.randint(1, 8)):
            j = rng.randrange(len(buf))
            buf[j] ^= 1 << rng.randrange(8)
    elif what == "byte":
        buf[i] = rng.choice(INTERESTING_BYTES)
    elif what == "delete":
        del buf[i : i + rng.randint(1, 64)]
    elif what == "duplicate":
        span = buf[i : i + rng.randint(1, 256)]
        buf[i:i] = span * rng.choice((1, 2, 50))
    elif what == "insert":
        buf[i:i] = bytes(rng.randrange(256) for _ in range(rng.randint(1, 16)))
    elif what == "truncate":
        del buf[i:]
    else:
        other = rng.choice(pool) if pool else data
        j = rng.randrange(len(other) + 1)
        buf = buf[:i] + bytearray(other[j:])
    return bytes(buf), f"{what} at {i}"


def mutate_lines(rng: random.Random, data: bytes, pool: list[bytes]) -> tuple[bytes, str]:
    """JSON lines (a trace, a journal): one line changed as JSON, or lines moved about."""
    lines = data.split(b"\n")
    i = rng.randrange(len(lines))
    choice = rng.random()
    if choice < 0.6:
        value = _parse(lines[i])
        if value is not None:
            mutated, what = mutate_json(rng, value, [])
            lines[i] = _dump(random.Random(rng.random()), mutated).replace(b"\n", b" ")
            return b"\n".join(lines), f"line {i + 1}: {what}"
    if choice < 0.7:
        lines.insert(i, lines[i])
        return b"\n".join(lines), f"line {i + 1} doubled"
    if choice < 0.8:
        del lines[i]
        return b"\n".join(lines), f"line {i + 1} removed"
    if choice < 0.85:
        lines[i] = b"[" * rng.choice((100, 5000, 100_000))
        return b"\n".join(lines), f"line {i + 1} nested deep"
    if choice < 0.9:
        return b"\n".join(lines * rng.choice((2, 20))), "lines repeated"
    return mutate_bytes(rng, data, pool)


DESCRIPTOR_ITEMS = (
    "95 ff",
    "97 ff ff ff 7f",
    "77 ff ff ff 7f",
    "75 40",
    "75 00",
    "a4 " * 300,
    "a1 01 " * 300,
    "c0",
    "b4",
    "19 00 2a ff ff " * 4,
    "85 00",
    "85 ff",
    "27 ff ff ff 7f",
    "17 00 00 00 80",
    "55 0f 65 14 09 3d",
    "fe ff 00",
    "05 0d 09 20 a1 00 09 42 09 30 95 01 75 20 81 02 c0",
)
HID_TOKENS = ("nan", "inf", "-inf", "1e400", "-1", "x", "9" * 500, "0x10", "", "1_0", "ff" * 300)


def mutate_hid(rng: random.Random, data: bytes, pool: list[bytes]) -> tuple[bytes, str]:
    """A hid-recorder file: a token replaced, a line moved, the descriptor or a report changed."""
    lines = data.decode("utf-8", "replace").split("\n")
    i = rng.randrange(len(lines))
    parts = lines[i].split(" ")
    choice = rng.random()
    if choice < 0.15 and parts[0] == "R:" and len(parts) > 2:
        # an item the parser must bound: huge sizes and counts, usage ranges, pushes, nesting
        item = rng.choice(DESCRIPTOR_ITEMS)
        body = parts[2:]
        k = rng.randrange(len(body) + 1)
        body = body[:k] + item.split() + body[k:]
        lines[i] = " ".join(["R:", str(len(body)), *body])
        return "\n".join(lines).encode(), f"line {i + 1}: descriptor item {item[:20]!r} at {k}"
    if choice < 0.35 and len(parts) > 1:
        j = rng.randrange(1, len(parts))
        parts[j] = rng.choice(HID_TOKENS)
        lines[i] = " ".join(parts)
        return "\n".join(lines).encode(), f"line {i + 1} token {j} = {_short(parts[j])}"
    if choice < 0.6 and len(parts) > 2 and parts[0] in ("R:", "E:"):
        # change the bytes but keep the length right: reaches the descriptor parser, the decoder
        first = 1 if parts[0] == "R:" else 2
        body = parts[first + 1 :]
        if body:
            for _ in range(rng.randint(1, 4)):
                k = rng.randrange(len(body))
                body[k] = f"{rng.choice((0, 0xFF, 0x80, 0x7F, rng.randrange(256))):02x}"
            if rng.random() < 0.3:
                k = rng.randrange(len(body))
                body = body[:k] + [f"{rng.randrange(256):02x}"] * rng.randint(1, 9) + body[k:]
            lines[i] = " ".join([*parts[:first], str(len(body)), *body])
            return "\n".join(lines).encode(), f"line {i + 1} bytes changed"
    if choice < 0.7:
        lines.insert(i, lines[i])
        return "\n".join(lines).encode(), f"line {i + 1} doubled"
    if choice < 0.8:
        del lines[i]
        return "\n".join(lines).encode(), f"line {i + 1} removed"
    if choice < 0.85:
        lines[i] = rng.choice(("D: x", "D:", "D: 1 2", "I: 3", "Q: 1", "R: 0", "E: 0", "N:"))
        return "\n".join(lines).encode(), f"line {i + 1} = {lines[i]!r}"
    return mutate_bytes(rng, data, pool)


def _png_chunks(data: bytes) -> list[list[bytes]] | None:
    if not data.startswith(b"\x89PNG\r\n\x1a\n"):
        return None
    chunks, i = [], 8
    while i + 8 <= len(data):
        (n,) = struct.unpack(">I", data[i : i + 4])
        kind, body = data[i + 4 : i + 8], data[i + 8 : i + 8 + n]
        chunks.append([kind, body])
        i += 12 + n
    return chunks


def _png_join(chunks: list[list[bytes]]) -> bytes:
    out = [b"\x89PNG\r\n\x1a\n"]
    for kind, body in chunks:
        crc = zlib.crc32(kind + body) & 0xFFFFFFFF
        out.append(struct.pack(">I", len(body)) + kind + body + struct.pack(">I", crc))
    return b"".join(out)


def mutate_png(rng: random.Random, data: bytes, pool: list[bytes]) -> tuple[bytes, str]:
    """A PNG with a chunk changed and its CRC made right again (past the CRC check), or bytes."""
    chunks = _png_chunks(data)
    if not chunks or rng.random() < 0.3:
        return mutate_bytes(rng, data, pool)
    i = rng.randrange(len(chunks))
    kind, body = chunks[i]
    choice = rng.random()
    if kind == b"IHDR" and choice < 0.5:
        w, h = rng.choice(((60000, 60000), (1, 10**6), (0, 5), (2**31 - 1, 1), (5000, 5000)))
        chunks[i][1] = struct.pack(">II", w, h) + body[8:]
        return _png_join(chunks), f"IHDR claims {w}x{h}"
    if kind == b"IDAT" and choice < 0.5:
        try:
            raw = bytearray(zlib.decompress(body))
        except zlib.error:
            raw = bytearray(body)
        if raw:
            for _ in range(rng.randint(1, 6)):
                raw[rng.randrange(len(raw))] = rng.randrange(256)
        chunks[i][1] = zlib.compress(bytes(raw) * rng.choice((1, 1, 40)))
        return _png_join(chunks), "pixel data changed"
    if choice < 0.7:
        body = bytearray(body)
        if body:
            body[rng.randrange(len(body))] = rng.randrange(256)
        chunks[i][1] = bytes(body)
        return _png_join(chunks), f"{kind!r} byte changed"
    if choice < 0.85:
        extra = rng.choice(
            (
                [b"tEXt", b"k\x00" + b"v" * 100_000],
                [b"zTXt", b"k\x00\x00" + zlib.compress(b"z" * 10_000_000)],
                [b"iCCP", b"p\x00\x00" + zlib.compress(b"\x00" * 1_000_000)],
                [b"PLTE", b"\x00" * 3],
                [b"acTL", struct.pack(">II", 10**6, 0)],
            )
        )
        chunks.insert(1, extra)
        return _png_join(chunks), f"{extra[0]!r} chunk added"
    del chunks[i]
    return _png_join(chunks), f"{kind!r} chunk removed"


SVG_INSERTS = (
    "<text x='2' y='9'>hi</text>",
    "<g><tspan>x</tspan></g>",
    "<foo:text xmlns:foo='urn:x'>x</foo:text>",
    "<metadata><text>x</text></metadata>",
    "<image href='file:///etc/passwd' width='9' height='9'/>",
    "<image xlink:href='data:image/png;base64,AAAA' width='9' height='9'/>",
    "<use href='other.svg#a'/>",
    "<rect width='4' height='4' style='fill:url(file:///tmp/x.svg#g)'/>",
    "<style>@import url(other.css); rect{fill:red}</style>",
    "<foreignObject><div xmlns='http://www.w3.org/1999/xhtml'>x</div></foreignObject>",
    "<script>alert(1)</script>",
    "<g id='a'><use href='#c'/></g><use href='#a'/>",
    "<use href='#nowhere'/>",
    "<rect width='1e308' height='-5' x='nan'/>",
    "<path d='M 0 0 " + "L 1 1 " * 5000 + "'/>",
    "<g>" * 500 + "</g>" * 500,
    "<g>" * 60 + "<rect width='3' height='3'/>" + "</g>" * 60,
    "<linearGradient id='g' href='#g'/><rect fill='url(#g)' width='4' height='4'/>",
    "<pattern id='p' width='2' height='2'><rect fill='url(#p)' width='2' height='2'/></pattern>"
    "<rect fill='url(#p)' width='9' height='9'/>",
)


def mutate_svg(rng: random.Random, data: bytes, pool: list[bytes]) -> tuple[bytes, str]:
    text = data.decode("utf-8", "replace")
    choice = rng.random()
    if choice < 0.45 and "</svg>" in text:
        insert = rng.choice(SVG_INSERTS)
        return text.replace("</svg>", insert + "</svg>", 1).encode(), f"inserted {_short(insert)}"
    if choice < 0.6:
        size = rng.choice(('"60000"', '"0"', '"-1"', '"1e308"', '"100%"', '"nan"', '"8193"'))
        attr = rng.choice(("width", "height"))
        text = re.sub(rf'{attr}="[^"]*"', f"{attr}={size}", text, count=1)
        return text.encode(), f"{attr}={size}"
    if choice < 0.7:
        head = rng.choice(
            (
                '<!DOCTYPE svg [<!ENTITY a "aaaaaaaaaa"><!ENTITY b "&a;&a;&a;&a;&a;">]>',
                '<!DOCTYPE svg SYSTEM "file:///etc/passwd">',
                '<?xml-stylesheet href="file:///tmp/x.css"?>',
            )
        )
        return (head + text.split("?>", 1)[-1]).encode(), f"head {_short(head)}"
    return mutate_bytes(rng, data, pool)


def mutate(rng: random.Random, seed: Seed, pool: list[Seed]) -> tuple[bytes, list[str]]:
    """One to three mutations of a seed, each chosen by its kind."""
    data, done = seed.data, []
    others = [s.data for s in pool if s is not seed] or [seed.data]
    for _ in range(rng.choice((1, 1, 1, 2, 3))):
        if seed.kind in ("show", "rig", "pose", "puppet") and rng.random() < 0.7:
            value = _parse(data)
            if value is not None:
                parsed = [p for o in others[:3] if (p := _parse(o)) is not None]
                mutated, what = mutate_json(rng, value, parsed)
                data = _dump(rng, mutated)
                done.append(what)
                continue
        if seed.kind in ("trace", "journal"):
            data, what = mutate_lines(rng, data, others)
        elif seed.kind == "hidrec":
            data, what = mutate_hid(rng, data, others)
        elif seed.kind == "png":
            data, what = mutate_png(rng, data, others)
        elif seed.kind == "svg":
            data, what = mutate_svg(rng, data, others)
        else:
            data, what = mutate_bytes(rng, data, others)
        done.append(what)
    return data, done


# -- running a case ------------------------------------------------------------------------------


def call(argv: list[str], limit: float = HANG_SECONDS) -> tuple[int | None, str, str]:
    """``penpuppet ARGV`` in this process: (exit code, stdout, stderr). An exception escaping
    ``main`` is returned as exit None with its traceback in stderr; a hang raises Hang."""
    from penpuppet.cli import main

    out, err = io.StringIO(), io.StringIO()
    saved = {s: signal.getsignal(s) for s in (signal.SIGTERM, signal.SIGHUP, signal.SIGALRM)}

    def hang(signum: int, frame: object) -> None:
        raise Hang

    signal.signal(signal.SIGALRM, hang)
    signal.setitimer(signal.ITIMER_REAL, limit)
    code: int | None
    try:
        with (
            contextlib.redirect_stdout(out),
            contextlib.redirect_stderr(err),
            warnings.catch_warnings(record=True) as caught,
        ):
            warnings.simplefilter("always", RuntimeWarning)  # numbers that got out of hand
            try:
                code = main(argv)
            except SystemExit as e:  # argparse: the command line itself was refused
                code = e.code if isinstance(e.code, int) else 2
            except Hang:
                raise
            except BaseException:
                code = None
                err.write("\n" + traceback.format_exc())
    finally:
        signal.setitimer(signal.ITIMER_REAL, 0)
        for s, handler in saved.items():
            signal.signal(s, handler)
    for w in caught:
        if issubclass(w.category, RuntimeWarning):
            err.write(f"\n{RUNTIME_WARNING}: {w.filename}:{w.lineno}: {w.message}\n")
    return code, out.getvalue(), err.getvalue()


def _hashes(folder: Path) -> dict[str, str]:
    out = {}
    for p in sorted(folder.rglob("*")):
        if p.is_file() and not p.is_symlink():
            out[str(p.relative_to(folder))] = hashlib.sha256(p.read_bytes()).hexdigest()
        elif p.is_dir():
            out[str(p.relative_to(folder)) + "/"] = "folder"
    return out


@dataclasses.dataclass
class Plan:
    """What a command may change in the case folder (names relative to it)."""

    argv: list[str]
    writes: set[str] = dataclasses.field(default_factory=set)  # may be created or replaced
    removes: set[str] = dataclasses.field(default_factory=set)  # may disappear
    shows: set[str] = dataclasses.field(default_factory=set)  # must load if they changed
    json_lines: bool = False  # stdout must be JSON lines with no NaN
    codes: tuple[int, ...] = (0, 1)  # the exit codes it may give (ik: 3, a goal not reached)
    kept_on_failure: set[str] = dataclasses.field(default_factory=set)  # writes a failure keeps
    # journals recovery may keep aside, as they were, when it had to drop lines of their take
    kept_aside: set[str] = dataclasses.field(default_factory=set)

    def __post_init__(self) -> None:
        if self.argv[:1] == ["ik"]:
            self.codes = (0, 1, 3)


def _fps_for(show_path: Path) -> str:
    """Frames per second that keep an export to a few frames, whatever the show's length (a
    long export is slow, not wrong)."""
    from penpuppet.fileio import FormatError
    from penpuppet.show.files import load_show_file

    try:
        duration = load_show_file(show_path).duration
    except (FormatError, ValueError, OSError):
        return "1"
    return f"{min(2.0, 4.0 / max(duration, 1e-3)):.6g}"


def plan_case(rng: random.Random, kind: str, folder: Path) -> Plan:
    """The files of a case (the mutant is written already) and the command to run."""
    f = str(folder)
    show = f"{f}/s.json"
    if kind in ("show", "journal", "png", "svg", "audio"):
        choices = ["check", "play", "play-pwm", "export-csv", "export-gif", "export-png"]
        choices += ["live", "live-rec"]
        if kind == "audio":  # the commands that read a show's audio files
            choices = ["check", "check", "play", "play-pwm", "export-mp4"]
        if kind == "journal":
            choices += ["recover", "recover", "recover-to"]
        what = rng.choice(choices)
        if what == "check":
            return Plan(["check", show])
        quick = ["--to", "0.05", "--speed", "1000", "--audio-device", "null"]
        if what == "play":
            return Plan(["play", show, *quick])
        if what == "play-pwm":  # the show's own puppet, through the safety layer
            return Plan(["play", show, *quick, "--output", PWM_SIM])
        if what.startswith("export"):
            fmt = what.split("-")[1]
            out = {"csv": "out.csv", "gif": "out.gif", "png": "frames", "mp4": "out.mp4"}[fmt]
            argv = ["export", show, "--format", fmt, "-o", f"{f}/{out}", "--fps"]
            argv += [_fps_for(folder / "s.json"), "--size", "32x24"]
            if rng.random() < 0.5:  # an earlier export is there: kept whole if this one fails
                old = folder / (f"{out}/frame_00000.png" if fmt == "png" else out)
                old.parent.mkdir(exist_ok=True)
                old.write_bytes(b"an earlier export\n")
            return Plan(argv, writes={out}, kept_on_failure={out})
        if what.startswith("live"):
            argv = ["live", "--fast", "--pen", f"trace:{f}/pen.jsonl", "--show", show]
            if what == "live-rec":
                target = rng.choice(("s.json", "rec.json"))
                argv += ["--record", f"{f}/{target}"]
                return Plan(
                    argv,
                    writes={target, f"{target}.journal"},
                    removes={f"{target}.journal", "s.json.journal"},
                    shows={target},
                    kept_aside={f"{target}.journal"},
                )
            return Plan(argv)
        if what == "recover":
            return Plan(
                ["recover", show],
                writes={"s.json"},
                removes={"s.json.journal"},
                shows={"s.json"},
                kept_aside={"s.json.journal"},
            )
        return Plan(
            ["recover", show, "--to", f"{f}/rec.json"], writes={"rec.json"}, shows={"rec.json"}
        )
    if kind == "rig":
        what = rng.choice(("check", "ik", "ik-png"))
        if what == "check":
            return Plan(["check", f"{f}/r.json"])
        if what == "ik":
            return Plan(["ik", f"{f}/r.json"])
        return Plan(["ik", f"{f}/r.json", "--png", f"{f}/ik.png"], writes={"ik.png"})
    if kind == "pose":
        target = rng.choice(([], ["--target", "hand_r=40,0"], ["--target", "foot_l=1e5,-1e5"]))
        return Plan(["ik", "child", "--pose", f"{f}/p.json", *target])
    if kind == "puppet":
        if rng.random() < 0.5:
            return Plan(
                ["ik", "child", "--puppet", f"{f}/p.puppet.json", "--target", "hand_r=40,0"]
            )
        output = _puppet_output(folder / "p.puppet.json")
        if output is None:  # a bus servo puppet needs a port, and the simulated bus has 4 boards
            return Plan(["ik", "child", "--puppet", f"{f}/p.puppet.json"])
        argv = ["play", "walk", "--to", "0.1", "--speed", "1000", "--output", output]
        return Plan([*argv, "--puppet", f"{f}/p.puppet.json"])
    if kind == "trace":
        argv = ["live", "--fast", "--pen", f"trace:{f}/pen.jsonl", "--show", "walk"]
        if rng.random() < 0.4:
            return Plan(
                [*argv, "--record", f"{f}/rec.json"], writes={"rec.json"}, shows={"rec.json"}
            )
        return Plan(argv)
    if kind == "hidrec":
        if rng.random() < 0.6:
            return Plan(["pen", "decode", f"{f}/pen.hid"], json_lines=True)
        return Plan(["live", "--fast", "--pen", f"hidrec:{f}/pen.hid", "--show", "walk"])
    raise ValueError(kind)


def _puppet_output(path: Path) -> str | None:
    """A simulated output for a puppet file: PWM boards enough for its addresses."""
    if b"pca9685" not in path.read_bytes():
        return None
    data = _parse(path.read_bytes())
    top = 0
    with contextlib.suppress(TypeError, AttributeError, ValueError, KeyError):
        top = max(int(c["address"]) for c in data["channels"] if isinstance(c["address"], int))
    return _pwm_sim(top // 16 + 1) if top < 64 else None  # the simulated bus has four boards


def _pwm_sim(boards: int) -> str:
    found = [a for a in range(0x40, 0x80) if a != 0x70][: max(1, min(63, boards))]
    return "pca9685:sim:" + ",".join(hex(a) for a in found)


PWM_SIM = _pwm_sim(4)


def make_case(seed: int, index: int, all_seeds: dict[str, list[Seed]]) -> tuple[Case, Seed]:
    rng = random.Random(f"penpuppet-fuzz:{seed}:{index}")
    kinds = [k for k in KINDS if all_seeds.get(k)]
    kind = kinds[index % len(kinds)] if index < len(kinds) else rng.choice(kinds)
    origin = rng.choice(all_seeds[kind])
    data, mutations = mutate(rng, origin, all_seeds[kind])
    return Case(seed, index, kind, origin.name, mutations, data), origin


def _lay_out(case: Case, folder: Path, all_seeds: dict[str, list[Seed]]) -> None:
    """The case's files: the mutant, and the good files around it that its command needs."""
    by_name = {s.name: s for kind in all_seeds.values() for s in kind}
    skinned = by_name["walk-skinned.json"].data
    (folder / "pen.jsonl").write_bytes(by_name["stroke.jsonl"].data)
    (folder / "skin.png").write_bytes(by_name["skin.png"].data)
    (folder / "skin.svg").write_bytes(by_name["rect.svg"].data)
    for voice in VOICES:
        (folder / voice).write_bytes(by_name[voice].data)
    name = (
        case.origin
        if case.kind == "audio"
        else {
            "show": "s.json",
            "rig": "r.json",
            "pose": "p.json",
            "puppet": "p.puppet.json",
            "trace": "pen.jsonl",
            "hidrec": "pen.hid",
            "journal": "s.json.journal",
            "png": "skin.png",
            "svg": "skin.svg",
        }[case.kind]
    )
    if case.kind in ("journal", "png", "svg"):
        (folder / "s.json").write_bytes(skinned)
    if case.kind == "audio":
        (folder / "s.json").write_bytes(by_name["walk-voiced.json"].data)
    (folder / name).write_bytes(case.data)


def run_case(
    case: Case, all_seeds: dict[str, list[Seed]], base: Path, keep: bool = False
) -> Outcome:
    folder = base / f"case-{case.seed}-{case.index}"
    if folder.exists():
        shutil.rmtree(folder)
    folder.mkdir(parents=True)
    _lay_out(case, folder, all_seeds)
    plan = plan_case(random.Random(f"plan:{case.seed}:{case.index}"), case.kind, folder)
    case.argv = plan.argv
    (base / "last-case.txt").write_text(case.describe() + "\n")  # survives a crash of ours
    before = _hashes(folder)
    started = time.perf_counter()
    problems: list[str] = []
    try:
        code, out, err = call(plan.argv)
    except Hang:
        code, out, err = None, "", ""
        problems.append(f"no answer within {HANG_SECONDS:g} s: a hang")
    seconds = time.perf_counter() - started
    if code is None and not problems:
        problems.append("an exception escaped main (a traceback)")
    elif code is not None and code not in plan.codes:
        problems.append(f"exit code {code}: expected one of {plan.codes}")
    if "Traceback (most recent call last)" in err and code is not None:
        problems.append("a traceback was printed")
    if RUNTIME_WARNING in err:
        problems.append("a RuntimeWarning: a number overflowed or became NaN on the way")
    if code == 1:
        names = {p.name for p in folder.iterdir()} | {str(folder)}
        lines = [line for line in err.splitlines() if line.startswith("penpuppet:")]
        if not lines:
            problems.append("exit 1 without a 'penpuppet:' message")
        elif not any(n in line for line in lines for n in names):
            problems.append("the message names no file of the case")
    if plan.json_lines and code == 0:
        for line in out.splitlines():
            try:
                json.loads(line, parse_constant=_no_constant)
            except ValueError as e:
                problems.append(f"stdout is not JSON lines: {line[:100]!r} ({e})")
                break
    if code != 0:  # a command that failed replaces no output it would have written
        plan.writes -= plan.kept_on_failure
    problems += _changes(before, _hashes(folder), plan, folder)
    outcome = Outcome(case, code, out, err, problems, seconds, folder)
    if not outcome.failed and not keep:
        shutil.rmtree(folder, ignore_errors=True)
    return outcome


def _command(argv: list[str]) -> str:
    words = argv[:2] if argv[:1] == ["pen"] else argv[:1]
    for flag in ("--format", "--record", "--puppet", "--png", "--to", "--pen"):
        if flag in argv:
            value = argv[argv.index(flag) + 1]
            words.append(flag + ("=" + value if flag == "--format" else ""))
    return " ".join(words)


def _no_constant(name: str) -> Any:
    raise ValueError(f"{name} is not JSON")


def _changes(before: dict[str, str], after: dict[str, str], plan: Plan, folder: Path) -> list[str]:
    problems = []
    for name, digest in before.items():
        if name not in after:
            if name not in plan.removes and not _under(name, plan.writes):
                problems.append(f"{name} was removed")
        elif after[name] != digest and not _under(name, plan.writes):
            problems.append(f"{name} was changed")
    for name in after:
        if name not in before and not _under(name, plan.writes):
            journal, sep, _ = name.partition(".kept-")
            if sep and journal in plan.kept_aside and after[name] == before.get(journal):
                continue  # a journal kept aside, byte for byte as it was: nothing lost
            problems.append(f"{name} was left behind")
    for name in plan.shows:
        if name in after and after[name] != before.get(name):
            problems += _loads(folder / name)
    return problems


def _under(name: str, allowed: set[str]) -> bool:
    return any(name == a or name.startswith(a.rstrip("/") + "/") for a in allowed)


def _loads(path: Path) -> list[str]:
    """A show a command saved must load again."""
    from penpuppet.fileio import FormatError
    from penpuppet.show.files import load_show_file

    try:
        load_show_file(path)
    except (FormatError, ValueError) as e:
        return [f"{path.name} was saved but does not load: {str(e).splitlines()[0][:300]}"]
    return []


# -- the run -------------------------------------------------------------------------------------


def fuzz(
    count: int,
    seed: int = 0,
    base: Path | None = None,
    only: int | None = None,
    say: Callable[[str], None] | None = None,
    stop_after: int = 20,
    verbose: bool = False,
) -> list[Outcome]:
    """Runs ``count`` cases (or case ``only``) of run ``seed``; returns the failures."""
    own = base is None
    if base is None:  # in memory where there is a tmpfs: the commands sync what they write
        shm = "/dev/shm" if os.access("/dev/shm", os.W_OK) else None
        base = Path(tempfile.mkdtemp(prefix="penpuppet-fuzz-", dir=shm))
    base.mkdir(parents=True, exist_ok=True)
    seed_folder = base / "seeds"
    seed_folder.mkdir(exist_ok=True)
    all_seeds = seeds(seed_folder)
    failures: list[Outcome] = []
    indices = [only] if only is not None else range(count)
    started = time.perf_counter()
    stats: dict[str, list] = {}
    memory = resource.getrlimit(resource.RLIMIT_AS)
    cap = MEMORY_BYTES if memory[1] == resource.RLIM_INFINITY else min(MEMORY_BYTES, memory[1])
    resource.setrlimit(resource.RLIMIT_AS, (cap, memory[1]))  # a MemoryError, not the OOM killer
    try:
        for n, index in enumerate(indices):
            case, _ = make_case(seed, index, all_seeds)
            outcome = run_case(case, all_seeds, base, keep=only is not None)
            key = f"{case.kind} {_command(case.argv)} exit {outcome.code}"
            counts, seconds = stats.setdefault(key, [0, 0.0]), outcome.seconds
            counts[0] += 1
            counts[1] += seconds
            if outcome.failed:
                failures.append(outcome)
                if say:
                    say(outcome.report() + f"\n  files: {outcome.folder}\n")
                if len(failures) >= stop_after:
                    break
            if say and (n + 1) % 500 == 0:
                rate = (n + 1) / (time.perf_counter() - started)
                say(f"fuzzing: {n + 1} cases, {len(failures)} failures, {rate:.0f} cases/s")
        if say and verbose:
            for key, (n, total) in sorted(stats.items()):
                say(f"  {key}: {n} cases, {total / n:.3f} s each")
    finally:
        resource.setrlimit(resource.RLIMIT_AS, memory)
        if own and not failures and only is None:
            shutil.rmtree(base, ignore_errors=True)
    return failures


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description="penpuppet's file fuzzer (see the docstring)")
    parser.add_argument("count", nargs="?", type=int, default=10_000, help="cases to run")
    parser.add_argument("--seed", type=int, default=0, help="the run's seed (default 0)")
    parser.add_argument("--case", type=int, help="run only this case, and keep its folder")
    parser.add_argument("--folder", type=Path, help="where the cases go (default: a temp folder)")
    parser.add_argument("--stop-after", type=int, default=50, help="failures before stopping")
    parser.add_argument("-v", "--verbose", action="store_true", help="cases by kind and exit")
    args = parser.parse_args(argv)
    os.environ.setdefault("QT_QPA_PLATFORM", "offscreen")

    def say(text: str) -> None:
        print(text, file=sys.__stderr__, flush=True)

    started = time.perf_counter()
    failures = fuzz(
        args.count, args.seed, args.folder, args.case, say, args.stop_after, args.verbose
    )
    ran = 1 if args.case is not None else args.count
    say(
        f"fuzzing: {ran} cases of seed {args.seed} in {time.perf_counter() - started:.0f} s: "
        f"{len(failures)} failures"
    )
    if args.case is not None and not failures:
        say(f"case {args.case} passes")
    return 1 if failures else 0


if __name__ == "__main__":
    sys.path.insert(0, str(ROOT / "host"))
    sys.exit(main())
