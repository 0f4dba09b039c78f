"""The editor's document and every edit the app makes, as plain data: no Qt here.

A :class:`Session` holds a :class:`~penpuppet.gui.document.State` (the drawing, the key sets,
the layers, the pose being edited and the pinned effectors) and the undo and redo stacks of
earlier states (``history``). Every edit makes a new state; a drag is one edit however many moves
it has. The drawing may be invalid while it is being drawn (see ``drawing``), and the show exists
again once it is valid. Changing the drawing keeps the keys and takes, matched to the new
character by joint name (``show.remap``). Performing and recording are in ``performer``,
the takes and layers arranged on the timeline in ``arrange``.
"""

from __future__ import annotations

import math
import os
from collections.abc import Callable, Iterable
from dataclasses import replace
from pathlib import Path

import numpy as np

from penpuppet.fileio import name_problem as name_problem_of
from penpuppet.gui.arrange import Arranger
from penpuppet.gui.document import (
    UNTITLED,
    State,
    name_problem,
    renamed,
    renamed_key_set,
    state_of,
    takes_through,
)
from penpuppet.gui.drawing import Drawing, new_joint_name
from penpuppet.gui.history import Point
from penpuppet.perform.keys import INTERPOLATORS, KeySet
from penpuppet.perform.layers import (
    HOLDS,
    MODES,
    WEIGHT_SOURCES,
    Composer,
    Layer,
    channel_index,
    channels,
    takes_changed_by,
)
from penpuppet.rig.kinematics import drag
from penpuppet.rig.model import Joint
from penpuppet.rig.pose import ANGLES, Pose
from penpuppet.show.attached import save_show_as
from penpuppet.show.codec import COLOUR, skin_path_problem
from penpuppet.show.files import skin_file
from penpuppet.show.model import AudioTrack, Show, Skin
from penpuppet.show.remap import remap_key_set, remap_layer, remap_skin


