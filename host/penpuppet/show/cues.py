"""A show's ``cues`` (format version 3) to and from JSON, every problem at its JSON path.

The cues are checked against the show's layers and rig: each names layers there (and a take of
its one layer), its range and blends are in bounds, a layer cue's mask names the rig's channels,
at most one cue is the idle cue (and not a layer cue), and every clip plays something."""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

from penpuppet.fileio import Checker, name_problem, shown_value
from penpuppet.perform.cues import EASINGS, MAX_BLEND, POLICIES, Blend, Cue, clip_span
from penpuppet.perform.layers import Layer, channel_index
from penpuppet.rig import Rig
from penpuppet.show.samples import TIME_LIMIT

CUES_SINCE = 3  # the show format's version that brought cues
FIELDS = {"name", "layers", "take", "range", "policy", "loop", "idle", "mask"}
FIELDS |= {"blend_in", "blend_out", "note"}


def cues_to_dict(cues: Sequence[Cue]) -> list[dict[str, Any]]:
    return [
        {
            "name": c.name,
            "layers": None if c.layers is None else list(c.layers),
            "take": c.take,
            "range": None if c.span is None else list(c.span),
            "policy": c.policy,
            "loop": c.loop,
            "idle": c.idle,
            "mask": None if c.mask is None else sorted(c.mask),
            "blend_in": _blend_to_dict(c.blend_in),
            "blend_out": _blend_to_dict(c.blend_out),
            "note": c.note,
        }
        for c in cues
    ]


def _blend_to_dict(b: Blend) -> dict[str, Any]:
    return {"seconds": b.seconds, "easing": b.easing}


def decode_cues(
    check: Checker, rig: Rig | None, layers: Sequence[Layer] | None, raw: Any, version: int
) -> tuple[Cue, ...]:
    """The cues of ``$.cues``; ``layers`` None when the show's layers had problems (the cues
    are then checked only as far as they can be on their own)."""
    if raw is None:
        return ()
    if version < CUES_SINCE:
        check.add("$.cues", f"a version {version} show has no cues (they came with version 3)")
        return ()
    cues: list[Cue] = []
    names: dict[str, int] = {}
    idle: int | None = None
    notes: dict[int, int] = {}
    for i, data in enumerate(check.list_of(raw, "$.cues")):
        here = f"$.cues[{i}]"
        check.unique_name(data, names, "$.cues", i, "cue")
        cue = _decode_cue(check, rig, layers, data, here)
        if cue is None:
            continue
        if cue.idle:
            if idle is not None:
                check.add(f"{here}.idle", f"a character has one idle cue ($.cues[{idle}] is)")
                continue
            idle = i
        if cue.note is not None:
            if cue.note in notes:
                check.add(f"{here}.note", f"note {cue.note} fires $.cues[{notes[cue.note]}]")
                continue
            notes[cue.note] = i
        cues.append(cue)
    return tuple(cues)


