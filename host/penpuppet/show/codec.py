"""The show document (``penpuppet-show``, documented in ``host/docs/formats.md``) to and from
its JSON: reading validates everything and reports every problem with its JSON path; writing
is canonical. Takes and their samples: ``samples``; the files themselves: ``files``."""

from __future__ import annotations

import re
from collections.abc import Mapping
from dataclasses import replace
from functools import partial
from pathlib import PurePosixPath
from typing import Any

from penpuppet.fileio import (
    Checker,
    dumps,
    name_problem,
    shown_value,
    type_name,
)
from penpuppet.pen.source import settings_from, settings_to_dict
from penpuppet.perform.keys import AXES, INTERPOLATORS, Key, KeySet
from penpuppet.perform.layers import HOLDS, MODES, Layer, channel_index
from penpuppet.perform.takes import DirectTake, PenTake, Take
from penpuppet.puppet.files import puppet_to_dict, puppets_of
from penpuppet.puppet.model import Puppet
from penpuppet.rig import Rig
from penpuppet.rig.files import pose_from_dict, pose_to_dict, rig_from_dict, rig_to_dict
from penpuppet.show.cues import cues_to_dict, decode_cues
from penpuppet.show.model import Show
from penpuppet.show.samples import (
    TIME_LIMIT,
    decode_channel_take,
    decode_samples,
    take_to_dict,
)
from penpuppet.show.skins import decode_skins, skin_to_dict
from penpuppet.show.tracks import audio_to_dict, decode_audio

SHOW_FORMAT = "penpuppet-show"
COLOUR = re.compile(r"#[0-9a-fA-F]{6}")  # a layer's colour in the app
# 4: several characters on a stage (``ensemble``); 3: audio tracks and cues; 2: a layer says
# what it holds outside its takes
VERSION = 4
STAGE_VERSION = 4  # the version that brought characters
# a show of one character is saved as version 3, which holds all of it: the readers of
# version 3 (an older penpuppet, a script) keep reading what the app and the examples save
CHARACTER_VERSION = 3
JSON = (".json",)
MAX_PANEL = 64
MAX_SKIN_PATH = 1024  # bytes in a path the show names (a skin's image, an audio file)


def is_show_file(data: Any) -> bool:
    return isinstance(data, dict) and data.get("format") == SHOW_FORMAT


def dumps_show(show: Show) -> str:
    return dumps(show_to_dict(show))


def show_to_dict(show: Show) -> dict[str, Any]:
    rig = show.rig
    return {
        "format": SHOW_FORMAT,
        "version": CHARACTER_VERSION,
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
                **({"colour": layer.colour} if layer.colour is not None else {}),
                "takes": [take_to_dict(t) for t in layer.takes],
            }
            for layer in show.layers
        ],
        "puppet": {
            backend: show.puppet_files.get(backend) or puppet_to_dict(puppet)
            for backend, puppet in show.puppet.items()
        }
        or None,
        **({"pen": settings_to_dict(show.pen)} if show.pen is not None else {}),
        **({"skins": [skin_to_dict(s) for s in show.skins]} if show.skins else {}),
        **audio_to_dict(show.audio),
        **({"cues": cues_to_dict(show.cues)} if show.cues else {}),
    }


def skin_path_problem(image: str) -> str | None:
    """Why an image path cannot be a skin's, or None."""
    return relative_path_problem(image, "a skin's image", (".png", ".svg"))


def relative_path_problem(image: str, what: str, kinds: tuple[str, ...]) -> str | None:
    """Why a path cannot be ``what`` (a skin's image, an audio track's file), or None: a show
    names its files by relative paths inside its own folder (so that opening one never reads,
    or saving writes, outside it), each ending in one of ``kinds``."""
    p = PurePosixPath(image.replace("\\", "/"))
    if not image or p.is_absolute() or re.match(r"^[A-Za-z]:", image):
        return "expected a path relative to the show's folder"
    if any(c < " " or c == "\x7f" for c in image):
        return f"the path of {what} cannot hold control characters (or NUL)"
    if len(image.encode("utf-8", "surrogatepass")) > MAX_SKIN_PATH or any(
        len(part.encode("utf-8", "surrogatepass")) > 255 for part in p.parts
    ):
        return (
            f"a path longer than the file system takes (at most {MAX_SKIN_PATH} bytes, 255 a name)"
        )
    if ".." in p.parts:
        return f"{what} must be inside the show's folder (no '..')"
    if p.suffix.lower() not in kinds:
        return f"{what} is a {', '.join(kinds[:-1])} or {kinds[-1]} file"
    return None


def _decode_key_set(check: Checker, rig: Rig | None, data: Any, where: str) -> KeySet | None:
    if not check.obj(data, where, {"name", "interpolator", "axes", "panel", "keys"}):
        return None
    ok = check.name(data.get("name"), f"{where}.name")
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
        pose = check.rebased(f"{here}.pose", partial(pose_from_dict, rig, pose_data))
        if pose is None:
            ok = False
            continue
        keys.append(Key((block[0], block[1]), pose, float(pressure)))
    if not ok or rig is None:
        return None
    return KeySet(data["name"], cols, rows, tuple(keys), interpolator, axes)


