"""A whole show document to and from its JSON: one character (versions 1 to 3, and what a
show of one character is saved as: ``codec``) or several on a stage (version 4), each
character's part read as a one-character show's is, its problems at its place
(``$.characters[1].layers[0]...``)."""

from __future__ import annotations

from functools import partial
from typing import Any

from penpuppet.fileio import LIMIT, Checker, dumps, is_number, within
from penpuppet.show.codec import (
    SHOW_FORMAT,
    STAGE_VERSION,
    VERSION,
    character_from_dict,
    relative_path_problem,
    show_from_dict,
    show_to_dict,
)
from penpuppet.show.model import Character, Ensemble, Placement
from penpuppet.show.tracks import audio_to_dict, decode_audio

MAX_CHARACTERS = 64
SCALE = (1e-3, 1e3)  # how much smaller or larger a character may stand than it was drawn
STAGE_KEYS = {"format", "version", "name", "audio", "characters"}


def dumps_ensemble(ensemble: Ensemble) -> str:
    return dumps(ensemble_to_dict(ensemble))


def ensemble_to_dict(ensemble: Ensemble) -> dict[str, Any]:
    """A show of one character as version 3 (``codec.show_to_dict``), else version 4."""
    solo = ensemble.solo()
    if solo is not None:
        return show_to_dict(solo)
    characters = []
    for c in ensemble.characters:
        part = show_to_dict(c.show)
        for key in ("format", "version", "name"):
            del part[key]
        place = {"offset": list(c.place.offset), "scale": c.place.scale}
        characters.append({"name": c.name, "place": place, **part})
    return {
        "format": SHOW_FORMAT,
        "version": VERSION,
        "name": ensemble.name,
        **audio_to_dict(ensemble.audio),
        "characters": characters,
    }


def ensemble_from_dict(data: Any, source: str | None = None, folder: str | None = None) -> Ensemble:
    """A show of any version, as its characters; raises FormatError listing every problem."""
    check = Checker()
    if not check.header(data, SHOW_FORMAT, newest=VERSION):
        raise check.error(source)
    version = data.get("version")
    if not isinstance(version, int) or version < STAGE_VERSION:
        return Ensemble.of(show_from_dict(data, source, folder))
    check.raise_any(source)  # a version newer than this penpuppet reads
    check.unknown_keys(data, STAGE_KEYS, "$")
    check.name(data.get("name"), "$.name")
    audio = decode_audio(check, data.get("audio"), version, relative_path_problem)
    characters: list[Character] = []
    names: dict[str, int] = {}
    raw = check.list_of(data.get("characters"), "$.characters")
    if not raw and isinstance(data.get("characters"), list):
        check.add("$.characters", "a show has at least one character")
    if len(raw) > MAX_CHARACTERS:
        check.add("$.characters", f"{len(raw)} characters: at most {MAX_CHARACTERS}")
        raw = []
    for i, part in enumerate(raw):
        here = f"$.characters[{i}]"
        if not isinstance(part, dict):
            check.obj(part, here, set())
            continue
        check.unique_name(part, names, "$.characters", i, "character")
        place = _decode_place(check, part.get("place"), f"{here}.place")
        own = {k: v for k, v in part.items() if k != "place"}
        read = partial(character_from_dict, own, version, folder, audio=False)
        show = check.rebased(here, read)
        if show is not None and place is not None:
            characters.append(Character(show, place))
    check.raise_any(source)
    return Ensemble(data["name"], tuple(characters), audio, folder)


def _decode_place(check: Checker, raw: Any, where: str) -> Placement | None:
    if raw is None:
        return Placement()
    if not check.obj(raw, where, {"offset", "scale"}):
        return None
    offset = raw.get("offset", [0.0, 0.0])
    ok = True
    if not (
        isinstance(offset, list) and len(offset) == 2 and all(is_number(v, LIMIT) for v in offset)
    ):
        check.add(f"{where}.offset", "expected [x, y]" + within(offset))
        ok = False
    scale = raw.get("scale", 1.0)
    ok &= check.number(scale, f"{where}.scale", *SCALE)
    if not ok:
        return None
    return Placement((float(offset[0]), float(offset[1])), float(scale))
