"""The editor's document and every edit the app makes, as plain data: no Qt here.

A :class:`Session` holds a :class:`State` (the drawing, the key sets, the layers, the pose being
edited and the pinned effectors) and the undo and redo stacks of earlier states. Every edit makes
a new state; a drag is one edit however many moves it has. The drawing may be invalid while it
is being drawn (a cycle, a loose part, no root yet): ``problems`` says what and where, and the
show exists again once it is valid. Changing the drawing keeps the keys and takes, matched to
the new character by joint name.

Performing and recording live here too, so that the app only translates pointer events: the pen
over the panel gives ``perform(x, y, ...)``, and while recording each sample goes into the take.
A take is also handed, sample by sample, to a :class:`TakeSink` that the app gives the session
(``Session.recorder``): the app's sink is the show journal, so that a crash loses nothing that
was performed. Without one (the tests, a script) the take lives in memory only.

``modified`` says whether the document differs from the one last opened or saved: every edit
makes a new state object, and undoing back to the saved one gives that very object again.
"""

from __future__ import annotations

import math
import os
import re
from collections.abc import Callable, Iterable, Mapping
from dataclasses import dataclass, field, replace
from functools import cached_property
from pathlib import Path
from typing import Any, Protocol

import numpy as np

from penpuppet.fileio import FormatError, Problem
from penpuppet.pen.source import PenSettings
from penpuppet.perform.keys import INTERPOLATORS, KeySet
from penpuppet.perform.layers import (
    HOLDS,
    MODES,
    Composer,
    Layer,
    LiveInput,
    channel_index,
    channels,
)
from penpuppet.perform.placement import place
from penpuppet.perform.takes import DirectTake, PenTake, Samples, Take
from penpuppet.perform.transport import Transport
from penpuppet.puppet.model import Puppet
from penpuppet.rig.kinematics import drag, forward
from penpuppet.rig.model import Joint, Rig
from penpuppet.rig.pose import ANGLES, Pose
from penpuppet.show.model import Show, Skin
from penpuppet.show.remap import remap_key_set, remap_layer, remap_skin

Point = tuple[float, float]
UNDO_DEPTH = 200
PANEL = (5, 5)  # a new key set's blocks: columns, rows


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


# what a saved show holds of a State: a pose being edited, or the pins, are not in the file
DOCUMENT_FIELDS = (
    "drawing",
    "key_sets",
    "layers",
    "name",
    "skins",
    "puppet",
    "pen",
    "puppet_files",
)


def _same_document(a: State, b: State | None) -> bool:
    """Whether two states save as the same show (unchanged parts are the same objects)."""
    if b is None:
        return False
    if a is b:
        return True
    return all(
        getattr(a, f) is getattr(b, f) or getattr(a, f) == getattr(b, f) for f in DOCUMENT_FIELDS
    )


@dataclass(frozen=True)
class State:
    drawing: Drawing
    key_sets: tuple[KeySet, ...]
    layers: tuple[Layer, ...]
    pose: Pose | None
    pinned: frozenset[str] = frozenset()
    name: str = "untitled"
    puppet: Mapping[str, Puppet] = field(default_factory=dict, compare=False)
    pen: PenSettings | None = field(default=None, compare=False)
    skins: tuple[Skin, ...] = ()
    folder: str | None = field(default=None, compare=False)  # where relative images are
    # the last valid rig: what the keys, layers and skins are expressed in while the drawing
    # is not a rig (a link removed, then put back)
    basis: Rig | None = field(default=None, compare=False)
    puppet_files: Mapping[str, str] = field(default_factory=dict, compare=False)

    @cached_property
    def show(self) -> Show | None:
        rig = self.drawing.rig
        if rig is None:
            return None
        return Show(
            self.name,
            rig,
            self.key_sets,
            self.layers,
            self.puppet,
            self.pen,
            self.folder,
            self.skins,
            self.puppet_files,
        )


def state_of(show: Show) -> State:
    return State(
        Drawing.of(show.rig),
        show.key_sets,
        show.layers,
        show.composer.pose_at(0.0),
        frozenset(),
        show.name,
        show.puppet,
        show.pen,
        show.skins,
        show.folder,
        show.rig,
        show.puppet_files,
    )


