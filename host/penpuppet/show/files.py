"""Show files (``penpuppet-show``, documented in ``host/docs/formats.md``).

Loading validates everything and reports every problem with its JSON path; saving is canonical
and atomic. Take samples are stored as base64 little-endian columns: exact, compact, and fast to
load (an hour at 200 Hz loads in well under a second).
"""

from __future__ import annotations

import base64
import binascii
import os
import re
from collections.abc import Callable
from dataclasses import dataclass, replace
from importlib import resources
from pathlib import Path, PurePosixPath
from typing import TYPE_CHECKING, Any

import numpy as np

from penpuppet.fileio import FileProblem, read_json, write_atomic
from penpuppet.perform.keys import AXES, INTERPOLATORS, Key, KeySet
from penpuppet.perform.layers import HOLDS, MODES, Layer, channel_index
from penpuppet.perform.takes import (
    ChannelSamples,
    ChannelTake,
    DirectTake,
    PenTake,
    Samples,
    Take,
)
from penpuppet.rig import Rig
from penpuppet.rig.files import (
    LIMIT,
    _check_header,
    _is_number,
    _name_problem,
    _number_problem,
    _shown,
    _type_name,
    _unknown_keys,
    _within,
    dumps,
    pose_from_dict,
    pose_to_dict,
    rig_from_dict,
    rig_to_dict,
)
from penpuppet.rig.model import Problem, RigError
from penpuppet.show.model import Show, Skin

if TYPE_CHECKING:
    from penpuppet.show.journal import Pending

SHOW_FORMAT = "penpuppet-show"
VERSION = 2  # 2: layers say what they hold outside their takes (1: they held both ends)
MAX_PANEL = 64
MAX_SKIN_PATH = 1024  # bytes in a skin image's path
TIME_LIMIT = 1e7  # seconds: a take's start, and its samples' times from that start
MAX_SAMPLES = 100_000_000  # in one take (an hour at 200 Hz is 720 000)
COLUMNS: tuple[tuple[str, str], ...] = (
    ("t", "<f8"),
    ("x", "<f4"),
    ("y", "<f4"),
    ("pressure", "<f4"),
    ("buttons", "u1"),
    ("tilt_x", "<f4"),
    ("tilt_y", "<f4"),
)
OPTIONAL_COLUMNS = {"tilt_x", "tilt_y"}  # zero when a file leaves them out


class ShowError(RigError):
    """A show that cannot be loaded; ``problems`` lists every reason with its JSON path."""


# -- the library --------------------------------------------------------------------------------


def library_names() -> list[str]:
    folder = resources.files("penpuppet.show") / "library"
    return sorted(p.name[:-5] for p in folder.iterdir() if p.name.endswith(".json"))


# each bundled character's show: `penpuppet play dog` plays the dog's
CHARACTER_SHOWS = {"child": "walk", "dog": "trot", "snake": "slither", "shadow": "shadow-play"}


def is_show_file(data: Any) -> bool:
    return isinstance(data, dict) and data.get("format") == SHOW_FORMAT


@dataclass(frozen=True)
class Opened:
    """A loaded show, where it came from, and a journal found beside it (not recovered:
    opening only reads; see ``journal.recover``)."""

    show: Show
    path: Path | None
    pending: Pending | None = None


def open_show(spec: str | os.PathLike[str]) -> Opened:
    """A show from a path, or a bundled show by name, as it is on disk. A journal beside it
    (a recording cut off, or one going on) is reported in ``pending``, never touched."""
    if not os.fspath(spec):
        raise ShowError([Problem("", "an empty name names no show")], "''")
    path = Path(spec)
    if path.suffix == ".json" or path.exists() or os.sep in str(spec):
        # the journal module builds on this one: imported here, not at the top
        from penpuppet.show.journal import inspect

        show = load_show_file(path)
        return Opened(show, path, inspect(path, show))
    name = CHARACTER_SHOWS.get(str(spec), str(spec))
    if name in library_names():
        resource = resources.files("penpuppet.show") / "library" / f"{name}.json"
        import json

        return Opened(
            show_from_dict(json.loads(resource.read_text("utf-8")), f"bundled show {name!r}"), None
        )
    raise ShowError(
        [
            Problem(
                "",
                f"no such file, and no bundled show of that name ({', '.join(library_names())}; "
                f"or a character: {', '.join(CHARACTER_SHOWS)})",
            )
        ],
        name or "''",
    )


