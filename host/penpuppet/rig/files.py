"""Rig and pose files (JSON), and the bundled character library.

The formats are documented in ``host/docs/formats.md``. Reading checks every field and reports
every problem with its JSON path; writing is canonical (the same rig always gives the same bytes)
and atomic.
"""

from __future__ import annotations

import math
import os
from typing import Any

from penpuppet.fileio import (
    LIMIT,
    Checker,
    FormatError,
    Library,
    Problem,
    dumps,
    is_number,
    name_problem,
    number_problem,
    read_document,
    short_key,
    shown_path,
    shown_value,
    type_name,
    within,
    write_atomic,
)
from penpuppet.rig.model import Joint, Rig
from penpuppet.rig.pose import Pose

RIG_FORMAT = "penpuppet-rig"
POSE_FORMAT = "penpuppet-pose"
VERSION = 1


# -- the library ---------------------------------------------------------------------------------


RIGS = Library("penpuppet.rig", "rig")


def library_names() -> list[str]:
    """Names of the bundled rigs."""
    return RIGS.names()


def load_rig(spec: str | os.PathLike[str]) -> Rig:
    """A rig from a file path, or a bundled rig by name (``child``, ``dog``...)."""
    if "\0" in str(spec) or not str(spec):
        raise FormatError([Problem("", "not a file name or a rig's name")], shown_path(spec))
    path = RIGS.path(spec)
    if path is not None:
        return rig_from_dict(read_document(path), shown_path(path))
    return rig_from_dict(*RIGS.bundled(str(spec)))


# -- rigs ----------------------------------------------------------------------------------------


def rig_from_dict(data: Any, source: str | None = None) -> Rig:
    """Build a rig from parsed JSON; raises FormatError listing every problem found."""
    check = Checker()
    if not check.header(data, RIG_FORMAT):
        raise check.error(source)
    check.unknown_keys(
        data, {"format", "version", "name", "root", "joints", "links", "effectors"}, "$"
    )
    name, root = data.get("name"), data.get("root")
    if not isinstance(name, str):
        check.add("$.name", f"expected a string, got {type_name(name)}")
    elif (why := name_problem(name, empty=True)) is not None:
        check.add("$.name", why)
    if not isinstance(root, str):
        check.add("$.root", f"expected a joint name, got {type_name(root)}")
    elif (why := name_problem(root)) is not None:
        check.add("$.root", why)
    joints: list[Joint] = []
    raw_joints = data.get("joints")
    if not isinstance(raw_joints, list):
        check.add("$.joints", f"expected a list, got {type_name(raw_joints)}")
        raw_joints = []
    for i, j in enumerate(raw_joints):
        where = f"$.joints[{i}]"
        if not isinstance(j, dict):
            check.add(where, f"expected an object, got {type_name(j)}")
            continue
        check.unknown_keys(j, {"name", "x", "y", "limits"}, where)
        ok = True
        if not isinstance(j.get("name"), str):
            check.add(f"{where}.name", f"expected a string, got {type_name(j.get('name'))}")
            ok = False
        elif (why := name_problem(j["name"])) is not None:
            check.add(f"{where}.name", why)
            ok = False
        for axis in ("x", "y"):
            v = j.get(axis)
            if not is_number(v, LIMIT):
                message = (
                    f"expected a number from {-LIMIT:g} to {LIMIT:g}, got {shown_value(v)}"
                    if is_number(v, math.inf)
                    else f"expected a finite number, got {type_name(v)}"
                )
                check.add(f"{where}.{axis}", message)
                ok = False
        limits = j.get("limits")
        if limits is not None and not (
            isinstance(limits, list)
            and len(limits) == 2
            and all(is_number(v, LIMIT) for v in limits)
        ):
            check.add(f"{where}.limits", "expected [min, max] in degrees" + within(limits))
            ok = False
        if ok:
            lim = None if limits is None else (float(limits[0]), float(limits[1]))
            joints.append(Joint(j["name"], float(j["x"]), float(j["y"]), lim))
    links: list[tuple[str, str]] = []
    raw_links = data.get("links")
    if not isinstance(raw_links, list):
        check.add("$.links", f"expected a list, got {type_name(raw_links)}")
        raw_links = []
    for i, link in enumerate(raw_links):
        if isinstance(link, list) and len(link) == 2 and all(name_problem(v) is None for v in link):
            links.append((link[0], link[1]))
        else:
            check.add(f"$.links[{i}]", "expected [joint name, joint name]")
    effectors = data.get("effectors")
    if effectors is not None and not (
        isinstance(effectors, list) and all(name_problem(v) is None for v in effectors)
    ):
        check.add("$.effectors", "expected a list of joint names")
        effectors = None
    check.raise_any(source)
    assert isinstance(name, str) and isinstance(root, str)  # checked above
    try:
        return Rig(
            name, tuple(joints), tuple(links), root, None if effectors is None else tuple(effectors)
        )
    except FormatError as e:
        raise FormatError(e.problems, source) from None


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
    check = Checker()
    if not check.header(data, POSE_FORMAT):
        raise check.error(source)
    check.unknown_keys(data, {"format", "version", "rig", "root", "angles_deg"}, "$")
    named = data.get("rig")
    given_names = data.get("angles_deg")
    unknown = set(given_names) - set(rig.index) if isinstance(given_names, dict) else set()
    if (
        isinstance(named, str)
        and named != rig.name
        and isinstance(given_names, dict)
        and len(unknown) >= 2
    ):
        # a pose of another character: one line, not one a joint
        raise FormatError(
            [
                Problem(
                    "$.rig",
                    f"this pose is for rig {short_key(named)!r}, not {rig.name!r} ({len(unknown)} "
                    f"of its {len(given_names)} joints are not in it)",
                )
            ],
            source,
        )
    root = data.get("root", [rig.rest.x, rig.rest.y])
    if not (isinstance(root, list) and len(root) == 2 and all(is_number(v, LIMIT) for v in root)):
        check.add("$.root", "expected [x, y]" + within(root))
        root = [0.0, 0.0]
    angles = list(rig.rest.angles.tolist())
    given = data.get("angles_deg", {})
    if not isinstance(given, dict):
        check.add("$.angles_deg", f"expected an object, got {type_name(given)}")
        given = {}
    for name, value in given.items():
        if name not in rig.index:
            check.add(f"$.angles_deg.{short_key(name)}", f"not a joint of rig {rig.name!r}")
        elif not is_number(value, math.inf):
            check.add(f"$.angles_deg.{name}", f"expected a finite number, got {type_name(value)}")
        elif (why := number_problem(value, -LIMIT, LIMIT)) is not None:
            check.add(f"$.angles_deg.{name}", why)
        else:
            angles[rig.index[name]] = math.radians(value)
    check.raise_any(source)
    return Pose.from_parts(float(root[0]), float(root[1]), angles)


def load_pose(rig: Rig, path: str | os.PathLike[str]) -> Pose:
    return pose_from_dict(rig, read_document(path), shown_path(path))