def empty_state(name: str = "untitled") -> State:
    return State(Drawing(name), (KeySet("keys", *PANEL),), (Layer("limbs"),), None, name=name)


def show_of_rig(rig: Rig) -> Show:
    """A character opened on its own: an empty panel and a first layer, as a new one has, so
    that free trials on the panel move it before anything is recorded."""
    empty = empty_state(rig.name)
    return Show(rig.name, rig, empty.key_sets, empty.layers)


class TakeSink(Protocol):
    """Where a take's samples go as they are performed (the app's: the show journal)."""

    def add(self, t: float, *values: float) -> None:
        """One sample: the time from the take's start, then x, y, pressure, buttons, tilt."""

    def finish(self, show: Show | None) -> None:
        """The recording ended: ``show`` is the document with the take in it (None: no take
        was kept, or the document is not a show)."""


# the app's recorder: given the show as the take starts (its layer made), the layer, and what
# the take drives (``{"kind": "pen", "key_set": ..., "start": ...}`` or ``{"kind": "direct",
# "joint": ..., "start": ...}``, as a journal header has it), a sink, or None to record in memory
Recorder = Callable[[Show, Layer, dict[str, Any]], "TakeSink | None"]


@dataclass
class Recording:
    """A take being recorded: its layer, what it drives, where it starts, its samples so far,
    and the document and undo depth from before it (the whole recording is one edit)."""

    layer: str
    start: float
    key_set: str | None = None
    joint: str | None = None
    state0: State | None = None
    depth: int = 0
    redo: list[State] = field(default_factory=list)
    rows: list[tuple[float, ...]] = field(default_factory=list)
    sink: TakeSink | None = None