def load_show(spec: str | os.PathLike[str]) -> Show:
    return open_show(spec).show


def load_show_file(path: str | os.PathLike[str]) -> Show:
    """A show file as it is on disk (no journal recovery)."""
    folder = str(Path(path).resolve().parent)
    return show_from_dict(_read(Path(path)), str(path), folder)


def journal_path(show_path: str | os.PathLike[str]) -> Path:
    """Where a recording into ``show_path`` keeps its journal: beside the file the path names,
    symbolic links followed, so that every spelling of one show has one journal (and one
    lock)."""
    real = Path(os.path.realpath(os.fspath(show_path) or "."))
    return real.with_name(real.name + ".journal")


def _read(path: Path) -> Any:
    try:
        return read_json(path)
    except FileProblem as e:
        raise ShowError([Problem(e.where or "", e.message)], e.path) from None


def save_show(show: Show, path: str | os.PathLike[str]) -> None:
    """Saves atomically; the bytes are read back by the loader first, so a saved show always
    loads (what it refuses raises ShowError and nothing is written)."""
    folder = str(Path(os.path.realpath(path)).parent) if os.fspath(path) else None

    def loads_again(data: bytes) -> None:
        import json

        show_from_dict(json.loads(data), f"{os.fspath(path)} (as it would be saved)", folder)

    write_atomic(path, dumps_show(show), loads_again, kind=SHOW_FORMAT)


def dumps_show(show: Show) -> str:
    return dumps(show_to_dict(show))


# -- encoding -------------------------------------------------------------------------------------


def _encode(a: np.ndarray, dtype: str) -> str:
    return base64.b64encode(np.ascontiguousarray(a, dtype=dtype).tobytes()).decode("ascii")


def samples_to_dict(s: Samples) -> dict[str, Any]:
    out: dict[str, Any] = {"count": len(s)}
    for name, dtype in COLUMNS:
        out[name] = _encode(getattr(s, name), dtype)
    return out


def _take_to_dict(take: Take) -> dict[str, Any]:
    if isinstance(take, ChannelTake):
        return {
            "kind": "channels",
            "channels": list(take.channels),
            "start": take.start,
            "samples": {
                "count": len(take.samples),
                "t": _encode(take.samples.t, "<f8"),
                "values": _encode(take.samples.values, "<f4"),
            },
        }
    if isinstance(take, PenTake):
        head: dict[str, Any] = {"kind": "pen", "key_set": take.key_set}
    else:
        head = {"kind": "direct", "joint": take.joint}
    return {**head, "start": take.start, "samples": samples_to_dict(take.samples)}


def show_to_dict(show: Show) -> dict[str, Any]:
    rig = show.rig
    return {
        "format": SHOW_FORMAT,
        "version": VERSION,
        "name": show.name,
        "rig": rig_to_dict(rig),
        "key_sets": [
            {
                "name": ks.name,
                "interpolator": ks.interpolator,
                "axes": ks.axes,
                "panel": [ks.cols, ks.rows],
                "keys": [
                    {
                        "block": list(k.block),
                        "pressure": k.pressure,
                        "pose": {
                            key: value
                            for key, value in pose_to_dict(rig, k.pose).items()
                            if key in ("root", "angles_deg")
                        },
                    }
                    for k in ks.keys
                ],
            }
            for ks in show.key_sets
        ],
        "layers": [
            {
                "name": layer.name,
                "mask": None if layer.mask is None else sorted(layer.mask),
                "mode": layer.mode,
                "weight": layer.weight,
                "weight_from": layer.weight_from,
                "mute": layer.mute,
                "solo": layer.solo,
                "hold": layer.hold,
                "takes": [_take_to_dict(t) for t in layer.takes],
            }
            for layer in show.layers
        ],
        "puppet": show.puppet,
        **({"pen": show.pen} if show.pen is not None else {}),
        **({"skins": [_skin_to_dict(s) for s in show.skins]} if show.skins else {}),
    }


