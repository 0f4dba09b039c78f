"""Rig and pose files (JSON), and the bundled character library.

The formats are documented in ``host/docs/formats.md``. Reading checks every field and reports
every problem with its JSON path; writing is canonical (the same rig always gives the same bytes)
and atomic.
"""

from __future__ import annotations

import json
import math
import os
from collections.abc import Mapping
from importlib import resources
from pathlib import Path
from typing import Any

from penpuppet.fileio import FileProblem, read_json, shown_path, write_atomic
from penpuppet.rig.model import Joint, Problem, Rig, RigError
from penpuppet.rig.pose import Pose

RIG_FORMAT = "penpuppet-rig"
POSE_FORMAT = "penpuppet-pose"
VERSION = 1


# -- the library ---------------------------------------------------------------------------------


def library_names() -> list[str]:
    """Names of the bundled rigs."""
    folder = resources.files("penpuppet.rig") / "library"
    return sorted(p.name[:-5] for p in folder.iterdir() if p.name.endswith(".json"))


def load_rig(spec: str | os.PathLike[str]) -> Rig:
    """A rig from a file path, or a bundled rig by name (``child``, ``dog``...)."""
    path = Path(spec)
    if "\0" in str(spec) or not str(spec):
        raise RigError([Problem("", "not a file name or a rig's name")], shown_path(spec))
    if path.suffix == ".json" or _exists(path) or os.sep in str(spec):
        return rig_from_dict(_read(path), shown_path(path))
    name = str(spec)
    if name in library_names():
        resource = resources.files("penpuppet.rig") / "library" / f"{name}.json"
        return rig_from_dict(json.loads(resource.read_text("utf-8")), f"bundled rig {name!r}")
    raise RigError(
        [
            Problem(
                "", f"no such file, and no bundled rig of that name ({', '.join(library_names())})"
            )
        ],
        shown_path(name),
    )


def _exists(path: Path) -> bool:
    try:
        return path.exists()
    except (OSError, ValueError):  # a name too long for the file system, say
        return False


def _read(path: Path) -> Any:
    try:
        return read_json(path)
    except FileProblem as e:
        raise RigError([Problem(e.where or "", e.message)], e.path) from None


# -- rigs ----------------------------------------------------------------------------------------


# Bounds on what a file may hold, so that whatever loads also plays, exports and draws.
LIMIT = 1e6  # coordinates and offsets (rig units) and angles (degrees): no drawing needs more
BIG = 1e15  # any other number a file holds, unless its own range is narrower
NAME_LENGTH = 200  # characters in a name (a joint, a layer, a key set...)


def _is_number(v: Any, limit: float = BIG) -> bool:
    """A finite JSON number of at most ``limit`` in size. Integers of any length are compared
    exactly (``float()`` of one with hundreds of digits would raise)."""
    if isinstance(v, bool) or not isinstance(v, int | float):
        return False
    if isinstance(v, float) and not math.isfinite(v):
        return False
    return -limit <= v <= limit


def _type_name(v: Any) -> str:
    return {dict: "an object", list: "a list", str: "a string", bool: "true/false"}.get(
        type(v), "null" if v is None else "a number"
    )


def _shown(v: Any) -> str:
    """A value as a message shows it: short, whatever it is."""
    if isinstance(v, bool) or v is None:
        return repr(v)
    if isinstance(v, int):
        return str(v) if abs(v) < 10**15 else f"a number of {len(str(abs(v)))} digits"
    if isinstance(v, float):
        return f"{v:g}"
    if isinstance(v, str):
        return repr(v) if len(v) <= 60 else repr(v[:40]) + f"... ({len(v)} characters)"
    return _type_name(v)


def _number_problem(v: Any, lo: float = -BIG, hi: float = BIG) -> str | None:
    if _is_number(v, max(abs(lo), abs(hi))) and lo <= v <= hi:
        return None
    got = _shown(v) if _is_number(v, math.inf) else _type_name(v)
    return f"expected a number from {lo:g} to {hi:g}, got {got}"


def _name_problem(v: Any, empty: bool = False) -> str | None:
    """Why ``v`` cannot be a name (of a joint, a layer...), or None."""
    if not isinstance(v, str):
        return f"expected a name, got {_type_name(v)}"
    if not v and not empty:
        return "expected a name, got an empty string"
    if len(v) > NAME_LENGTH:
        return f"a name of {len(v)} characters: at most {NAME_LENGTH}"
    if any(c < " " or "\x7f" <= c <= "\x9f" or c in "\u2028\u2029" for c in v):
        return f"a name cannot hold control characters, got {_shown(v)}"
    return None


