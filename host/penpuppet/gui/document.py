"""The editor's document as plain data: a :class:`State` is what a saved show holds (the drawing,
the key sets, the layers, the skins, the puppet and pen settings) and what is being edited (the
pose, the pinned effectors). Every edit makes a new state; unchanged parts are the same objects.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field, replace
from functools import cached_property

from penpuppet.fileio.check import Checker
from penpuppet.gui.drawing import Drawing
from penpuppet.pen.source import PenSettings
from penpuppet.perform.cues import Cue
from penpuppet.perform.keys import KeySet
from penpuppet.perform.layers import ROOT_CHANNELS, Layer
from penpuppet.perform.takes import PenTake
from penpuppet.puppet.model import Puppet
from penpuppet.rig.model import Rig
from penpuppet.rig.pose import Pose
from penpuppet.show.cues import CUES_SINCE, cues_to_dict, decode_cues
from penpuppet.show.model import AudioTrack, Show, Skin
from penpuppet.show.remap import rename_in_layer, rename_in_puppet, rename_in_rig, rename_in_skin

PANEL = (5, 5)  # a new key set's blocks: columns, rows
UNTITLED = "untitled"  # a new document's name, until it is saved under one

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
    "audio",
    "cues",
)


def same_document(a: State, b: State | None) -> bool:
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
    name: str = UNTITLED
    puppet: Mapping[str, Puppet] = field(default_factory=dict, compare=False)
    pen: PenSettings | None = field(default=None, compare=False)
    skins: tuple[Skin, ...] = ()
    folder: str | None = field(default=None, compare=False)  # where relative images are
    # the last valid rig: what the keys, layers and skins are expressed in while the drawing
    # is not a rig (a link removed, then put back)
    basis: Rig | None = field(default=None, compare=False)
    puppet_files: Mapping[str, str] = field(default_factory=dict, compare=False)
    audio: tuple[AudioTrack, ...] = ()  # the show's sound (the timeline's audio rows edit it)
    cues: tuple[Cue, ...] = ()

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
            self.audio,
            playable_cues(self.cues, rig, self.layers),
        )


def playable_cues(cues: tuple[Cue, ...], rig: Rig, layers: tuple[Layer, ...]) -> tuple[Cue, ...]:
    """The cues that still play on these layers, as the show file's reader checks them: one
    whose layers were all removed, or whose take is gone, is left out of the show rather than
    saved into a file that would not load again (the state keeps it: undo brings it back)."""
    kept = []
    for cue, raw in zip(cues, cues_to_dict(cues), strict=True):
        check = Checker()
        if decode_cues(check, rig, layers, [raw], CUES_SINCE) and not check.problems:
            kept.append(cue)
    return tuple(kept)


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
        show.audio,
        show.cues,
    )


def empty_state(name: str = UNTITLED) -> State:
    return State(Drawing(name), (KeySet("keys", *PANEL),), (Layer("limbs"),), None, name=name)


def show_of_rig(rig: Rig) -> Show:
    """A character opened on its own: an empty panel and a first layer, as a new one has, so
    that free trials on the panel move it before anything is recorded."""
    empty = empty_state(rig.name)
    return Show(rig.name, rig, empty.key_sets, empty.layers)


def name_problem(state: State, old: str, new: str) -> str | None:
    """Why joint ``old`` cannot be called ``new``; None when it can."""
    names = {j.name for j in state.drawing.joints}
    if old not in names:
        return f"there is no joint {old!r}"
    if not new or new != new.strip():
        return "a joint's name is not empty and has no spaces at its ends"
    if "," in new:
        return "a joint's name has no comma (masks list names with commas)"
    if new in ROOT_CHANNELS:
        return f"{new!r} is the root's channel: pick another name"
    if new != old and new in names:
        return f"there is a joint {new!r} already"
    return None


def renamed(state: State, old: str, new: str) -> State:
    """The document with joint ``old`` called ``new`` everywhere it is named: the drawing (its
    links and root), the layers' masks and takes, the skins, the puppets' channels and the
    pinned effectors. Key poses go by joint position and stay as they are. A puppet read from a
    puppet file is kept in the show from now on (the file names the old joint)."""
    d = state.drawing
    drawing = replace(
        d,
        joints=tuple(replace(j, name=new) if j.name == old else j for j in d.joints),
        links=tuple(tuple(new if n == old else n for n in link) for link in d.links),  # type: ignore[misc]
        root=new if d.root == old else d.root,
    )
    puppets = {b: rename_in_puppet(p, old, new) for b, p in state.puppet.items()}
    files = {
        b: f
        for b, f in state.puppet_files.items()
        if b not in puppets or puppets[b] == state.puppet[b]
    }
    basis = state.basis
    if basis is not None and old in basis.index and new not in basis.index:
        basis = rename_in_rig(basis, old, new)
    return replace(
        state,
        drawing=drawing,
        layers=tuple(rename_in_layer(x, old, new) for x in state.layers),
        skins=tuple(rename_in_skin(k, old, new) for k in state.skins),
        puppet=puppets,
        puppet_files=files,
        pinned=frozenset(new if p == old else p for p in state.pinned),
        basis=basis,
    )


def renamed_key_set(state: State, old: str, new: str) -> State:
    """The document with key set ``old`` called ``new``, and the pen takes that play through
    it saying so."""
    sets = tuple(replace(k, name=new) if k.name == old else k for k in state.key_sets)
    layers = tuple(
        replace(
            x,
            takes=tuple(
                replace(t, key_set=new) if isinstance(t, PenTake) and t.key_set == old else t
                for t in x.takes
            ),
        )
        for x in state.layers
    )
    return replace(state, key_sets=sets, layers=layers)


def takes_through(state: State, key_set: str) -> list[tuple[str, int]]:
    """The takes (as clips: layer, place) that play through ``key_set``."""
    return [
        (x.name, i)
        for x in state.layers
        for i, t in enumerate(x.takes)
        if isinstance(t, PenTake) and t.key_set == key_set
    ]