def _skin_to_dict(skin: Skin) -> dict[str, Any]:
    return {
        "link": list(skin.link),
        "image": skin.image,
        "offset": list(skin.offset),
        "rotation": skin.rotation,
        "scale": skin.scale,
        "order": skin.order,
    }


def skin_path_problem(image: str) -> str | None:
    """Why an image path cannot be a skin's, or None: a show names its images by relative
    paths inside its own folder (so that opening one never reads, or saving writes, outside
    it)."""
    p = PurePosixPath(image.replace("\\", "/"))
    if not image or p.is_absolute() or re.match(r"^[A-Za-z]:", image):
        return "expected a path relative to the show's folder"
    if any(c < " " or c == "\x7f" for c in image):
        return "a skin's image path cannot hold control characters (or NUL)"
    if len(image.encode("utf-8", "surrogatepass")) > MAX_SKIN_PATH or any(
        len(part.encode("utf-8", "surrogatepass")) > 255 for part in p.parts
    ):
        return (
            f"a path longer than the file system takes (at most {MAX_SKIN_PATH} bytes, 255 a name)"
        )
    if ".." in p.parts:
        return "a skin's image must be inside the show's folder (no '..')"
    if p.suffix.lower() not in (".png", ".svg"):
        return "a skin's image is a .png or .svg file"
    return None


def skin_file(folder: str | None, image: str) -> Path | None:
    """The file a skin's image names: absolute as attached in the app (not saved yet), else
    in the show's folder, and only if it stays there (a symbolic link out of it is not
    followed). None when it is not there."""
    try:
        p = Path(image)
        if p.is_absolute():
            return p if p.is_file() else None
        base = Path(folder or ".").resolve()
        resolved = (base / p).resolve()
        return resolved if resolved.is_relative_to(base) and resolved.is_file() else None
    except (OSError, ValueError, RuntimeError):  # too long, a NUL, a loop of links
        return None


def bundle_skins(show: Show, path: str | os.PathLike[str]) -> Show:
    """The show as it will be saved at ``path``: every skin image that is not already in that
    folder is copied into ``<name>-images/`` beside it, and named relative to the folder. Only
    that folder is written to. A missing image keeps its skin (named where it would be), so
    that saving never loses work: the show plays without the image until it is there."""
    import shutil

    target = Path(path).resolve().parent
    images = target / f"{Path(path).stem}-images"
    if images.exists() and not images.resolve().is_relative_to(target):
        raise FileProblem(images, None, "leads outside the show's folder: not written to")
    skins = []
    for skin in show.skins:
        found = skin_file(show.folder, skin.image)  # where the app and the exports find it
        if found is None:
            keep = Path(skin.image)
            rel = f"{images.name}/{keep.name}" if keep.is_absolute() else skin.image
            if show.folder and not keep.is_absolute() and Path(show.folder).resolve() != target:
                rel = f"{images.name}/{keep.name}"  # it moves with the show, to be filled in
            skins.append(replace(skin, image=rel))
            continue
        source = found.resolve()
        if source.is_relative_to(target):
            rel = source.relative_to(target).as_posix()
        else:
            images.mkdir(exist_ok=True)
            dest = images / source.name
            n = 1
            while dest.exists() and not _same_file(dest, source):
                dest = images / f"{source.stem}-{n}{source.suffix}"
                n += 1
            if not dest.exists():
                shutil.copyfile(source, dest)
            rel = dest.relative_to(target).as_posix()
        skins.append(replace(skin, image=rel))
    return replace(show, skins=tuple(skins), folder=str(target))


def _same_file(a: Path, b: Path) -> bool:
    return a.stat().st_size == b.stat().st_size and a.read_bytes() == b.read_bytes()


# -- decoding with located problems --------------------------------------------------------------


