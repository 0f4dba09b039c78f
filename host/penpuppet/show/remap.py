"""A show's keys, takes, masks and skins carried over to an edited rig, by joint name.

The app calls these when the character's drawing changes (a joint added or removed, a link moved,
another root): what still has a joint of its name, and the same parent, keeps its values; the rest
goes back to rest, or is dropped (a direct take of a joint that is gone, a channel no longer in
the rig, a skin on a link that is no bone). A joint renamed keeps everything, under its new
name (``rename_in_*``).
"""

from __future__ import annotations

from dataclasses import replace

from penpuppet.perform.keys import KeySet
from penpuppet.perform.layers import Layer, channels
from penpuppet.perform.takes import ChannelSamples, ChannelTake, DirectTake, Take
from penpuppet.puppet.model import Puppet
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


# -- a joint renamed: every place a show names it ------------------------------------------------


def rename_in_rig(rig: Rig, old: str, new: str) -> Rig:
    """The same rig with joint ``old`` called ``new`` (its links, root and effectors too)."""

    def n(name: str) -> str:
        return new if name == old else name

    joints = tuple(replace(j, name=new) if j.name == old else j for j in rig.joints)
    links = tuple((n(a), n(b)) for a, b in rig.links)
    effectors = None if rig.effectors is None else tuple(n(e) for e in rig.effectors)
    return Rig(rig.name, joints, links, n(rig.root), effectors)


def rename_in_layer(layer: Layer, old: str, new: str) -> Layer:
    """A layer whose mask, direct takes and channel takes name ``new`` where they named
    ``old`` (a pen take names a key set, whose poses go by joint position: unchanged)."""
    takes: list[Take] = []
    for take in layer.takes:
        if isinstance(take, DirectTake) and take.joint == old:
            take = DirectTake(new, take.start, take.samples)
        elif isinstance(take, ChannelTake) and old in take.channels:
            named = tuple(new if c == old else c for c in take.channels)
            take = ChannelTake(named, take.start, take.samples)
        takes.append(take)
    mask = None if layer.mask is None else frozenset(new if c == old else c for c in layer.mask)
    return replace(layer, takes=tuple(takes), mask=mask)


def rename_in_skin(skin: Skin, old: str, new: str) -> Skin:
    a, b = skin.link
    return replace(skin, link=(new if a == old else a, new if b == old else b))


def rename_in_puppet(puppet: Puppet, old: str, new: str) -> Puppet:
    """A puppet whose channels driven by joint ``old`` are driven by ``new``."""
    channels = tuple(replace(c, drive=new) if c.drive == old else c for c in puppet.channels)
    return replace(puppet, channels=channels)
