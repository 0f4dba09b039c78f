"""The character as drawn, which may not be a valid rig yet, and its problems shown in place.

The drawing may be invalid while it is being drawn (a cycle, a loose part, no root yet):
``problems`` says what and where (JSON paths, as a rig file's problems), ``marks_of`` puts each
on the joints and links it concerns, and the drawing is a rig again once it is valid.
"""

from __future__ import annotations

import re
from collections import deque
from dataclasses import dataclass
from functools import cached_property

from penpuppet.fileio import FormatError, Problem
from penpuppet.rig.model import Joint, Rig


@dataclass(frozen=True)
class Drawing:
    """The character as drawn: it may not be a valid rig yet."""

    name: str
    joints: tuple[Joint, ...] = ()
    links: tuple[tuple[str, str], ...] = ()
    root: str | None = None

    @cached_property
    def rig(self) -> Rig | None:
        try:
            return self._build()
        except FormatError:
            return None

    @cached_property
    def problems(self) -> tuple[Problem, ...]:
        if not self.joints:
            return (Problem("$.joints", "click the canvas to place a joint"),)
        try:
            self._build()
        except FormatError as e:
            return e.problems
        return ()

    def _build(self) -> Rig:
        root = self.root if self.root is not None else (self.joints[0].name if self.joints else "")
        if self.root is None and self.joints and self.links:
            raise FormatError([Problem("$.root", "click a joint to make it the root")])
        return Rig(self.name, self.joints, self.links, root)

    @classmethod
    def of(cls, rig: Rig) -> Drawing:
        return cls(rig.name, rig.joints, rig.links, rig.root)


@dataclass(frozen=True)
class Mark:
    """A problem shown in place: on these joints and links, with its message."""

    message: str
    joints: tuple[str, ...] = ()
    links: tuple[tuple[str, str], ...] = ()


def marks_of(d: Drawing) -> list[Mark]:
    """The drawing's problems, each on the joints and links it concerns."""
    out = []
    for p in d.problems:
        m = re.match(r"\$\.links\[(\d+)\]", p.where)
        j = re.match(r"\$\.joints\[(\d+)\]", p.where)
        if m and int(m[1]) < len(d.links):
            link = d.links[int(m[1])]
            named = re.findall(r"'([^']+)'", p.message) or list(link)
            cycle = p.message.split(": ", 1)[1].split(" - ") if "cycle" in p.message else []
            out.append(Mark(p.message, tuple(cycle or named), (link,)))
        elif j and int(j[1]) < len(d.joints):
            out.append(Mark(p.message, (d.joints[int(j[1])].name,)))
        elif "disconnected parts" in p.message:  # mark the parts away from the root's
            groups = [
                [n.strip() for n in g.split(",")] for g in re.findall(r"\{([^}]*)\}", p.message)
            ]
            main = next((g for g in groups if d.root in g), max(groups, key=len))
            loose = [n for g in groups if g is not main for n in g]
            out.append(Mark(p.message, tuple(loose)))
        else:
            out.append(Mark(p.message))
    return out


def new_joint_name(d: Drawing, x: float, y: float, link_from: str | None = None) -> str:
    """A name for a joint placed at ``x``, ``y`` (linked from ``link_from``): ``root`` for the
    first joint; else which way it lies from the root as drawn (up, down, left, right, or
    between: ``down_left``; a joint linked from one to a side keeps that side, so a limb keeps
    it to its end) and how many links it is from the root (its parent's count and one; a joint
    on its own counts one). A leg drawn down to the left of the hip is ``down_left_1`` (the
    knee) and ``down_left_2`` (the foot); the head over the chest is ``up_2``. Left and right
    are the screen's (as the bundled ``_l`` and ``_r``). A taken name gets a letter
    (``up_2b``)."""
    taken = {j.name for j in d.joints}
    root = next((j for j in d.joints if j.name == d.root), d.joints[0] if d.joints else None)
    if root is None:
        return _free("root", taken)
    vertical, side = _way(x - root.x, y - root.y)
    parent = next((j for j in d.joints if j.name == link_from), None)
    if side is None and parent is not None and parent is not root:
        side = _way(parent.x - root.x, parent.y - root.y)[1]  # the limb's side
    way = "_".join(w for w in (vertical, side) if w is not None)
    depth = _links_from(d, root.name).get(link_from, 0) + 1 if link_from is not None else 1
    return _free(f"{way}_{depth}", taken)


def _way(dx: float, dy: float) -> tuple[str | None, str | None]:
    """Up or down, left or right, or both: within about 9 degrees of the vertical (a spine)
    or 17 of the horizontal, only that axis's word."""
    vertical = "up" if dy >= 0 else "down"
    side = "left" if dx < 0 else "right"
    if abs(dx) <= 0.15 * abs(dy):
        return vertical, None
    if abs(dy) <= 0.3 * abs(dx):
        return None, side
    return vertical, side


def _free(name: str, taken: set[str]) -> str:
    if name not in taken:
        return name
    for letter in "bcdefghijklmnopqrstuvwxyz":
        if f"{name}{letter}" not in taken:
            return f"{name}{letter}"
    n = 2
    while f"{name}_{n}" in taken:
        n += 1
    return f"{name}_{n}"


def _links_from(d: Drawing, start: str) -> dict[str, int]:
    """How many links each joint reachable from ``start`` is from it."""
    near: dict[str, list[str]] = {}
    for a, b in d.links:
        near.setdefault(a, []).append(b)
        near.setdefault(b, []).append(a)
    depth, queue = {start: 0}, deque([start])
    while queue:
        j = queue.popleft()
        for k in near.get(j, ()):
            if k not in depth:
                depth[k] = depth[j] + 1
                queue.append(k)
    return depth