def _within(values: Any) -> str:
    """ ", each within LIMIT" when the values are numbers, only too large."""
    if (
        isinstance(values, list)
        and len(values) == 2
        and all(_is_number(v, math.inf) for v in values)
        and not all(_is_number(v, LIMIT) for v in values)
    ):
        return f", each within {LIMIT:g}"
    return ""


def _short(key: str) -> str:
    """A JSON key as a path shows it."""
    return key if len(key) <= 60 and key.isprintable() else repr(key[:40]) + "..."


def _check_header(data: Any, fmt: str, problems: list[Problem], newest: int = VERSION) -> bool:
    if not isinstance(data, dict):
        problems.append(Problem("$", f"expected a {fmt} object, got {_type_name(data)}"))
        return False
    if data.get("format") != fmt:
        problems.append(Problem("$.format", f"expected {fmt!r}, got {data.get('format')!r}"))
        return False
    version = data.get("version")
    if not isinstance(version, int) or isinstance(version, bool) or version < 1:
        problems.append(Problem("$.version", f"expected a whole number, got {_shown(version)}"))
    elif version > newest:
        problems.append(
            Problem(
                "$.version",
                f"version {_shown(version)} is newer than this penpuppet reads ({newest})",
            )
        )
    return True


def _unknown_keys(obj: Mapping[str, Any], allowed: set[str], where: str) -> list[Problem]:
    return [Problem(f"{where}.{_short(k)}", "unknown key") for k in obj if k not in allowed]


def rig_from_dict(data: Any, source: str | None = None) -> Rig:
    """Build a rig from parsed JSON; raises RigError listing every problem found."""
    problems: list[Problem] = []
    if not _check_header(data, RIG_FORMAT, problems):
        raise RigError(problems, source)
    problems += _unknown_keys(
        data, {"format", "version", "name", "root", "joints", "links", "effectors"}, "$"
    )
    name, root = data.get("name"), data.get("root")
    if not isinstance(name, str):
        problems.append(Problem("$.name", f"expected a string, got {_type_name(name)}"))
    elif (why := _name_problem(name, empty=True)) is not None:
        problems.append(Problem("$.name", why))
    if not isinstance(root, str):
        problems.append(Problem("$.root", f"expected a joint name, got {_type_name(root)}"))
    elif (why := _name_problem(root)) is not None:
        problems.append(Problem("$.root", why))
    joints: list[Joint] = []
    raw_joints = data.get("joints")
    if not isinstance(raw_joints, list):
        problems.append(Problem("$.joints", f"expected a list, got {_type_name(raw_joints)}"))
        raw_joints = []
    for i, j in enumerate(raw_joints):
        where = f"$.joints[{i}]"
        if not isinstance(j, dict):
            problems.append(Problem(where, f"expected an object, got {_type_name(j)}"))
            continue
        problems += _unknown_keys(j, {"name", "x", "y", "limits"}, where)
        ok = True
        if not isinstance(j.get("name"), str):
            problems.append(
                Problem(f"{where}.name", f"expected a string, got {_type_name(j.get('name'))}")
            )
            ok = False
        elif (why := _name_problem(j["name"])) is not None:
            problems.append(Problem(f"{where}.name", why))
            ok = False
        for axis in ("x", "y"):
            v = j.get(axis)
            if not _is_number(v, LIMIT):
                message = (
                    f"expected a number from {-LIMIT:g} to {LIMIT:g}, got {_shown(v)}"
                    if _is_number(v, math.inf)
                    else f"expected a finite number, got {_type_name(v)}"
                )
                problems.append(Problem(f"{where}.{axis}", message))
                ok = False
        limits = j.get("limits")
        if limits is not None and not (
            isinstance(limits, list)
            and len(limits) == 2
            and all(_is_number(v, LIMIT) for v in limits)
        ):
            problems.append(
                Problem(f"{where}.limits", "expected [min, max] in degrees" + _within(limits))
            )
            ok = False
        if ok:
            lim = None if limits is None else (float(limits[0]), float(limits[1]))
            joints.append(Joint(j["name"], float(j["x"]), float(j["y"]), lim))
    links: list[tuple[str, str]] = []
    raw_links = data.get("links")
    if not isinstance(raw_links, list):
        problems.append(Problem("$.links", f"expected a list, got {_type_name(raw_links)}"))
        raw_links = []
    for i, link in enumerate(raw_links):
        if (
            isinstance(link, list)
            and len(link) == 2
            and all(_name_problem(v) is None for v in link)
        ):
            links.append((link[0], link[1]))
        else:
            problems.append(Problem(f"$.links[{i}]", "expected [joint name, joint name]"))
    effectors = data.get("effectors")
    if effectors is not None and not (
        isinstance(effectors, list) and all(_name_problem(v) is None for v in effectors)
    ):
        problems.append(Problem("$.effectors", "expected a list of joint names"))
        effectors = None
    if problems:
        raise RigError(problems, source)
    try:
        return Rig(
            name, tuple(joints), tuple(links), root, None if effectors is None else tuple(effectors)
        )
    except RigError as e:
        raise RigError(e.problems, source) from None


