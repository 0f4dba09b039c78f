"""Puppet files (``penpuppet-puppet``): one puppet's channels and calibration, for a named rig.

``{"format": "penpuppet-puppet", "version": 1, "rig": "child", "backend": "feetech",
"model": "sts3215", "rate_hz": 100, "channels": [...]}``; ``rig`` is a bundled rig's name or a
rig file's path (relative to the puppet file). ``penpuppet calibrate`` writes them; ``play`` and
``live`` take one with ``--puppet``. A show's ``puppet`` object holds one such puppet per
back-end (without the header), or a puppet file's path. What a back-end's puppet may hold (its
addresses, its own fields) its descriptor says, found through the table of outputs.
"""

from __future__ import annotations

import dataclasses
import os
from collections.abc import Mapping
from pathlib import Path
from typing import Any, TypeGuard

from penpuppet.fileio import (
    Checker,
    FormatError,
    Problem,
    dumps,
    is_number,
    name_problem,
    read_document,
    shown_path,
    shown_value,
    write_atomic,
)
from penpuppet.puppet import default_puppet, descriptor, descriptors, puppet_backends
from penpuppet.puppet.model import Channel, Puppet, limit_problems
from penpuppet.rig import Rig, load_rig

PUPPET_FORMAT = "penpuppet-puppet"
UNITS_LIMIT = 1e9  # any number of a channel's calibration, in size

_CHANNEL_NUMBERS = (
    "neutral",
    "units_per_drive",
    "minimum",
    "maximum",
    "max_speed",
    "max_accel",
    "rest",
    "zero",
)


def puppet_to_dict(p: Puppet) -> dict[str, Any]:
    return {
        **p.options,
        "rate_hz": p.rate_hz,
        "channels": [
            {
                "address": c.address,
                "drive": c.drive,
                "direction": c.direction,
                **{k: getattr(c, k) for k in _CHANNEL_NUMBERS},
                **({} if c.bits is None else {"bits": c.bits}),
            }
            for c in p.channels
        ],
    }


def puppet_from_dict(rig: Rig, backend: str, data: Any, where: str = "$") -> Puppet:
    """A puppet from its JSON object; raises FormatError listing every problem with its path."""
    check = Checker()

    def number(v: Any) -> TypeGuard[float]:
        return is_number(v, UNITS_LIMIT)

    names = puppet_backends()
    if not isinstance(backend, str) or backend not in names:
        raise FormatError(
            [Problem(where, f"unknown back-end {shown_value(backend)} ({', '.join(names)})")]
        )
    kind = descriptor(backend)
    if not isinstance(data, dict):
        raise FormatError([Problem(where, "expected an object with rate_hz and channels")])
    foreign = [k for k in data if k not in ("rate_hz", "channels", *kind.options)]
    elsewhere = _options_of_others(backend) if foreign else {}
    for k in foreign:
        if k not in elsewhere:
            check.add(f"{where}.{k}", "unknown key")
    options = kind.check_options(data, where, check.add)
    for k, why in elsewhere.items():
        if data.get(k) is not None:
            check.add(f"{where}.{k}", why)
    rate = data.get("rate_hz", kind.rate_hz)
    if not (number(rate) and 1 <= rate <= 1000):
        check.add(f"{where}.rate_hz", f"expected 1 to 1000, got {shown_value(rate)}")
    channels: list[Channel] = []
    raw = data.get("channels")
    if not isinstance(raw, list) or not raw:
        check.add(f"{where}.channels", "expected a list of channels")
        raw = []
    seen: dict[int, int] = {}
    places: list[int] = []  # each channel's index in the file's list
    top = kind.addresses[-1]
    for i, c in enumerate(raw):
        at = f"{where}.channels[{i}]"
        if not isinstance(c, dict):
            check.add(at, "expected an object")
            continue
        allowed = {"address", "drive", "direction", *_CHANNEL_NUMBERS}
        for k in c:
            if k in kind.channel_options:
                continue
            if k not in allowed:
                why = _channel_options_of_others(backend).get(k, "unknown key")
                check.add(f"{at}.{k}", why)
        ok = True
        addr = c.get("address")
        if not (isinstance(addr, int) and not isinstance(addr, bool) and addr in kind.addresses):
            check.add(
                f"{at}.address",
                f"expected a whole number from {kind.addresses[0]} to {top}, "
                f"got {shown_value(addr)}",
            )
            ok = False
        elif addr in seen:
            check.add(
                f"{at}.address",
                f"address {addr} is used twice (first at {where}.channels[{seen[addr]}])",
            )
            ok = False
        else:
            seen[addr] = i
        drive = c.get("drive")
        problem = name_problem(drive)
        if problem is None and isinstance(drive, str):  # a name: one of the rig's drives?
            problem = drive_problem(rig, drive)
        if problem is not None:
            check.add(f"{at}.drive", problem)
            ok = False
        direction = c.get("direction", 1)
        if direction not in (1, -1) or isinstance(direction, bool):
            check.add(f"{at}.direction", f"expected 1 or -1, got {shown_value(direction)}")
            ok = False
        values: dict[str, Any] = {}  # the numbers, by field
        for k in _CHANNEL_NUMBERS:
            v = c.get(k, 0.0 if k == "zero" else None)
            if not number(v):
                check.add(
                    f"{at}.{k}", f"expected a number within {UNITS_LIMIT:g}, got {shown_value(v)}"
                )
                ok = False
            else:
                values[k] = float(v)
        if ok:
            if values["units_per_drive"] <= 0:
                check.add(f"{at}.units_per_drive", "must be positive")
                ok = False
            if not values["minimum"] < values["maximum"]:
                check.add(f"{at}", "minimum must be below maximum")
                ok = False
            elif not values["minimum"] <= values["rest"] <= values["maximum"]:
                check.add(f"{at}.rest", "must lie within minimum..maximum")
                ok = False
            if values["max_speed"] <= 0 or values["max_accel"] <= 0:
                check.add(f"{at}", "max_speed and max_accel must be positive")
                ok = False
        said = len(check.problems)
        own = kind.check_channel_options(c, at, check.add)
        if len(check.problems) > said:
            ok = False  # (left out: a channel of the wrong width would seem to overlap others)
        if ok:
            assert isinstance(addr, int) and isinstance(drive, str)  # as checked above
            channel = Channel(addr, drive, direction=direction, **values)
            channels.append(dataclasses.replace(channel, **own) if own else channel)
            places.append(i)
    kind.check_channels(options, channels, places, data, where, check.add)
    check.raise_any()
    return Puppet(backend, tuple(channels), float(rate), options)


