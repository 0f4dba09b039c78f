"""A show's keys, takes, masks and skins carried over to an edited rig, by joint name.

The app calls these when the character's drawing changes (a joint added or removed, a link moved,
another root): what still has a joint of its name, and the same parent, keeps its values; the rest
goes back to rest, or is dropped (a direct take of a joint that is gone, a channel no longer in
the rig, a skin on a link that is no bone).
"""

from __future__ import annotations

from dataclasses import replace

from penpuppet.perform.keys import KeySet
from penpuppet.perform.layers import Layer, channels
from penpuppet.perform.takes import ChannelSamples, ChannelTake, DirectTake, Take
from penpuppet.rig.model import Rig
from penpuppet.rig.pose import ANGLES, Pose
from penpuppet.show.model import Skin


def remap_pose(old: Rig, new: Rig, pose: Pose) -> Pose:
    """A pose of ``old`` for ``new``: the root's place kept, angles by joint name, the rest at
    rest."""
    values = new.rest.values.copy()
    values[:ANGLES] = pose.values[:ANGLES]
    for name, i in new.index.items():
        j = old.index.get(name)
        if j is not None and old.parent[j] == -1 and new.parent[i] == -1:
            values[ANGLES + i] = pose.values[ANGLES + j]
        elif j is not None and old.parent[j] >= 0 and new.parent[i] >= 0:
            same_parent = old.joints[old.parent[j]].name == new.joints[new.parent[i]].name
            if same_parent:
                values[ANGLES + i] = pose.values[ANGLES + j]
    return Pose(values)


def remap_key_set(old: Rig, new: Rig, key_set: KeySet) -> KeySet:
    """A key set whose keys' poses are remapped (see ``remap_pose``), on the same blocks."""
    keys = tuple(replace(k, pose=remap_pose(old, new, k.pose)) for k in key_set.keys)
    return replace(key_set, keys=keys)


def remap_layer(old: Rig, new: Rig, layer: Layer) -> Layer:
    """A layer for ``new``: direct takes of joints that are gone dropped, channel takes and the
    mask cut to the channels ``new`` has (a channel take left with none is dropped)."""
    names = set(channels(new))
    takes: list[Take] = []
    for take in layer.takes:
        if isinstance(take, DirectTake) and take.joint not in new.index:
            continue
        if isinstance(take, ChannelTake):
            keep = [i for i, c in enumerate(take.channels) if c in names]
            if not keep:
                continue
            if len(keep) < len(take.channels):
                s = take.samples
                take = ChannelTake(
                    tuple(take.channels[i] for i in keep),
                    take.start,
                    ChannelSamples.of(s.t, s.values[:, keep]),
                )
        takes.append(take)
    mask = None if layer.mask is None else frozenset(c for c in layer.mask if c in names)
    return replace(layer, takes=tuple(takes), mask=mask)


def remap_skin(rig: Rig, skin: Skin) -> Skin | None:
    """A skin on the new rig: as it was on a bone that is still one; turned end for end (so
    that the image stays where it was) on a bone the new root reversed; else gone."""
    a, b = skin.link
    if rig.is_bone(a, b):
        return skin
    if not rig.is_bone(b, a):
        return None
    length = rig.lengths[rig.index[a]]
    ox, oy = skin.offset
    turned = skin.rotation + 180.0 if skin.rotation <= 180.0 else skin.rotation - 180.0
    return replace(skin, link=(b, a), offset=(length - ox, -oy), rotation=turned)