def rig_to_dict(rig: Rig) -> dict[str, Any]:
    data: dict[str, Any] = {
        "format": RIG_FORMAT,
        "version": VERSION,
        "name": rig.name,
        "root": rig.root,
    }
    if rig.effectors is not None:
        data["effectors"] = list(rig.effectors)
    data["joints"] = []
    for j in rig.joints:
        entry: dict[str, Any] = {"name": j.name, "x": j.x, "y": j.y}
        if j.limits_deg is not None:
            entry["limits"] = list(j.limits_deg)
        data["joints"].append(entry)
    data["links"] = [list(link) for link in rig.links]
    return data


def dumps(data: Mapping[str, Any]) -> str:
    """Canonical JSON: two-space indent, list items of objects one per line, a final newline."""
    lines = ["{"]
    items = list(data.items())
    for n, (key, value) in enumerate(items):
        comma = "," if n < len(items) - 1 else ""
        if isinstance(value, list) and value and all(isinstance(v, dict | list) for v in value):
            lines.append(f"  {json.dumps(key)}: [")
            for m, v in enumerate(value):
                lines.append("    " + json.dumps(v) + ("," if m < len(value) - 1 else ""))
            lines.append(f"  ]{comma}")
        else:
            lines.append(f"  {json.dumps(key)}: {json.dumps(value)}{comma}")
    lines.append("}")
    return "\n".join(lines) + "\n"


def save_rig(rig: Rig, path: str | os.PathLike[str]) -> None:
    write_atomic(path, dumps(rig_to_dict(rig)), kind=RIG_FORMAT)


# -- poses ---------------------------------------------------------------------------------------


def pose_to_dict(rig: Rig, pose: Pose) -> dict[str, Any]:
    return {
        "format": POSE_FORMAT,
        "version": VERSION,
        "rig": rig.name,
        "root": [pose.x, pose.y],
        "angles_deg": {
            n: math.degrees(a) for n, a in zip(rig.joint_names, pose.angles.tolist(), strict=True)
        },
    }


def pose_from_dict(rig: Rig, data: Any, source: str | None = None) -> Pose:
    """A pose of ``rig``; angles the file does not give keep the rig's rest angles."""
    problems: list[Problem] = []
    if not _check_header(data, POSE_FORMAT, problems):
        raise RigError(problems, source)
    problems += _unknown_keys(data, {"format", "version", "rig", "root", "angles_deg"}, "$")
    named = data.get("rig")
    given_names = data.get("angles_deg")
    unknown = set(given_names) - set(rig.index) if isinstance(given_names, dict) else set()
    if isinstance(named, str) and named != rig.name and len(unknown) >= 2:
        # a pose of another character: one line, not one a joint
        raise RigError(
            [
                Problem(
                    "$.rig",
                    f"this pose is for rig {_short(named)!r}, not {rig.name!r} ({len(unknown)} "
                    f"of its {len(given_names)} joints are not in it)",
                )
            ],
            source,
        )
    root = data.get("root", [rig.rest.x, rig.rest.y])
    if not (isinstance(root, list) and len(root) == 2 and all(_is_number(v, LIMIT) for v in root)):
        problems.append(Problem("$.root", "expected [x, y]" + _within(root)))
        root = [0.0, 0.0]
    angles = list(rig.rest.angles.tolist())
    given = data.get("angles_deg", {})
    if not isinstance(given, dict):
        problems.append(Problem("$.angles_deg", f"expected an object, got {_type_name(given)}"))
        given = {}
    for name, value in given.items():
        if name not in rig.index:
            problems.append(
                Problem(f"$.angles_deg.{_short(name)}", f"not a joint of rig {rig.name!r}")
            )
        elif not _is_number(value, math.inf):
            problems.append(
                Problem(
                    f"$.angles_deg.{name}", f"expected a finite number, got {_type_name(value)}"
                )
            )
        elif (why := _number_problem(value, -LIMIT, LIMIT)) is not None:
            problems.append(Problem(f"$.angles_deg.{name}", why))
        else:
            angles[rig.index[name]] = math.radians(value)
    if problems:
        raise RigError(problems, source)
    return Pose.from_parts(float(root[0]), float(root[1]), angles)


def load_pose(rig: Rig, path: str | os.PathLike[str]) -> Pose:
    return pose_from_dict(rig, _read(Path(path)), shown_path(path))