class _Checker:
    def __init__(self) -> None:
        self.problems: list[Problem] = []

    def add(self, where: str, message: str) -> None:
        self.problems.append(Problem(where, message))

    def obj(self, value: Any, where: str, allowed: set[str]) -> bool:
        if not isinstance(value, dict):
            self.add(where, f"expected an object, got {_type_name(value)}")
            return False
        self.problems += _unknown_keys(value, allowed, where)
        return True

    def string(self, value: Any, where: str) -> bool:
        why = _name_problem(value)
        if why is None:
            return True
        self.add(where, why)
        return False

    def number(self, value: Any, where: str, lo: float, hi: float) -> bool:
        why = _number_problem(value, lo, hi)
        if why is None:
            return True
        self.add(where, why)
        return False

    def boolean(self, value: Any, where: str) -> bool:
        if isinstance(value, bool):
            return True
        self.add(where, f"expected true or false, got {_type_name(value)}")
        return False

    def list_of(self, value: Any, where: str) -> list[Any]:
        if isinstance(value, list):
            return value
        self.add(where, f"expected a list, got {_type_name(value)}")
        return []

    def unique_name(self, item: Any, seen: dict[str, int], where: str, i: int, what: str) -> None:
        """Notes item i's name in ``seen``, or a problem if an earlier item has it."""
        name = item.get("name") if isinstance(item, dict) else None
        if not isinstance(name, str):
            return
        if name in seen:
            self.add(
                f"{where}[{i}].name",
                f"duplicate {what} name {name!r} (first at {where}[{seen[name]}])",
            )
        else:
            seen[name] = i

    def absorb(self, err: RigError, base: str) -> None:
        for p in err.problems:
            self.problems.append(Problem(base + p.where.removeprefix("$"), p.message))


def _rebased(check: _Checker, base: str, fn: Callable[[], Any]) -> Any:
    try:
        return fn()
    except RigError as e:
        check.absorb(e, base)
        return None


def _count_problem(count: Any) -> str:
    if isinstance(count, int) and not isinstance(count, bool) and count > MAX_SAMPLES:
        return f"expected a whole number of samples (at most {MAX_SAMPLES}), got {_shown(count)}"
    return f"expected a whole number of samples (1 or more), got {_shown(count)}"


def decode_samples(check: _Checker, data: Any, where: str) -> Samples | None:
    if not check.obj(data, where, {"count", *(c for c, _ in COLUMNS)}):
        return None
    count = data.get("count")
    if not (isinstance(count, int) and not isinstance(count, bool) and 1 <= count <= MAX_SAMPLES):
        check.add(f"{where}.count", _count_problem(count))
        return None
    cols: dict[str, np.ndarray] = {}
    for name, dtype in COLUMNS:
        raw = data.get(name)
        here = f"{where}.{name}"
        if raw is None and name in OPTIONAL_COLUMNS:
            continue  # zeros, once the other columns show that there are ``count`` samples
        if not isinstance(raw, str):
            check.add(here, f"expected base64 text, got {_type_name(raw)}")
            continue
        try:
            buf = base64.b64decode(raw, validate=True)
        except (binascii.Error, ValueError):
            check.add(here, "not valid base64")
            continue
        size = np.dtype(dtype).itemsize
        if len(buf) != count * size:
            check.add(here, f"holds {len(buf) // size} values, count says {count}")
            continue
        cols[name] = np.frombuffer(buf, dtype=dtype)
    if len(cols) != len(COLUMNS) - sum(data.get(n) is None for n in OPTIONAL_COLUMNS):
        return None
    for name, dtype in COLUMNS:
        if name not in cols:
            cols[name] = np.zeros(count, dtype=dtype)
    t = cols["t"]
    ok = True
    for name in ("t", "x", "y", "pressure"):
        bad = np.nonzero(~np.isfinite(cols[name]))[0]
        if bad.size:
            check.add(f"{where}.{name}", f"sample {int(bad[0])} is not a finite number")
            ok = False
    if not ok:
        return None
    if t[0] < 0:
        check.add(f"{where}.t", "sample 0 has a negative time")
        ok = False
    late = np.nonzero(t > TIME_LIMIT)[0]
    if late.size:
        check.add(f"{where}.t", f"sample {int(late[0])} is later than {TIME_LIMIT:g} s")
        ok = False
    for name in ("x", "y"):
        far = np.nonzero(np.abs(cols[name]) > LIMIT)[0]
        if far.size:
            check.add(f"{where}.{name}", f"sample {int(far[0])} is beyond {LIMIT:g}")
            ok = False
    steps = np.nonzero(np.diff(t) <= 0)[0]
    if steps.size:
        i = int(steps[0]) + 1
        check.add(f"{where}.t", f"sample {i} is not later than sample {i - 1}")
        ok = False
    p = cols["pressure"]
    bad = np.nonzero((p < 0) | (p > 1))[0]
    if bad.size:
        check.add(f"{where}.pressure", f"sample {int(bad[0])} is outside 0..1")
        ok = False
    for name in ("tilt_x", "tilt_y"):
        bad = np.nonzero(~np.isfinite(cols[name]) | (np.abs(cols[name]) > 90))[0]
        if bad.size:
            check.add(f"{where}.{name}", f"sample {int(bad[0])} is not a tilt of -90..90 degrees")
            ok = False
    if not ok:
        return None
    return Samples.of(t, cols["x"], cols["y"], p, cols["buttons"], cols["tilt_x"], cols["tilt_y"])