class Session(Arranger):
    """The document, its undo history, the playhead, the performance in progress, and every
    edit."""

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
        self.layer_key_sets.clear()
        self.path = path
        self._saved = None if modified else state
        self._set(state)
        self.seek(0.0)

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
        """Places a joint (linked from ``link_from``, if given), named for where it is
        (``drawing.new_joint_name``: root, up_1, down_left_2...); returns its name."""
        d = self.state.drawing
        taken = {j.name for j in d.joints}
        name = new_joint_name(d, x, y, link_from if link_from in taken else None)
        linked = link_from is not None and link_from in taken
        links = (*d.links, (link_from, name)) if link_from is not None and linked else d.links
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

    def rename_joint(self, old: str, new: str) -> None:
        """Calls joint ``old`` ``new`` everywhere the document names it (see
        ``document.renamed``), as one edit; raises ValueError with the reason for a bad name."""
        why = name_problem(self.state, old, new)
        if why is not None:
            raise ValueError(why)
        if new != old:
            self.commit(renamed(self.state, old, new))

    def set_root(self, name: str) -> None:
        d = self.state.drawing
        self.commit(self._with_drawing(replace(d, root=name)))

    # -- posing --------------------------------------------------------------------------------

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
        ``joint``, replacing the one there: centred on the bone, its long side along it and a
        little longer than the bone (an upright image is turned so that its top is at the
        parent joint: a leg drawn standing hangs from the hip)."""
        bone = self.bone_of(joint)
        if bone is None:
            raise ValueError(f"{joint} is the root: pick a joint at the end of a bone")
        why = skin_path_problem(Path(image).name)
        if why is not None:
            raise ValueError(why)
        rig = self.rig
        assert rig is not None  # the joint has a bone
        length = rig.lengths[rig.index[joint]]
        upright = size[1] > size[0]
        scale = 1.2 * length / max(size[0], size[1], 1)
        order = max((k.order for k in self.state.skins), default=-1) + 1
        skin = Skin(bone, image, (length / 2, 0.0), 90.0 if upright else 0.0, scale, order)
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
        self._drag_update(replace(self.state, skins=skins))  # a handle's drag: one edit

    def remove_skin(self, joint: str) -> None:
        skin = self.skin_of(joint)
        skins = tuple(k for k in self.state.skins if k is not skin)
        self.commit(replace(self.state, skins=skins))

    def image_path(self, skin: Skin) -> Path | None:
        """Where a skin's image is (see ``show.files.skin_file``); None if it is not there."""
        return skin_file(self.state.folder, skin.image)

    def audio_path(self, track: AudioTrack) -> Path | None:
        """Where an audio track's file is (a skin's rule, see ``show.files.skin_file``); None
        if it is not there."""
        return skin_file(self.state.folder, track.file)

    def save(self, path: str | os.PathLike[str]) -> Show:
        """Saves the show at ``path``, the files it names carried beside it (skin images copied
        into ``<name>-images/``, audio into ``<name>-audio/``, when they are elsewhere); raises
        ValueError while the character is unfinished."""
        show = self.show
        if show is None:
            problems = "; ".join(m.message for m in self.marks())
            raise ValueError(f"the character is not finished: {problems}")
        if self.state.name == UNTITLED:  # saved under a name: the show and character take it
            d = self.state.drawing
            name = Path(path).stem
            drawing = replace(d, name=name) if d.name == UNTITLED else d
            self.state = replace(self.state, name=name, drawing=drawing)
            self.state = replace(self.state, basis=self.state.drawing.rig or self.state.basis)
            show = self.show
            assert show is not None  # (the same character, renamed)
        bundled = save_show_as(show, path)
        if (bundled.skins, bundled.audio, bundled.folder) != (
            self.state.skins,
            self.state.audio,
            self.state.folder,
        ):
            self.state = replace(
                self.state, skins=bundled.skins, audio=bundled.audio, folder=bundled.folder
            )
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

    def choose_key_set(self, name: str) -> None:
        """Performs the current layer with key set ``name``: the panel shows it, and binds
        and records through it."""
        if name not in [k.name for k in self.state.key_sets]:
            raise ValueError(f"no key set {name!r}")
        self.layer_key_sets[self.layer_name] = name
        self.key_set_name = name
        for listener in self.listeners:
            listener()

    def add_key_set(self) -> str:
        """A new, empty key set (a panel of the current one's size), chosen for the current
        layer."""
        taken = {k.name for k in self.state.key_sets}
        n = len(taken) + 1
        while f"keys {n}" in taken:
            n += 1
        ks = self.key_set
        self.commit(self._with_key_set(KeySet(f"keys {n}", ks.cols, ks.rows)))
        self.choose_key_set(f"keys {n}")
        return f"keys {n}"

    def rename_key_set(self, old: str, new: str) -> None:
        """Calls key set ``old`` ``new`` (the pen takes that play through it too), as one
        edit; raises ValueError with the reason for a bad name."""
        names = [k.name for k in self.state.key_sets]
        new = new.strip()
        if old not in names:
            raise ValueError(f"there is no key set {old!r}")
        why = name_problem_of(new)
        if why is not None:
            raise ValueError(f"a key set's name: {why}")
        if new != old and new in names:
            raise ValueError(f"there is a key set {new!r} already")
        if new == old:
            return
        for layer, chosen in list(self.layer_key_sets.items()):
            if chosen == old:
                self.layer_key_sets[layer] = new
        if self.key_set_name == old:
            self.key_set_name = new
        self.commit(renamed_key_set(self.state, old, new))

    def remove_key_set(self, name: str) -> None:
        """Removes a key set no take plays through (undo brings it back); raises ValueError
        saying why it cannot go: the last one (the panel shows one), or takes play it."""
        sets = self.state.key_sets
        if name not in [k.name for k in sets]:
            raise ValueError(f"there is no key set {name!r}")
        used = takes_through(self.state, name)
        if used:
            layers = ", ".join(dict.fromkeys(repr(layer) for layer, _ in used))
            raise ValueError(
                f"{len(used)} take{'s' if len(used) > 1 else ''} in layer {layers} "
                f"play{'' if len(used) > 1 else 's'} through {name!r}: remove them first"
            )
        if len(sets) == 1:
            raise ValueError(f"{name!r} is the only key set: the panel needs one")
        for layer, chosen in list(self.layer_key_sets.items()):
            if chosen == name:
                del self.layer_key_sets[layer]
        self.commit(replace(self.state, key_sets=tuple(k for k in sets if k.name != name)))

    def takes_changed_by(self, ks: KeySet) -> list[tuple[str, int]]:
        """The takes (as clips: layer, place) that would play differently if the current key
        set became ``ks``: an edit of the keys changes recorded takes, so the app says which,
        before and after."""
        return takes_changed_by(self.state.layers, self.key_set, ks)

    def set_interpolator(self, name: str) -> None:
        if name not in INTERPOLATORS:
            raise ValueError(f"unknown interpolator {name!r}: one of {', '.join(INTERPOLATORS)}")
        self.commit(self._with_key_set(replace(self.key_set, interpolator=name)))

    def resized(self, cols: int, rows: int) -> KeySet:
        """The current key set on a panel of another size: the keys outside it are dropped."""
        ks = self.key_set
        keys = tuple(k for k in ks.keys if k.block[0] < cols and k.block[1] < rows)
        return replace(ks, cols=cols, rows=rows, keys=keys)

    def set_panel_size(self, cols: int, rows: int) -> None:
        self.commit(self._with_key_set(self.resized(cols, rows)))

    # -- layers --------------------------------------------------------------------------------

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
        if "weight_from" in changes and changes["weight_from"] not in WEIGHT_SOURCES:
            raise ValueError(
                f"a layer's weight comes from pressure or tilt, not {changes['weight_from']!r}"
            )
        if "mode" in changes and changes["mode"] not in MODES:
            raise ValueError(f"unknown mode {changes['mode']!r}: one of {', '.join(MODES)}")
        if "weight" in changes:
            w = float(changes["weight"])  # type: ignore[arg-type]
            if not (math.isfinite(w) and 0 <= w <= 1):
                raise ValueError("a layer's weight runs from 0 to 1")
        if "colour" in changes and changes["colour"] is not None:
            colour = changes["colour"]
            if not (isinstance(colour, str) and COLOUR.fullmatch(colour)):
                raise ValueError(f"a layer's colour is written '#rrggbb', got {colour!r}")
            changes["colour"] = colour.lower()
        if "mask" in changes and changes["mask"] is not None:
            rig = self.rig or self.state.basis
            mask = frozenset(changes["mask"])  # type: ignore[call-overload]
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
