"""Where a new take goes: its layer (made, or given a mask), and the key set it plays through.

One rule for the app's recording, ``penpuppet live`` and ``penpuppet capture``, as the paper's
workflow wants (record the limbs on the panel, then drag the root along: the layers and masks
make themselves):

- **The layer.** A take goes to the chosen layer (the app's current layer; ``--layer``) when no
  layer has that name (it is made), when it is empty, or when it holds takes of this kind only:
  the pen on the panel, the same joint dragged, channels captured. A chosen layer that holds
  other takes is left as it is: the take goes to a new layer on top, so that dragging the root
  after a limb performance composes the travel over the swing. With no layer chosen, the take
  goes to the first layer that holds takes of its kind only. A new layer is named for what it
  drives (``swing`` for the panel, ``travel`` for the root, the joint's name, ``captured``; then
  ``swing 2``...) unless it was chosen by name.
- **The mask.** A new layer, and an empty one without a mask, gets the take's natural mask
  (see ``natural_mask``); a layer with takes or a mask keeps its own.
- **The hold.** A new or empty layer that gets a dragged root (a travel layer) and holds nothing
  outside its takes is made to hold the last value, so that the body stays where it was taken
  to (it would slide back otherwise); other layers play nothing outside their takes.
- **The key set.** A pen take plays through the chosen key set; with none chosen, the one the
  layer's last pen take used, else the show's first.

Everything here is a pure function of plain data: the callers apply the :class:`Placement`.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, replace

import numpy as np

from penpuppet.perform.keys import KeySet
from penpuppet.perform.layers import Layer, channels
from penpuppet.perform.takes import DirectTake, PenTake, Take
from penpuppet.rig.model import Rig

PANEL = "panel"  # the kind of a pen take, whatever its key set
CHANNELS = "channels"  # the kind of a channel take, whatever its channels


@dataclass(frozen=True)
class Placement:
    """Where a take goes: ``layer`` as it is to be when the take starts (made, or with the mask
    and hold the rule gives it), whether it is ``new`` (no layer has its name: it goes on top),
    and the ``key_set`` a pen take plays through (None for other takes)."""

    layer: Layer
    new: bool
    key_set: str | None = None

    def layers(self, layers: Sequence[Layer]) -> tuple[Layer, ...]:
        """``layers`` with this placement's layer in them: replacing the one of its name, or
        on top of the others."""
        if self.new:
            return (*layers, self.layer)
        return tuple(self.layer if x.name == self.layer.name else x for x in layers)


def take_kind(take: Take) -> str:
    """What a take drives, as placement compares layers: ``panel``, ``joint NAME`` or
    ``channels``."""
    if isinstance(take, DirectTake):
        return f"joint {take.joint}"
    return PANEL if isinstance(take, PenTake) else CHANNELS


def natural_mask(
    rig: Rig,
    key_set: KeySet | None = None,
    joint: str | None = None,
    captured: Sequence[str] | None = None,
) -> frozenset[str]:
    """The channels a take naturally drives: for the panel, those its key set's keys differ in
    (the limbs that swing; every channel while there are fewer than two keys); for the root
    dragged, the root's place; for another joint dragged, the angles along its chain (what IK
    turns); for channels captured, those channels."""
    if captured is not None:
        return frozenset(captured)
    if joint == rig.root:
        return frozenset(("root_x", "root_y"))
    if joint is not None:
        chain = rig.path_to_root(rig.index[joint])
        return frozenset(rig.joints[j].name for j in chain if rig.parent[j] >= 0)
    keys = key_set.keys if key_set is not None else ()
    poses = np.array([k.pose.values for k in keys])
    if len(poses) < 2:
        return frozenset(channels(rig))
    spread = np.ptp(poses, axis=0) > 1e-9
    names = channels(rig)
    return frozenset(names[i] for i in np.nonzero(spread)[0]) or frozenset(names)


def place(
    rig: Rig,
    key_sets: Sequence[KeySet],
    layers: Sequence[Layer],
    layer: str | None = None,
    *,
    key_set: str | None = None,
    joint: str | None = None,
    captured: Sequence[str] | None = None,
) -> Placement:
    """Where a take goes (see the module's docstring): a pen take (neither ``joint`` nor
    ``captured``) through ``key_set`` (None: the rule chooses), a drag of ``joint``, or the
    channels ``captured``; ``layer`` is the chosen layer (None: the rule chooses).

    Raises KeyError for a key set, joint or channel the show has not (a pen take with no key set
    at all, too)."""
    if joint is not None and captured is not None:
        raise ValueError("a take drives a key set, a joint, or channels")
    if joint is not None and joint not in rig.index:
        raise KeyError(f"no joint {joint!r} in rig {rig.name!r}")
    unknown = sorted(set(captured or ()) - set(channels(rig)))
    if unknown:
        raise KeyError(f"no channel {unknown[0]!r} in rig {rig.name!r}")
    pen = joint is None and captured is None
    kind = PANEL if pen else (f"joint {joint}" if joint is not None else CHANNELS)
    travel = joint is not None and joint == rig.root

    def only_this_kind(x: Layer) -> bool:
        return bool(x.takes) and {take_kind(t) for t in x.takes} == {kind}

    by_name = {x.name: x for x in layers}
    if layer is None:
        chosen = next((x for x in layers if only_this_kind(x)), None)
    else:
        chosen = by_name.get(layer)
    if layer is not None and chosen is None:
        target, new = Layer(layer), True
    elif chosen is not None and (not chosen.takes or only_this_kind(chosen)):
        target, new = chosen, False
    else:  # a chosen layer with other takes, or none of this kind: a new one on top
        base = "travel" if travel else ("swing" if pen else (joint or "captured"))
        name, n = base, 2
        while name in by_name:
            name, n = f"{base} {n}", n + 1
        target, new = Layer(name), True

    ks: KeySet | None = None
    if pen:
        if key_set is None:
            used = [t.key_set for t in target.takes if isinstance(t, PenTake)]
            if not used and not key_sets:
                raise KeyError("no key set to perform through")
            key_set = used[-1] if used else key_sets[0].name
        ks = next((k for k in key_sets if k.name == key_set), None)
        if ks is None:
            raise KeyError(f"no key set {key_set!r}")
    if not target.takes and target.mask is None:
        target = replace(target, mask=natural_mask(rig, ks, joint, captured))
    if not target.takes and travel and target.hold == "none":
        target = replace(target, hold="last")
    return Placement(target, new, key_set if pen else None)