def _decode_key_set(check: _Checker, rig: Rig | None, data: Any, where: str) -> KeySet | None:
    if not check.obj(data, where, {"name", "interpolator", "axes", "panel", "keys"}):
        return None
    ok = check.string(data.get("name"), f"{where}.name")
    interpolator = data.get("interpolator", "linear-xy")
    if interpolator not in INTERPOLATORS:
        check.add(
            f"{where}.interpolator",
            f"expected one of {', '.join(INTERPOLATORS)}, got {interpolator!r}",
        )
        ok = False
    axes = data.get("axes", "xy")
    if axes not in AXES:
        check.add(f"{where}.axes", f"expected one of {', '.join(AXES)}, got {axes!r}")
        ok = False
    elif axes != "xy" and interpolator == "linear-xy":
        check.add(f"{where}.axes", "a third axis (pressure or tilt) needs the rbf interpolator")
        ok = False
    panel = data.get("panel")
    if not (
        isinstance(panel, list)
        and len(panel) == 2
        and all(
            isinstance(v, int) and not isinstance(v, bool) and 1 <= v <= MAX_PANEL for v in panel
        )
    ):
        check.add(f"{where}.panel", f"expected [columns, rows], each 1 to {MAX_PANEL}")
        return None
    cols, rows = panel
    keys: list[Key] = []
    first: dict[tuple[tuple[int, int], float], int] = {}
    for i, k in enumerate(check.list_of(data.get("keys", []), f"{where}.keys")):
        here = f"{where}.keys[{i}]"
        if not check.obj(k, here, {"block", "pressure", "pose"}):
            ok = False
            continue
        block = k.get("block")
        if not (
            isinstance(block, list)
            and len(block) == 2
            and all(isinstance(v, int) and not isinstance(v, bool) for v in block)
        ):
            check.add(f"{here}.block", "expected [column, row]")
            ok = False
            continue
        if not (0 <= block[0] < cols and 0 <= block[1] < rows):
            check.add(f"{here}.block", f"{block} is outside the {cols}x{rows} panel")
            ok = False
            continue
        pressure = k.get("pressure", 0.0)
        if not check.number(pressure, f"{here}.pressure", 0.0, 1.0):
            ok = False
            continue
        ident = ((block[0], block[1]), float(pressure))
        if ident in first:
            check.add(
                here,
                f"duplicate key: block {block} is bound twice "
                f"(first at {where}.keys[{first[ident]}])",
            )
            ok = False
            continue
        first[ident] = i
        if rig is None:
            continue
        pose_data = k.get("pose")
        if isinstance(pose_data, dict):
            pose_data = {"format": "penpuppet-pose", "version": 1, **pose_data}
        pose = _rebased(check, f"{here}.pose", lambda d=pose_data: pose_from_dict(rig, d))
        if pose is None:
            ok = False
            continue
        keys.append(Key((block[0], block[1]), pose, float(pressure)))
    if not ok or rig is None:
        return None
    return KeySet(data["name"], cols, rows, tuple(keys), interpolator, axes)


