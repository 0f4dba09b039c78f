"""Rigs: joints and links drawn as an undirected graph, made a tree by choosing a root.

The author draws named joints (points) and links (pairs of joints) in any topology. Choosing a
root joint turns the graph into a tree (paper section 1.1, Fig. 1): every other joint gets a
parent joint, and the link from its parent to it is the bone whose rotation the joint carries.

Angles are named after joints: the angle of joint ``j`` is the rotation of the link that leads to
``j``, measured at ``j``'s parent joint, counter-clockwise from the direction of the parent's own
incoming link (formula 1, the axis-position representation). The root's angle is the character's
world orientation. Coordinates are y-up, angles in radians here and degrees in files.
"""

from __future__ import annotations

import math
from collections import deque
from collections.abc import Iterable, Mapping
from dataclasses import dataclass, field
from functools import cached_property

from penpuppet.fileio import FormatError, Problem
from penpuppet.rig.pose import Pose

# Links shorter than this (in rig units) cannot carry a direction.
MIN_LINK_LENGTH = 1e-9


@dataclass(frozen=True)
class Joint:
    """A named point of the drawing; ``limits_deg`` bounds its angle (see the module docstring)."""

    name: str
    x: float
    y: float
    limits_deg: tuple[float, float] | None = None


@dataclass(frozen=True)
class Rig:
    """A character: its drawing (joints, links), its root and its end effectors.

    Construction validates everything and raises :class:`FormatError` listing every problem. The
    derived tree (``parent``, ``order``, ``lengths``...) is indexed like ``joints``.
    ``effectors`` defaults to the leaves of the tree.
    """

    name: str
    joints: tuple[Joint, ...]
    links: tuple[tuple[str, str], ...]
    root: str
    effectors: tuple[str, ...] | None = None

    index: Mapping[str, int] = field(init=False, repr=False, compare=False)
    parent: tuple[int, ...] = field(init=False, repr=False, compare=False)
    order: tuple[int, ...] = field(init=False, repr=False, compare=False)
    children: tuple[tuple[int, ...], ...] = field(init=False, repr=False, compare=False)
    lengths: tuple[float, ...] = field(init=False, repr=False, compare=False)
    rest_angles: tuple[float, ...] = field(init=False, repr=False, compare=False)
    effector_names: tuple[str, ...] = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        object.__setattr__(self, "joints", tuple(self.joints))
        object.__setattr__(self, "links", tuple(tuple(link) for link in self.links))
        if self.effectors is not None:
            object.__setattr__(self, "effectors", tuple(self.effectors))
        problems = _check_graph(self)
        if problems:
            raise FormatError(problems)
        index = {j.name: i for i, j in enumerate(self.joints)}
        parent, order, children = _tree(index, self.links, index[self.root])
        lengths, rest = _rest_geometry(self.joints, parent, order)
        set_ = object.__setattr__
        set_(self, "index", index)
        set_(self, "parent", parent)
        set_(self, "order", order)
        set_(self, "children", children)
        set_(self, "lengths", lengths)
        set_(self, "rest_angles", rest)
        problems, rest = _check_limits(self)
        if problems:
            raise FormatError(problems)
        set_(self, "rest_angles", rest)
        if self.effectors is None:
            leaves = tuple(
                j.name for i, j in enumerate(self.joints) if not children[i] and parent[i] >= 0
            )
            set_(self, "effector_names", leaves)
        else:
            set_(self, "effector_names", self.effectors)

    # -- derived views ------------------------------------------------------------------------

    @property
    def joint_names(self) -> tuple[str, ...]:
        return tuple(j.name for j in self.joints)

    @property
    def root_index(self) -> int:
        return self.order[0]

    def is_effector(self, name: str) -> bool:
        return name in self.effector_names

    def is_bone(self, parent: str, child: str) -> bool:
        """Whether the link from ``parent`` to ``child`` is a bone of the tree, that way round."""
        i, j = self.index.get(parent), self.index.get(child)
        return i is not None and j is not None and self.parent[j] == i

    @cached_property
    def rest(self) -> Pose:
        """The pose of the drawing itself."""
        root = self.joints[self.root_index]
        return Pose.from_parts(root.x, root.y, self.rest_angles)

    @cached_property
    def limits(self) -> tuple[tuple[float, float] | None, ...]:
        """Per joint angle limits in radians, or None where a joint turns freely."""
        return tuple(
            None
            if j.limits_deg is None
            else (math.radians(j.limits_deg[0]), math.radians(j.limits_deg[1]))
            for j in self.joints
        )

    @cached_property
    def mean_link_length(self) -> float:
        links = [self.lengths[i] for i in range(len(self.joints)) if self.parent[i] >= 0]
        return sum(links) / len(links)

    def path_to_root(self, joint: int) -> list[int]:
        """Joint indices from ``joint`` up to and including the root."""
        path = [joint]
        while self.parent[path[-1]] >= 0:
            path.append(self.parent[path[-1]])
        return path

    def descendants(self, joint: int) -> list[int]:
        """``joint`` and every joint below it, parents first."""
        out, todo = [], [joint]
        while todo:
            j = todo.pop()
            out.append(j)
            todo.extend(reversed(self.children[j]))
        return out

    # -- derived rigs ---------------------------------------------------------------------------

    def with_root(self, root: str) -> Rig:
        """The same drawing with another root (clears limits on the new root)."""
        joints = tuple(Joint(j.name, j.x, j.y, None) if j.name == root else j for j in self.joints)
        effectors = self.effectors
        if effectors is not None and root in effectors:
            effectors = tuple(e for e in effectors if e != root)
        return Rig(self.name, joints, self.links, root, effectors)

    def with_limits(self, limits_deg: Mapping[str, tuple[float, float] | None]) -> Rig:
        """The same rig with some joints' limits replaced (a puppet's calibration, say)."""
        unknown = sorted(set(limits_deg) - set(self.index))
        if unknown:
            raise FormatError(Problem(f"limits.{n}", "not a joint of this rig") for n in unknown)
        joints = tuple(
            Joint(j.name, j.x, j.y, limits_deg[j.name]) if j.name in limits_deg else j
            for j in self.joints
        )
        return Rig(self.name, joints, self.links, self.root, self.effectors)


