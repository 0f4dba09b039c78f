"""The character as drawn, which may not be a valid rig yet, and its problems shown in place.

The drawing may be invalid while it is being drawn (a cycle, a loose part, no root yet):
``problems`` says what and where (JSON paths, as a rig file's problems), ``marks_of`` puts each
on the joints and links it concerns, and the drawing is a rig again once it is valid.
"""

from __future__ import annotations

import re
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