def _decode_channel_take(check: _Checker, rig: Rig | None, t: dict, where: str) -> Take | None:
    names = t.get("channels")
    if not (isinstance(names, list) and names and all(_name_problem(n) is None for n in names)):
        check.add(f"{where}.channels", "expected a list of channel names")
        return None
    ok = True
    if rig is not None:
        for i, name in enumerate(names):
            try:
                channel_index(rig, name)
            except KeyError:
                check.add(
                    f"{where}.channels[{i}]", f"{name!r} is not a channel of rig {rig.name!r}"
                )
                ok = False
    if len(set(names)) != len(names):
        check.add(f"{where}.channels", "lists a channel twice")
        ok = False
    data = t.get("samples")
    here = f"{where}.samples"
    if not check.obj(data, here, {"count", "t", "values"}):
        return None
    count = data.get("count")
    if not (isinstance(count, int) and not isinstance(count, bool) and 1 <= count <= MAX_SAMPLES):
        check.add(f"{here}.count", _count_problem(count))
        return None
    cols = {}
    for name, dtype, per in (("t", "<f8", 1), ("values", "<f4", len(names))):
        raw = data.get(name)
        try:
            buf = base64.b64decode(raw, validate=True) if isinstance(raw, str) else None
        except (binascii.Error, ValueError):
            buf = None
        if buf is None:
            check.add(f"{here}.{name}", "expected base64 text")
            ok = False
            continue
        size = np.dtype(dtype).itemsize
        if len(buf) != count * per * size:
            check.add(f"{here}.{name}", f"holds {len(buf) // size} values, expected {count * per}")
            ok = False
            continue
        cols[name] = np.frombuffer(buf, dtype=dtype)
    if not ok:
        return None
    if not (np.isfinite(cols["t"]).all() and np.isfinite(cols["values"]).all()):
        check.add(here, "holds a value that is not a finite number")
        return None
    if cols["t"][0] < 0 or (np.diff(cols["t"]) <= 0).any() or cols["t"][-1] > TIME_LIMIT:
        check.add(f"{here}.t", f"times must start at 0 or later and increase, to {TIME_LIMIT:g}")
        return None
    if (np.abs(cols["values"]) > LIMIT).any():
        check.add(f"{here}.values", f"holds a value beyond {LIMIT:g}")
        return None
    return ChannelTake(
        tuple(names), float(t["start"]), ChannelSamples.of(cols["t"], cols["values"])
    )