# -- validation --------------------------------------------------------------------------------


def _check_graph(rig: Rig) -> list[Problem]:
    problems: list[Problem] = []
    if not isinstance(rig.name, str) or not rig.name.strip():
        problems.append(Problem("$.name", "a rig needs a name"))
    first_at: dict[str, int] = {}
    for i, joint in enumerate(rig.joints):
        where = f"$.joints[{i}]"
        if not isinstance(joint.name, str) or not joint.name:
            problems.append(Problem(f"{where}.name", "a joint needs a name"))
            continue
        if joint.name in first_at:
            problems.append(
                Problem(
                    f"{where}.name",
                    f"duplicate joint name {joint.name!r} "
                    f"(first at $.joints[{first_at[joint.name]}])",
                )
            )
        else:
            first_at[joint.name] = i
        if not (math.isfinite(joint.x) and math.isfinite(joint.y)):
            problems.append(Problem(where, f"joint {joint.name!r} has a non-finite position"))
        if joint.limits_deg is not None:
            lo, hi = joint.limits_deg
            if not (math.isfinite(lo) and math.isfinite(hi)) or lo > hi:
                problems.append(
                    Problem(
                        f"{where}.limits", f"limits must be finite with min <= max, got {lo}, {hi}"
                    )
                )
            elif lo < -360 or hi > 360:
                problems.append(
                    Problem(f"{where}.limits", "limits must lie within -360..360 degrees")
                )
    if not rig.links:
        problems.append(Problem("$.links", "a rig needs at least one link"))
    positions = {j.name: (j.x, j.y) for j in rig.joints}
    seen_links: dict[frozenset[str], int] = {}
    forest: dict[str, list[str]] = {name: [] for name in first_at}
    component = {name: name for name in first_at}

    def find(a: str) -> str:
        while component[a] != a:
            component[a] = component[component[a]]
            a = component[a]
        return a

    for i, link in enumerate(rig.links):
        where = f"$.links[{i}]"
        if len(link) != 2:
            problems.append(Problem(where, "a link joins exactly two joints"))
            continue
        a, b = link
        unknown = [n for n in (a, b) if n not in first_at]
        for n in unknown:
            problems.append(Problem(where, f"unknown joint {n!r}"))
        if unknown:
            continue
        if a == b:
            problems.append(Problem(where, f"links {a!r} to itself"))
            continue
        key = frozenset((a, b))
        if key in seen_links:
            problems.append(Problem(where, f"duplicate of $.links[{seen_links[key]}] ({a} - {b})"))
            continue
        seen_links[key] = i
        (ax, ay), (bx, by) = positions[a], positions[b]
        if math.hypot(bx - ax, by - ay) < MIN_LINK_LENGTH:
            problems.append(
                Problem(where, f"zero-length link: {a!r} and {b!r} are at the same point")
            )
        if find(a) == find(b):
            cycle = [*_path(forest, a, b), a]
            problems.append(Problem(where, "closes a cycle: " + " - ".join(cycle)))
            continue
        component[find(a)] = find(b)
        forest[a].append(b)
        forest[b].append(a)
    if not any("unknown joint" in p.message for p in problems) and first_at:
        parts: dict[str, list[str]] = {}
        for name in first_at:
            parts.setdefault(find(name), []).append(name)
        if len(parts) > 1:
            groups = sorted(parts.values(), key=lambda g: first_at[g[0]])
            shown = "; ".join("{" + ", ".join(g) + "}" for g in groups)
            problems.append(
                Problem("$.links", f"the rig falls into {len(groups)} disconnected parts: {shown}")
            )
    if rig.root not in first_at:
        problems.append(Problem("$.root", f"the root {rig.root!r} is not a joint"))
    if rig.effectors is not None:
        for i, name in enumerate(rig.effectors):
            if name not in first_at:
                problems.append(Problem(f"$.effectors[{i}]", f"unknown joint {name!r}"))
            elif name == rig.root:
                problems.append(Problem(f"$.effectors[{i}]", "the root cannot be an end effector"))
        if len(set(rig.effectors)) != len(rig.effectors):
            problems.append(Problem("$.effectors", "lists a joint twice"))
    return problems