def drive_problem(rig: Rig, drive: str) -> str | None:
    """Why a channel cannot drive ``drive`` on ``rig`` (None: it can)."""
    if drive in ("root_x", "root_y") or drive in rig.index:
        return None
    return f"{shown_value(drive)} is not a joint of rig {rig.name!r}, root_x or root_y"


def _options_of_others(backend: str) -> dict[str, str]:
    """The fields other back-ends' puppets have and this one's do not, each with what is said
    when this one has it (``sacn`` and ``artnet`` puppets share ``bits``)."""
    own = descriptor(backend).options
    return {
        k: why
        for d in descriptors()
        if d.name != backend
        for k, why in d.options.items()
        if k not in own
    }


def _channel_options_of_others(backend: str) -> dict[str, str]:
    """As ``_options_of_others``, for the fields of a channel."""
    own = descriptor(backend).channel_options
    return {
        k: why
        for d in descriptors()
        if d.name != backend
        for k, why in d.channel_options.items()
        if k not in own
    }


def puppets_of(
    rig: Rig, settings: Mapping[str, Any] | None, folder: str | None = None
) -> dict[str, Puppet]:
    """The puppets a show's ``puppet`` object describes, by back-end. A back-end's entry is a
    puppet object, or the path of a puppet file relative to the show's ``folder``."""
    out = {}
    for backend, data in (settings or {}).items():
        where = f"$.puppet.{backend}"
        if isinstance(data, str):
            path = os.path.join(folder or ".", data)
            try:
                puppet, _ = load_puppet(path, rig, limits=False)
            except FormatError as e:
                raise FormatError([Problem(where, f"{data}: {p}") for p in e.problems]) from None
            if puppet.backend != backend:
                raise FormatError([Problem(where, f"{data} is a {puppet.backend} puppet")])
            out[backend] = puppet
        else:
            out[backend] = puppet_from_dict(rig, backend, data, where)
    return out


def puppet_for(rig: Rig, backend: str, puppets: Mapping[str, Puppet] | None = None) -> Puppet:
    """The show's puppet for a back-end (``puppets``: the show's, by back-end), or the default
    one (a channel per joint). The show's must drive joints ``rig`` has (the app edits the
    drawing under a loaded show): a FormatError says which channel does not."""
    puppet = (puppets or {}).get(backend)
    if puppet is None:
        return default_puppet(rig, backend)
    problems = [
        Problem(f"$.puppet.{backend}.channels[{i}].drive", why)
        for i, c in enumerate(puppet.channels)
        if (why := drive_problem(rig, c.drive)) is not None
    ]
    if problems:
        raise FormatError(problems)
    return puppet


def save_puppet(puppet: Puppet, rig_ref: str, path: str | os.PathLike[str]) -> None:
    data = {
        "format": PUPPET_FORMAT,
        "version": 1,
        "rig": rig_ref,
        "backend": puppet.backend,
        **puppet_to_dict(puppet),
    }
    write_atomic(path, dumps(data), kind=PUPPET_FORMAT)


def load_puppet(
    path: str | os.PathLike[str], rig: Rig | None = None, *, limits: bool = True
) -> tuple[Puppet, Rig]:
    """A puppet file and the rig it belongs to (``rig``, if given, must have its joints). With
    ``limits``, its ranges must also be able to become the rig's joint limits (as ``--puppet``
    attaches them); a show's own puppet is not held to that when the show loads."""
    p = Path(path)
    source = shown_path(p)
    data: Any = read_document(p)
    check = Checker()
    if not check.header(data, PUPPET_FORMAT) or check.problems:
        raise check.error(source)
    if rig is None:
        ref = data.get("rig")
        if not isinstance(ref, str) or not ref or "\0" in ref or len(ref) > 4096:
            raise FormatError([Problem("$.rig", "expected a rig name or path")], source)
        local = p.parent / ref
        try:
            here = ref.endswith(".json") and local.exists()
        except OSError:  # a name too long for the file system
            here = False
        try:
            rig = load_rig(local if here else ref)
        except FormatError as e:
            raise FormatError(
                [Problem("$.rig", f"{e.source or ref}: {q}") for q in e.problems], source
            ) from None
    backend = data.get("backend")
    names = puppet_backends()
    if not isinstance(backend, str) or backend not in names:
        raise FormatError(
            [
                Problem(
                    "$.backend", f"expected one of {', '.join(names)}, got {shown_value(backend)}"
                )
            ],
            source,
        )
    body = {k: v for k, v in data.items() if k not in ("format", "version", "rig", "backend")}
    try:
        puppet = puppet_from_dict(rig, backend, body)
    except FormatError as e:
        raise FormatError(e.problems, source) from None
    problems = limit_problems(rig, puppet) if limits else []
    if problems:
        raise FormatError(problems, source)
    return puppet, rig