def _decode_layer(
    check: _Checker,
    rig: Rig | None,
    key_sets: set[str],
    data: Any,
    where: str,
    version: int = VERSION,
) -> Layer | None:
    allowed = {"name", "mask", "mode", "weight", "weight_from", "mute", "solo", "takes", "hold"}
    if not check.obj(data, where, allowed):
        return None
    ok = check.string(data.get("name"), f"{where}.name")
    mask = data.get("mask")
    if mask is not None:
        names = check.list_of(mask, f"{where}.mask")
        for i, ch in enumerate(names):
            if (why := _name_problem(ch)) is not None:
                check.add(f"{where}.mask[{i}]", why)
                ok = False
        names = [ch for ch in names if isinstance(ch, str)]
        if rig is not None:
            for i, ch in enumerate(names):
                try:
                    channel_index(rig, ch)
                except (KeyError, TypeError):
                    check.add(
                        f"{where}.mask[{i}]",
                        f"{_shown(ch)} is not a channel of rig {rig.name!r} "
                        "(root_x, root_y or a joint name)",
                    )
                    ok = False
        mask = frozenset(names) if isinstance(mask, list) else None
    mode = data.get("mode", "override")
    if mode not in MODES:
        check.add(f"{where}.mode", f"expected one of {', '.join(MODES)}, got {mode!r}")
        ok = False
    weight = data.get("weight", 1.0)
    ok &= check.number(weight, f"{where}.weight", 0.0, 1.0)
    weight_from = data.get("weight_from")
    if weight_from not in (None, "pressure", "tilt"):
        check.add(
            f"{where}.weight_from", f"expected null, 'pressure' or 'tilt', got {weight_from!r}"
        )
        ok = False
    mute, solo = data.get("mute", False), data.get("solo", False)
    ok &= check.boolean(mute, f"{where}.mute") & check.boolean(solo, f"{where}.solo")
    takes: list[Take] = []
    for i, t in enumerate(check.list_of(data.get("takes", []), f"{where}.takes")):
        here = f"{where}.takes[{i}]"
        if not check.obj(t, here, {"kind", "key_set", "joint", "channels", "start", "samples"}):
            ok = False
            continue
        kind = t.get("kind")
        start = t.get("start", 0.0)
        good = check.number(start, f"{here}.start", 0.0, TIME_LIMIT)
        if kind == "channels":
            take = _decode_channel_take(check, rig, t, here) if good else None
            if take is None:
                ok = False
            else:
                takes.append(take)
            continue
        if kind == "pen":
            if (why := _name_problem(t.get("key_set"))) is not None:
                check.add(f"{here}.key_set", why)
                good = False
            elif t.get("key_set") not in key_sets:
                check.add(
                    f"{here}.key_set", f"no key set named {_shown(t.get('key_set'))} in this show"
                )
                good = False
        elif kind == "direct":
            if (why := _name_problem(t.get("joint"))) is not None:
                check.add(f"{here}.joint", why)
                good = False
            elif rig is not None and t.get("joint") not in rig.index:
                check.add(
                    f"{here}.joint", f"{_shown(t.get('joint'))} is not a joint of rig {rig.name!r}"
                )
                good = False
        else:
            check.add(f"{here}.kind", f"expected 'pen', 'direct' or 'channels', got {_shown(kind)}")
            good = False
        samples = decode_samples(check, t.get("samples"), f"{here}.samples")
        if good and samples is not None:
            start = float(start)
            take: Take = (
                PenTake(t["key_set"], start, samples)
                if kind == "pen"
                else DirectTake(t["joint"], start, samples)
            )
            takes.append(take)
        else:
            ok = False
    if not ok:
        return None
    # version 1 had no hold: its layers held their first and last values, and still do
    hold = data.get("hold", "both" if version < 2 else "none")
    if hold not in HOLDS:
        check.add(f"{where}.hold", f"expected one of {', '.join(HOLDS)}, got {_shown(hold)}")
        return None
    if version < 2 and "hold" in data:
        check.add(f"{where}.hold", "a version 1 show has no hold (it came with version 2)")
        return None
    layer = Layer(data["name"], tuple(takes), mask, mode, float(weight), weight_from, mute, solo)
    return replace(layer, hold=hold)