def _check_limits(rig: Rig) -> tuple[list[Problem], tuple[float, ...]]:
    """Problems with the limits, and the rest angles turned by whole turns into their limits."""
    problems = []
    rest = list(rig.rest_angles)
    for i, joint in enumerate(rig.joints):
        if joint.limits_deg is None:
            continue
        where = f"$.joints[{i}].limits"
        if rig.parent[i] < 0:
            problems.append(Problem(where, "the root has no parent link to limit against"))
            continue
        lo, hi = (math.radians(v) for v in joint.limits_deg)
        fits = [
            rest[i] + t for t in (0.0, -math.tau, math.tau) if lo - 1e-9 <= rest[i] + t <= hi + 1e-9
        ]
        if fits:
            rest[i] = min(max(fits[0], lo), hi)
        else:
            problems.append(
                Problem(
                    where,
                    f"the drawn angle {math.degrees(rest[i]):.1f} deg lies outside "
                    f"[{joint.limits_deg[0]:g}, {joint.limits_deg[1]:g}]",
                )
            )
    return problems, tuple(rest)


def _path(forest: Mapping[str, list[str]], start: str, goal: str) -> list[str]:
    """Joints from start to goal through the links accepted so far (a tree, so one path)."""
    came: dict[str, str | None] = {start: None}
    todo = deque([start])
    while todo:
        here = todo.popleft()
        if here == goal:
            break
        for nxt in forest[here]:
            if nxt not in came:
                came[nxt] = here
                todo.append(nxt)
    path: list[str] = []
    node: str | None = goal
    while node is not None:
        path.append(node)
        node = came[node]
    return path[::-1]


def _tree(
    index: Mapping[str, int], links: Iterable[tuple[str, str]], root: int
) -> tuple[tuple[int, ...], tuple[int, ...], tuple[tuple[int, ...], ...]]:
    n = len(index)
    adjacent: list[list[int]] = [[] for _ in range(n)]
    for a, b in links:
        adjacent[index[a]].append(index[b])
        adjacent[index[b]].append(index[a])
    parent = [-2] * n
    parent[root] = -1
    order = [root]
    children: list[list[int]] = [[] for _ in range(n)]
    todo = deque([root])
    while todo:
        j = todo.popleft()
        for k in adjacent[j]:
            if parent[k] == -2:
                parent[k] = j
                children[j].append(k)
                order.append(k)
                todo.append(k)
    return tuple(parent), tuple(order), tuple(tuple(c) for c in children)


def _rest_geometry(
    joints: tuple[Joint, ...], parent: tuple[int, ...], order: tuple[int, ...]
) -> tuple[tuple[float, ...], tuple[float, ...]]:
    n = len(joints)
    lengths, angles, direction = [0.0] * n, [0.0] * n, [0.0] * n
    for j in order[1:]:
        p = parent[j]
        dx, dy = joints[j].x - joints[p].x, joints[j].y - joints[p].y
        lengths[j] = math.hypot(dx, dy)
        direction[j] = math.atan2(dy, dx)
        angles[j] = wrap_angle(direction[j] - direction[p])
    return tuple(lengths), tuple(angles)


def wrap_angle(a: float) -> float:
    """The same angle in (-pi, pi]."""
    a = math.remainder(a, math.tau)
    return math.pi if a == -math.pi else a