def _decode_cue(
    check: Checker, rig: Rig | None, layers: Sequence[Layer] | None, data: Any, where: str
) -> Cue | None:
    if not check.obj(data, where, FIELDS):
        return None
    ok = check.name(data.get("name"), f"{where}.name")
    by_name = {layer.name: layer for layer in layers or ()}
    chosen = data.get("layers")
    if chosen is not None:
        chosen = check.list_of(chosen, f"{where}.layers")
        if not chosen and isinstance(data.get("layers"), list):
            check.add(f"{where}.layers", "expected at least one layer (or null: every layer)")
            ok = False
        for j, name in enumerate(chosen):
            if (why := name_problem(name)) is not None:
                check.add(f"{where}.layers[{j}]", why)
                ok = False
            elif layers is not None and name not in by_name:
                check.add(f"{where}.layers[{j}]", f"no layer named {shown_value(name)} here")
                ok = False
        if len(set(map(str, chosen))) != len(chosen):
            check.add(f"{where}.layers", "a layer named twice")
            ok = False
    take = data.get("take")
    if take is not None:
        if isinstance(take, bool) or not isinstance(take, int) or take < 0:
            check.add(f"{where}.take", f"expected a take's index, got {shown_value(take)}")
            ok = False
        elif not (isinstance(chosen, list) and len(chosen) == 1):
            check.add(f"{where}.take", "a take is of one layer: name it alone in layers")
            ok = False
        elif ok and layers is not None and take >= len(by_name[chosen[0]].takes):
            n = len(by_name[chosen[0]].takes)
            check.add(f"{where}.take", f"layer {chosen[0]!r} has {n} takes, not {take + 1}")
            ok = False
    span = data.get("range")
    if span is not None:
        if not (
            isinstance(span, list)
            and len(span) == 2
            and check.number(span[0], f"{where}.range[0]", 0.0, TIME_LIMIT)
            and check.number(span[1], f"{where}.range[1]", 0.0, TIME_LIMIT)
        ):
            check.add(f"{where}.range", "expected [from, to] in seconds of the show")
            return None
        if not span[0] < span[1]:
            check.add(f"{where}.range", f"expected from < to, got {span[0]}..{span[1]}")
            ok = False
        span = (float(span[0]), float(span[1]))
    policy = data.get("policy", "interrupt")
    if policy not in POLICIES:
        check.add(f"{where}.policy", f"expected one of {', '.join(POLICIES)}, got {policy!r}")
        ok = False
    loop, idle = data.get("loop", False), data.get("idle", False)
    ok &= check.boolean(loop, f"{where}.loop") & check.boolean(idle, f"{where}.idle")
    if idle is True and policy == "layer":
        check.add(f"{where}.idle", "the idle cue is what plays underneath: not a layer cue")
        ok = False
    mask = data.get("mask")
    if mask is not None:
        if policy != "layer":
            check.add(f"{where}.mask", "only a layer cue has a mask (the others play it all)")
            ok = False
        names = check.list_of(mask, f"{where}.mask")
        for j, ch in enumerate(names):
            if (why := name_problem(ch)) is not None:
                check.add(f"{where}.mask[{j}]", why)
                ok = False
                continue
            try:
                if rig is not None:
                    channel_index(rig, ch)
            except KeyError:
                check.add(f"{where}.mask[{j}]", f"{shown_value(ch)} is not a channel of the rig")
                ok = False
        mask = frozenset(str(ch) for ch in names) if isinstance(mask, list) else None
    note = data.get("note")
    if note is not None and (
        isinstance(note, bool) or not isinstance(note, int) or not 0 <= note <= 127
    ):
        check.add(f"{where}.note", f"expected a MIDI note from 0 to 127, got {shown_value(note)}")
        ok = False
    blend_in = _decode_blend(check, data.get("blend_in"), f"{where}.blend_in")
    blend_out = _decode_blend(check, data.get("blend_out"), f"{where}.blend_out")
    if not ok or blend_in is None or blend_out is None:
        return None
    cue = Cue(
        data["name"],
        None if chosen is None else tuple(chosen),
        take,
        span,
        policy,
        loop,
        idle,
        mask,
        blend_in,
        blend_out,
        note,
    )
    if layers is not None and span is None:
        a, b = clip_span(cue, layers)
        if not b > a:
            check.add(where, "its clip plays nothing: its layers have no takes (give a range)")
            return None
    return cue


def _decode_blend(check: Checker, data: Any, where: str) -> Blend | None:
    if data is None:
        return Blend()
    if not check.obj(data, where, {"seconds", "easing"}):
        return None
    seconds = data.get("seconds", Blend.seconds)
    good = check.number(seconds, f"{where}.seconds", 0.0, MAX_BLEND)
    easing = data.get("easing", Blend.easing)
    if easing not in EASINGS:
        check.add(f"{where}.easing", f"expected one of {', '.join(EASINGS)}, got {easing!r}")
        good = False
    return Blend(float(seconds), easing) if good else None