def show_from_dict(data: Any, source: str | None = None, folder: str | None = None) -> Show:
    """Build a show from parsed JSON; raises ShowError listing every problem found."""
    problems: list[Problem] = []
    if not _check_header(data, SHOW_FORMAT, problems, newest=VERSION):
        raise ShowError(problems, source)
    version = data.get("version") if isinstance(data.get("version"), int) else VERSION
    check = _Checker()
    check.problems = problems
    check.problems += _unknown_keys(
        data,
        {"format", "version", "name", "rig", "key_sets", "layers", "puppet", "pen", "skins"},
        "$",
    )
    check.string(data.get("name"), "$.name")
    rig_data = data.get("rig")
    if isinstance(rig_data, dict):
        rig_data = {"format": "penpuppet-rig", "version": 1, **rig_data}
    rig = _rebased(check, "$.rig", lambda: rig_from_dict(rig_data))
    key_sets: list[KeySet] = []
    names: dict[str, int] = {}
    raw_sets = check.list_of(data.get("key_sets", []), "$.key_sets")
    for i, ks in enumerate(raw_sets):
        check.unique_name(ks, names, "$.key_sets", i, "key set")
        decoded = _decode_key_set(check, rig, ks, f"$.key_sets[{i}]")
        if decoded is not None:
            key_sets.append(decoded)
    layers: list[Layer] = []
    layer_names: dict[str, int] = {}
    for i, layer in enumerate(check.list_of(data.get("layers", []), "$.layers")):
        check.unique_name(layer, layer_names, "$.layers", i, "layer")
        decoded = _decode_layer(check, rig, set(names), layer, f"$.layers[{i}]", version)
        if decoded is not None:
            layers.append(decoded)
    puppet = data.get("puppet")
    if puppet is not None and not isinstance(puppet, dict):
        check.add("$.puppet", f"expected an object or null, got {_type_name(puppet)}")
    elif puppet is not None and rig is not None:
        from penpuppet.puppet.files import puppets_of

        _rebased(check, "$", lambda: puppets_of(rig, puppet, folder))
    from penpuppet.pen.source import check_settings

    for where, message in check_settings(data.get("pen")):
        check.add(where, message)
    skins = _decode_skins(check, rig, data.get("skins", []))
    if check.problems:
        raise ShowError(check.problems, source)
    assert rig is not None
    return Show(
        data["name"],
        rig,
        tuple(key_sets),
        tuple(layers),
        puppet,
        data.get("pen"),
        folder,
        tuple(skins),
    )


def _decode_skins(check: _Checker, rig: Rig | None, raw: Any) -> list[Skin]:
    skins = []
    allowed = {"link", "image", "offset", "rotation", "scale", "order"}
    for i, s in enumerate(check.list_of(raw, "$.skins")):
        here = f"$.skins[{i}]"
        if not check.obj(s, here, allowed):
            continue
        ok = True
        link = s.get("link")
        if not (
            isinstance(link, list) and len(link) == 2 and all(isinstance(n, str) for n in link)
        ):
            check.add(f"{here}.link", "expected [parent joint, child joint]")
            ok = False
        elif rig is not None:
            a, b = link
            if not rig.is_bone(a, b):
                check.add(f"{here}.link", f"{a} - {b} is not a bone of the rig (parent, child)")
                ok = False
        image = s.get("image")
        if not isinstance(image, str):
            check.add(f"{here}.image", f"expected a path, got {_type_name(image)}")
            ok = False
        elif (why := skin_path_problem(image)) is not None:
            check.add(f"{here}.image", why)
            ok = False
        offset = s.get("offset", [0.0, 0.0])
        if not (
            isinstance(offset, list)
            and len(offset) == 2
            and all(_is_number(v, LIMIT) for v in offset)
        ):
            check.add(f"{here}.offset", "expected [x, y]" + _within(offset))
            ok = False
        ok &= check.number(s.get("rotation", 0.0), f"{here}.rotation", -360, 360)
        ok &= check.number(s.get("scale", 1.0), f"{here}.scale", 1e-6, 1e6)
        order = s.get("order", 0)
        if isinstance(order, bool) or not isinstance(order, int) or abs(order) > LIMIT:
            check.add(
                f"{here}.order",
                f"expected a whole number from {-LIMIT:g} to {LIMIT:g}, got {_shown(order)}",
            )
            ok = False
        if ok:
            skins.append(
                Skin(
                    (link[0], link[1]),
                    image,
                    (float(offset[0]), float(offset[1])),
                    float(s.get("rotation", 0.0)),
                    float(s.get("scale", 1.0)),
                    order,
                )
            )
    return skins


def load_any(path: str | os.PathLike[str]) -> tuple[Show | Rig, Pending | None]:
    """A show or a rig file, by its ``format`` (for ``penpuppet check``), and a journal found
    beside a show. Only reads."""
    if not os.fspath(path):
        raise ShowError([Problem("", "an empty name names no show or rig")], "''")
    p = Path(path)
    from penpuppet.rig import load_rig

    if p.exists():
        data = _read(p)
        if is_show_file(data) or journal_path(p).exists():
            opened = open_show(p)
            return opened.show, opened.pending
        return rig_from_dict(data, str(p)), None
    if str(path) in library_names():
        return load_show(path), None
    return load_rig(path), None