def _decode_layer(
    check: Checker,
    rig: Rig | None,
    key_sets: set[str],
    data: Any,
    where: str,
    version: int = VERSION,
) -> Layer | None:
    allowed = {
        *("name", "mask", "mode", "weight", "weight_from", "mute", "solo", "takes", "hold"),
        "colour",
    }
    if not check.obj(data, where, allowed):
        return None
    ok = check.name(data.get("name"), f"{where}.name")
    mask = data.get("mask")
    if mask is not None:
        names = check.list_of(mask, f"{where}.mask")
        for i, ch in enumerate(names):
            if (why := name_problem(ch)) is not None:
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
                        f"{shown_value(ch)} is not a channel of rig {rig.name!r} "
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
            channel_take = decode_channel_take(check, rig, t, here) if good else None
            if channel_take is None:
                ok = False
            else:
                takes.append(channel_take)
            continue
        if kind == "pen":
            if (why := name_problem(t.get("key_set"))) is not None:
                check.add(f"{here}.key_set", why)
                good = False
            elif t.get("key_set") not in key_sets:
                check.add(
                    f"{here}.key_set",
                    f"no key set named {shown_value(t.get('key_set'))} in this show",
                )
                good = False
        elif kind == "direct":
            if (why := name_problem(t.get("joint"))) is not None:
                check.add(f"{here}.joint", why)
                good = False
            elif rig is not None and t.get("joint") not in rig.index:
                check.add(
                    f"{here}.joint",
                    f"{shown_value(t.get('joint'))} is not a joint of rig {rig.name!r}",
                )
                good = False
        else:
            check.add(
                f"{here}.kind", f"expected 'pen', 'direct' or 'channels', got {shown_value(kind)}"
            )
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
        check.add(f"{where}.hold", f"expected one of {', '.join(HOLDS)}, got {shown_value(hold)}")
        return None
    if version < 2 and "hold" in data:
        check.add(f"{where}.hold", "a version 1 show has no hold (it came with version 2)")
        return None
    colour = data.get("colour")
    if colour is not None and not (isinstance(colour, str) and COLOUR.fullmatch(colour)):
        check.add(f"{where}.colour", f"expected a colour as '#rrggbb', got {shown_value(colour)}")
        return None
    layer = Layer(data["name"], tuple(takes), mask, mode, float(weight), weight_from, mute, solo)
    return replace(layer, hold=hold, colour=colour.lower() if colour is not None else None)


def show_from_dict(data: Any, source: str | None = None, folder: str | None = None) -> Show:
    """A one-character show (versions 1 to 3) from parsed JSON; raises FormatError listing
    every problem found. A version 4 document (characters on a stage) is ``ensemble``'s."""
    check = Checker()
    if not check.header(data, SHOW_FORMAT, newest=VERSION):
        raise check.error(source)
    given = data.get("version")
    version = given if isinstance(given, int) else VERSION
    if version >= STAGE_VERSION:
        check.add("$.version", f"a version {version} show holds characters: read as an ensemble")
        raise check.error(source)
    show = check.rebased("$", lambda: character_from_dict(data, version, folder))
    check.raise_any(source)
    assert show is not None
    return show


def character_from_dict(
    data: dict[str, Any], version: int, folder: str | None, *, audio: bool = True
) -> Show:
    """One character's part of a show document (the whole of a version 1 to 3 one, a
    character of a version 4 one: without ``audio``, which is the stage's), its problems at
    paths from ``$``, raised as one FormatError."""
    check = Checker()
    allowed = {"format", "version", "name", "rig", "key_sets", "layers", "puppet", "pen"}
    check.unknown_keys(data, allowed | {"skins", "cues"} | ({"audio"} if audio else set()), "$")
    check.name(data.get("name"), "$.name")
    rig_data = data.get("rig")
    if isinstance(rig_data, dict):
        rig_data = {"format": "penpuppet-rig", "version": 1, **rig_data}
    rig = check.rebased("$.rig", lambda: rig_from_dict(rig_data))
    key_sets: list[KeySet] = []
    names: dict[str, int] = {}
    raw_sets = check.list_of(data.get("key_sets", []), "$.key_sets")
    for i, ks in enumerate(raw_sets):
        check.unique_name(ks, names, "$.key_sets", i, "key set")
        key_set = _decode_key_set(check, rig, ks, f"$.key_sets[{i}]")
        if key_set is not None:
            key_sets.append(key_set)
    layers: list[Layer] = []
    layer_names: dict[str, int] = {}
    raw_layers = check.list_of(data.get("layers", []), "$.layers")
    for i, layer in enumerate(raw_layers):
        check.unique_name(layer, layer_names, "$.layers", i, "layer")
        decoded = _decode_layer(check, rig, set(names), layer, f"$.layers[{i}]", version)
        if decoded is not None:
            layers.append(decoded)
    whole = len(layers) == len(raw_layers) and len(layer_names) == len(layers)
    cues = decode_cues(check, rig, layers if whole else None, data.get("cues"), version)
    puppet = data.get("puppet")
    puppets: Mapping[str, Puppet] | None = {}
    if puppet is not None and not isinstance(puppet, dict):
        check.add("$.puppet", f"expected an object or null, got {type_name(puppet)}")
    elif puppet is not None and rig is not None:
        if version >= STAGE_VERSION:  # a stage's files are all inside its folder
            for backend, ref in puppet.items():
                why = isinstance(ref, str) and relative_path_problem(ref, "a puppet file", JSON)
                if why:
                    check.add(f"$.puppet.{backend}", why)
        puppets = check.rebased("$", lambda: puppets_of(rig, puppet, folder))
    pen = settings_from(check, data.get("pen"))
    skins = decode_skins(check, rig, data.get("skins", []), skin_path_problem)
    tracks = decode_audio(check, data.get("audio"), version, relative_path_problem)
    check.raise_any()
    assert rig is not None and puppets is not None
    return Show(
        data["name"],
        rig,
        tuple(key_sets),
        tuple(layers),
        puppets,
        pen,
        folder,
        tuple(skins),
        # a back-end's puppet file is named again when the show is saved
        {backend: ref for backend, ref in (puppet or {}).items() if isinstance(ref, str)},
        tracks,
        cues,
    )
