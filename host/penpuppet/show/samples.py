"""Takes in a show file, and their samples: base64 little-endian columns, exact, compact, and
fast to load (an hour at 200 Hz loads in well under a second). The show's codec (``codec``)
reads and writes the rest of the document."""

from __future__ import annotations

import base64
import binascii
from typing import Any

import numpy as np

from penpuppet.fileio import LIMIT, Checker, name_problem, shown_value, type_name
from penpuppet.perform.layers import channel_index
from penpuppet.perform.takes import ChannelSamples, ChannelTake, PenTake, Samples, Take
from penpuppet.rig import Rig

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


def _encode(a: np.ndarray, dtype: str) -> str:
    return base64.b64encode(np.ascontiguousarray(a, dtype=dtype).tobytes()).decode("ascii")


def samples_to_dict(s: Samples) -> dict[str, Any]:
    out: dict[str, Any] = {"count": len(s)}
    for name, dtype in COLUMNS:
        out[name] = _encode(getattr(s, name), dtype)
    return out


def take_to_dict(take: Take) -> dict[str, Any]:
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


def _count_problem(count: Any) -> str:
    if isinstance(count, int) and not isinstance(count, bool) and count > MAX_SAMPLES:
        return (
            f"expected a whole number of samples (at most {MAX_SAMPLES}), got {shown_value(count)}"
        )
    return f"expected a whole number of samples (1 or more), got {shown_value(count)}"


def decode_samples(check: Checker, data: Any, where: str) -> Samples | None:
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
            check.add(here, f"expected base64 text, got {type_name(raw)}")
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


def decode_channel_take(check: Checker, rig: Rig | None, t: dict, where: str) -> Take | None:
    names = t.get("channels")
    if not (isinstance(names, list) and names and all(name_problem(n) is None for n in names)):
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