class Session:
    """The document, its undo history, the playhead, and the performance in progress."""

    def __init__(self, state: State, clock: Callable[[], float]) -> None:
        self.state = state
        self.undo_stack: list[State] = []
        self.redo_stack: list[State] = []
        self.clock = clock
        self.transport = Transport(self._duration())
        self.key_set_name = state.key_sets[0].name if state.key_sets else "keys"
        self.layer_name = state.layers[0].name if state.layers else "limbs"
        self.recording: Recording | None = None
        self.live: LiveInput | None = None
        self.path: Path | None = None
        self.mode = "pose"  # "draw", "pose" or "perform": what the canvas and the pen do
        self._drag_from: State | None = None
        self.listeners: list[Callable[[], None]] = []
        self.recorder: Recorder | None = None
        self._saved: State | None = state  # the document as last opened or saved

    @property
    def modified(self) -> bool:
        """Whether there is work that is not in the file: an edit since it was opened or
        saved, or a recording going on."""
        return self.recording is not None or not _same_document(self.state, self._saved)

    @classmethod
    def of_show(cls, show: Show, clock: Callable[[], float]) -> Session:
        return cls(state_of(show), clock)

    def open_document(self, state: State, path: Path | None, modified: bool = False) -> None:
        """Another document: its own history, the playhead at its start, nothing performing.
        ``modified``: it is not what ``path`` holds (a document recovered after a crash)."""
        if self.recording is not None:
            self.stop_recording()  # its sink is told, whatever becomes of the take
        self.undo_stack.clear()
        self.redo_stack.clear()
        self.recording = None
        self.live = None
        self._drag_from = None
        self.path = path
        self._saved = None if modified else state
        self._set(state)
        self.seek(0.0)

    # -- history -------------------------------------------------------------------------------

    def commit(self, state: State) -> None:
        if state == self.state:
            return
        self.undo_stack.append(self.state)
        del self.undo_stack[:-UNDO_DEPTH]
        self.redo_stack.clear()
        self._set(state)

    def undo(self) -> bool:
        """Takes the last edit back (not during a drag or a recording: finish it first)."""
        if self._drag_from is not None or self.recording is not None or not self.undo_stack:
            return False
        self.redo_stack.append(self.state)
        self._set(self.undo_stack.pop())
        return True

    def redo(self) -> bool:
        if self._drag_from is not None or self.recording is not None or not self.redo_stack:
            return False
        self.undo_stack.append(self.state)
        self._set(self.redo_stack.pop())
        return True

    def _set(self, state: State) -> None:
        self.state = state
        if state.key_sets and self.key_set_name not in [k.name for k in state.key_sets]:
            self.key_set_name = state.key_sets[0].name
        if state.layers and self.layer_name not in [x.name for x in state.layers]:
            self.layer_name = state.layers[0].name
        if self.recording is not None:  # its open-ended timeline runs on
            for listener in self.listeners:
                listener()
            return
        now = self.clock()
        t = self.transport.position(now)
        playing = self.transport.playing
        self.transport = Transport(self._duration())
        self.transport.seek(t, now)
        if playing:
            self.transport.play(now)
        for listener in self.listeners:
            listener()

    def _duration(self) -> float:
        return max((layer.end for layer in self.state.layers), default=0.0)

    # -- views ---------------------------------------------------------------------------------

    @property
    def rig(self) -> Rig | None:
        return self.state.drawing.rig

    @property
    def show(self) -> Show | None:
        return self.state.show

    @property
    def key_set(self) -> KeySet:
        for ks in self.state.key_sets:
            if ks.name == self.key_set_name:
                return ks
        return KeySet(self.key_set_name, *PANEL)

    @property
    def pose(self) -> Pose | None:
        """The pose on the canvas: the one being edited."""
        rig = self.rig
        if rig is None:
            return None
        pose = self.state.pose
        if pose is None or pose.values.size != ANGLES + len(rig.joints):
            return rig.rest
        return pose

    def positions(self, pose: Pose | None = None) -> dict[str, Point]:
        """Where every joint is drawn: posed when the rig is valid, as drawn otherwise."""
        rig = self.rig
        if rig is None:
            return {j.name: (j.x, j.y) for j in self.state.drawing.joints}
        xy = forward(rig, pose or self.pose)
        return {n: (float(x), float(y)) for n, (x, y) in zip(rig.joint_names, xy, strict=True)}

    def marks(self) -> list[Mark]:
        """The drawing's problems, each on the joints and links it concerns."""
        d = self.state.drawing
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

    def time(self) -> float:
        return self.transport.position(self.clock())

    def shown_pose(self) -> Pose | None:
        """What the canvas and the puppet show: the pose being edited while drawing or posing;
        the composed show at the playhead (with the live pen, if any) while performing,
        playing or recording."""
        show = self.show
        if show is None:
            return None
        if self.mode != "perform" and not self.transport.playing and not self.recording:
            return self.pose
        return show.composer.pose_at(self.time(), self.live)

    # -- drawing -------------------------------------------------------------------------------

    def _with_drawing(self, drawing: Drawing) -> State:
        """A state with a new drawing. Keys, takes, masks and skins are kept by joint name,
        from the last valid rig (so an edit that breaks the drawing and one that mends it lose
        nothing); a drawing that is not a rig yet leaves them as they are. The same tree with
        the joints moved keeps them as they are (only the pose goes back to the drawing)."""
        s = self.state
        old, new = s.drawing.rig or s.basis, drawing.rig
        if new is None:
            return replace(s, drawing=drawing, pose=None, pinned=frozenset(), basis=old)
        pinned = frozenset(p for p in s.pinned if new.is_effector(p))
        moved = drawing.joints != s.drawing.joints
        if old is not None and old.joint_names == new.joint_names and old.parent == new.parent:
            pose = None if moved else s.pose  # a rename keeps the pose being edited
            return replace(s, drawing=drawing, pose=pose, pinned=pinned, basis=new)
        key_sets, layers, skins = s.key_sets, s.layers, s.skins
        if old is not None:
            key_sets = tuple(remap_key_set(old, new, ks) for ks in key_sets)
            layers = tuple(remap_layer(old, new, layer) for layer in layers)
            skins = tuple(k for skin in skins if (k := remap_skin(new, skin)) is not None)
        return replace(
            s,
            drawing=drawing,
            key_sets=key_sets,
            layers=layers,
            pose=None,
            pinned=pinned,
            skins=skins,
            basis=new,
        )

    def add_joint(self, x: float, y: float, link_from: str | None = None) -> str:
        d = self.state.drawing
        taken = {j.name for j in d.joints}
        n = len(d.joints)
        while f"j{n}" in taken:
            n += 1
        name = f"j{n}"
        linked = link_from is not None and link_from in taken
        links = d.links + (((link_from, name),) if linked else ())
        root = d.root if d.root is not None else (name if not d.joints else None)
        self.commit(
            self._with_drawing(
                replace(
                    d, joints=(*d.joints, Joint(name, float(x), float(y))), links=links, root=root
                )
            )
        )
        return name

    def move_joint(self, name: str, x: float, y: float) -> None:
        """Moves a joint of the drawing (its rest place), as one edit per drag."""
        d = self.state.drawing
        joints = tuple(
            replace(j, x=float(x), y=float(y)) if j.name == name else j for j in d.joints
        )
        self._drag_update(self._with_drawing(replace(d, joints=joints)))

    def add_link(self, a: str, b: str) -> bool:
        d = self.state.drawing
        if a == b or frozenset((a, b)) in {frozenset(link) for link in d.links}:
            return False
        self.commit(self._with_drawing(replace(d, links=(*d.links, (a, b)))))
        return True

    def remove_joint(self, name: str) -> None:
        d = self.state.drawing
        joints = tuple(j for j in d.joints if j.name != name)
        links = tuple(link for link in d.links if name not in link)
        root = d.root if d.root != name else (joints[0].name if joints else None)
        self.commit(self._with_drawing(replace(d, joints=joints, links=links, root=root)))

    def remove_link(self, link: tuple[str, str]) -> None:
        d = self.state.drawing
        links = tuple(x for x in d.links if frozenset(x) != frozenset(link))
        self.commit(self._with_drawing(replace(d, links=links)))

    def set_root(self, name: str) -> None:
        d = self.state.drawing
        self.commit(self._with_drawing(replace(d, root=name)))

    # -- posing --------------------------------------------------------------------------------

    @property
    def dragging(self) -> bool:
        return self._drag_from is not None

    def begin_drag(self) -> None:
        self._drag_from = self.state

    def end_drag(self) -> None:
        start, self._drag_from = self._drag_from, None
        if start is not None and start is not self.state and start == self.state:
            self.state = start  # a drag that moved nothing: the very same document
        elif start is not None and start != self.state:
            self.undo_stack.append(start)
            del self.undo_stack[:-UNDO_DEPTH]
            self.redo_stack.clear()
            self._set(self.state)

    def _drag_update(self, state: State) -> None:
        if self._drag_from is None:  # a move outside a drag is an edit of its own
            self.commit(state)
        else:
            self.state = state
            for listener in self.listeners:
                listener()

    def drag_joint(self, name: str, point: Point) -> str | None:
        """The editor's drag: the root translates, an end effector solves IK with the pinned
        effectors held, any other joint turns its link. Returns the kind, or None."""
        rig, pose = self.rig, self.pose
        if rig is None or pose is None or name not in rig.index:
            return None
        pinned = [p for p in self.state.pinned if p != name]
        result = drag(rig, pose, name, point, pinned=pinned)
        self._drag_update(replace(self.state, pose=result.pose))
        return result.kind

    def toggle_pin(self, name: str) -> bool:
        rig = self.rig
        if rig is None or not rig.is_effector(name):
            return False
        pinned = self.state.pinned ^ {name}
        self.commit(replace(self.state, pinned=pinned))
        return name in pinned

    def reset_pose(self) -> None:
        if self.rig is not None:
            self.commit(replace(self.state, pose=self.rig.rest))

    # -- skins ---------------------------------------------------------------------------------

    def bone_of(self, joint: str) -> tuple[str, str] | None:
        """The bone that ends at ``joint`` (its parent's link to it); None for the root."""
        rig = self.rig
        if rig is None or joint not in rig.index or rig.parent[rig.index[joint]] < 0:
            return None
        return (rig.joints[rig.parent[rig.index[joint]]].name, joint)

    def skin_of(self, joint: str) -> Skin | None:
        bone = self.bone_of(joint)
        return next((k for k in self.state.skins if k.link == bone), None)

    def attach_skin(self, joint: str, image: str, size: tuple[int, int]) -> Skin:
        """Puts an image (a .png or .svg, ``size`` its pixels) on the bone ending at
        ``joint``, replacing the one there: centred on the bone, a little longer than it."""
        from penpuppet.show.codec import skin_path_problem

        bone = self.bone_of(joint)
        if bone is None:
            raise ValueError(f"{joint} is the root: pick a joint at the end of a bone")
        why = skin_path_problem(Path(image).name)
        if why is not None:
            raise ValueError(why)
        rig = self.rig
        length = rig.lengths[rig.index[joint]]
        scale = 1.2 * length / max(size[0], 1)
        order = max((k.order for k in self.state.skins), default=-1) + 1
        skin = Skin(bone, image, (length / 2, 0.0), 0.0, scale, order)
        others = tuple(k for k in self.state.skins if k.link != bone)
        self.commit(replace(self.state, skins=(*others, skin)))
        return skin

    def set_skin(self, joint: str, **changes: object) -> None:
        skin = self.skin_of(joint)
        if skin is None:
            raise KeyError(f"no image on the bone to {joint}")
        limits = {"rotation": (-360.0, 360.0), "scale": (1e-6, 1e6)}  # as a show file has them
        for key, (lo, hi) in limits.items():
            if key in changes and not lo <= float(changes[key]) <= hi:  # type: ignore[arg-type]
                raise ValueError(f"a skin's {key} runs from {lo:g} to {hi:g}")
        new = replace(skin, **changes)  # type: ignore[arg-type]
        skins = tuple(new if k is skin else k for k in self.state.skins)
        self.commit(replace(self.state, skins=skins))

    def remove_skin(self, joint: str) -> None:
        skin = self.skin_of(joint)
        skins = tuple(k for k in self.state.skins if k is not skin)
        self.commit(replace(self.state, skins=skins))

    def image_path(self, skin: Skin) -> Path | None:
        """Where a skin's image is (see ``show.files.skin_file``); None if it is not there."""
        from penpuppet.show.files import skin_file

        return skin_file(self.state.folder, skin.image)

    def save(self, path: str | os.PathLike[str]) -> Show:
        """Saves the show at ``path``, its skin images bundled beside it (copied into
        ``<name>-images/`` when they are elsewhere); raises ValueError while the character is
        unfinished."""
        from penpuppet.show.files import bundle_skins, save_show

        show = self.show
        if show is None:
            problems = "; ".join(m.message for m in self.marks())
            raise ValueError(f"the character is not finished: {problems}")
        bundled = bundle_skins(show, path)
        save_show(bundled, path)
        if (bundled.skins, bundled.folder) != (self.state.skins, self.state.folder):
            self.state = replace(self.state, skins=bundled.skins, folder=bundled.folder)
        self.path = Path(path)
        self._saved = self.state
        return bundled

    # -- keys ----------------------------------------------------------------------------------

    def _with_key_set(self, ks: KeySet) -> State:
        sets = self.state.key_sets
        if ks.name in [k.name for k in sets]:
            sets = tuple(ks if k.name == ks.name else k for k in sets)
        else:
            sets = (*sets, ks)
        return replace(self.state, key_sets=sets)

    def bind(self, block: tuple[int, int]) -> bool:
        """Binds the pose being edited to a block of the current key set (replacing its key)."""
        pose = self.pose
        if pose is None:
            return False
        self.commit(self._with_key_set(self.key_set.bind(block, pose)))
        return True

    def clear(self, block: tuple[int, int]) -> None:
        self.commit(self._with_key_set(self.key_set.clear(block)))

    def key_pose(self, block: tuple[int, int]) -> Pose | None:
        key = self.key_set.key_at(block)
        return key.pose if key is not None else None

    def pick_key(self, block: tuple[int, int]) -> bool:
        """Makes a bound key's pose the one being edited (to adjust it, then bind again)."""
        pose = self.key_pose(block)
        if pose is None:
            return False
        self.commit(replace(self.state, pose=pose))
        return True

    def set_interpolator(self, name: str) -> None:
        if name not in INTERPOLATORS:
            raise ValueError(f"unknown interpolator {name!r}: one of {', '.join(INTERPOLATORS)}")
        self.commit(self._with_key_set(replace(self.key_set, interpolator=name)))

    def set_panel_size(self, cols: int, rows: int) -> None:
        ks = self.key_set
        keys = tuple(k for k in ks.keys if k.block[0] < cols and k.block[1] < rows)
        self.commit(self._with_key_set(replace(ks, cols=cols, rows=rows, keys=keys)))

    # -- layers --------------------------------------------------------------------------------

    def layer(self, name: str | None = None) -> Layer:
        name = name or self.layer_name
        for layer in self.state.layers:
            if layer.name == name:
                return layer
        raise KeyError(name)

    def add_layer(self, name: str | None = None, mask: Iterable[str] | None = None) -> str:
        taken = {x.name for x in self.state.layers}
        if name is None:
            n = len(taken) + 1
            while f"layer {n}" in taken:
                n += 1
            name = f"layer {n}"
        if name in taken:
            raise ValueError(f"there is a layer {name!r} already")
        layer = Layer(name, mask=frozenset(mask) if mask is not None else None)
        self.commit(replace(self.state, layers=(*self.state.layers, layer)))
        self.layer_name = name
        return name

    def set_layer(self, name: str, **changes: object) -> None:
        if "hold" in changes and changes["hold"] not in HOLDS:
            raise ValueError(f"unknown hold {changes['hold']!r}: one of {', '.join(HOLDS)}")
        if "mode" in changes and changes["mode"] not in MODES:
            raise ValueError(f"unknown mode {changes['mode']!r}: one of {', '.join(MODES)}")
        if "weight" in changes:
            w = float(changes["weight"])  # type: ignore[arg-type]
            if not (math.isfinite(w) and 0 <= w <= 1):
                raise ValueError("a layer's weight runs from 0 to 1")
        if "mask" in changes and changes["mask"] is not None:
            rig = self.rig or self.state.basis
            mask = frozenset(changes["mask"])  # type: ignore[arg-type]
            if rig is not None:
                unknown = mask - set(channels(rig))
                if unknown:
                    raise ValueError(f"unknown channels {sorted(unknown)}")
            changes["mask"] = mask
        layers = tuple(
            replace(x, **changes) if x.name == name else x  # type: ignore[arg-type]
            for x in self.state.layers
        )
        self.commit(replace(self.state, layers=layers))

    def remove_layer(self, name: str) -> None:
        layers = tuple(x for x in self.state.layers if x.name != name)
        self.commit(replace(self.state, layers=layers))

    def curves(self, layer: str, samples: int = 200) -> dict[str, np.ndarray]:
        """The joint-angle curves the layer gives over the timeline (degrees), per channel it
        drives; the times are under ``"t"``."""
        show = self.show
        if show is None or not show.duration:
            return {}
        solo = Composer(
            show.rig, show.key_sets, [replace(self.layer(layer), mute=False, solo=False)]
        )
        t = np.linspace(0.0, show.duration, samples)
        values = np.array([solo.values_at(float(x)) for x in t])
        mask = self.layer(layer).mask or frozenset(channels(show.rig))
        out: dict[str, np.ndarray] = {"t": t}
        for ch in channels(show.rig):
            if ch in mask:
                i = channel_index(show.rig, ch)
                out[ch] = values[:, i] if i < ANGLES else np.degrees(np.unwrap(values[:, i]))
        return out

    # -- the timeline --------------------------------------------------------------------------

    def play(self) -> None:
        self.transport.play(self.clock())

    def pause(self) -> None:
        self.transport.pause(self.clock())

    def seek(self, t: float) -> None:
        self.transport.seek(t, self.clock())

    # -- performing and recording --------------------------------------------------------------

    def perform(
        self,
        x: float,
        y: float,
        pressure: float = 1.0,
        buttons: int = 1,
        tilt: tuple[float, float] = (0.0, 0.0),
        joint: str | None = None,
        at: float | None = None,
    ) -> None:
        """The pen now: over the panel (x, y in 0..1) for the current key set, or dragging
        ``joint`` on the canvas (x, y in rig units). Recorded while recording, at the
        timeline's time of the clock instant ``at`` (a sample's own stamp; default now)."""
        key_set = None if joint is not None else self.key_set_name
        rec = self.recording
        if rec is not None and rec.key_set is None and rec.joint is None and not rec.rows:
            rec.key_set, rec.joint = key_set, joint  # armed: the first input says what it is
            rec.layer = self._place(key_set, joint)
        layer = rec.layer if rec is not None else self.layer_name
        self.live = LiveInput(layer, x, y, pressure, key_set, joint, tilt[0], tilt[1])
        if rec is not None and (rec.joint == joint) and (rec.key_set == key_set):
            now = self.clock() if at is None else at
            t = self.transport.position(now) - rec.start
            if not rec.rows or t > rec.rows[-1][0]:
                row = (t, x, y, pressure, buttons, tilt[0], tilt[1])
                if not rec.rows and self.recorder is not None and self.show is not None:
                    spec: dict[str, Any] = (
                        {"kind": "pen", "key_set": key_set, "start": rec.start}
                        if key_set is not None
                        else {"kind": "direct", "joint": joint, "start": rec.start}
                    )
                    rec.sink = self.recorder(self.show, self.layer(rec.layer), spec)
                rec.rows.append(row)
                if rec.sink is not None:
                    rec.sink.add(*row)

    def _place(self, key_set: str | None, joint: str | None) -> str:
        """Makes the layer a take goes to, or gives it its mask and hold, by the one rule of
        ``perform.placement``; it becomes the current layer."""
        rig = self.rig
        assert rig is not None
        key_sets = self.state.key_sets
        if key_set is not None and key_set not in [k.name for k in key_sets]:
            key_sets = (*key_sets, self.key_set)  # a blank panel (it drives every channel)
        layers = self.state.layers
        p = place(rig, key_sets, layers, self.layer_name, key_set=key_set, joint=joint)
        self.commit(replace(self.state, layers=p.layers(layers)))
        self.layer_name = p.layer.name
        return p.layer.name

    def lift(self) -> None:
        """The pen left the panel (or the drag ended): the layer plays its takes again."""
        self.live = None

    def start_recording(self, source: str | None = None) -> None:
        """Records into the current layer from the playhead: the pen over the panel
        (``"panel"``), a drag of the joint ``source`` on the canvas, or (None) whichever the
        first input is. Earlier layers play meanwhile; the timeline runs on past the end, so a
        take can append."""
        if self.show is None:
            raise ValueError(
                "the character is not finished: " + "; ".join(m.message for m in self.marks())
            )
        if source == "panel" and not self.key_set.keys:
            raise ValueError("bind a pose to a block of the panel first")
        if source not in (None, "panel") and source not in self.show.rig.index:
            raise ValueError(f"no joint {source!r} to record")
        state0, depth, redo = self.state, len(self.undo_stack), list(self.redo_stack)
        key_set = self.key_set_name if source == "panel" else None
        joint = source if source not in (None, "panel") else None
        # armed (no source): the first input places the take
        layer = self._place(key_set, joint) if source is not None else self.layer_name
        now = self.clock()
        start = self.transport.position(now)
        self.transport = Transport(math.inf)
        self.transport.seek(start, now)
        self.transport.play(now)
        self.recording = Recording(layer, start, key_set, joint, state0, depth, redo)

    def stop_recording(self) -> Take | None:
        """Ends the take. It joins its layer, with the layer or mask made for it, as one edit
        (one undo takes it all back); a recording with nothing in it leaves no trace."""
        rec, self.recording = self.recording, None
        self.live = None
        now = self.clock()
        end = self.transport.position(now)
        self.transport.pause(now)
        if rec is None:
            return None
        made = rec.layer in [x.name for x in self.state.layers]
        del self.undo_stack[rec.depth :]  # the layer and mask edits fold into the take's
        if not made or len(rec.rows) < 2 or (rec.key_set is None and rec.joint is None):
            self.redo_stack[:] = rec.redo
            self._set(rec.state0)
            self.transport.seek(end, now)
            if rec.sink is not None:
                rec.sink.finish(None)
            return None
        samples = Samples.from_rows(rec.rows)
        take: Take = (
            PenTake(rec.key_set, rec.start, samples)
            if rec.key_set is not None
            else DirectTake(rec.joint or "", rec.start, samples)
        )
        layers = tuple(x.with_take(take) if x.name == rec.layer else x for x in self.state.layers)
        self.undo_stack.append(rec.state0)
        self.redo_stack.clear()
        self._set(replace(self.state, layers=layers))
        self.transport.seek(end, now)
        if rec.sink is not None:
            rec.sink.finish(self.show)  # the take is in the document: its journal may go
        return take
