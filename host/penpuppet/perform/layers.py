"""Layers and their composition at a time t (paper section 1.4; Dontcheva et al.'s layered acting).

A layer holds takes, a mask (the channels it drives: ``root_x``, ``root_y`` and joint names for
joint angles, the root joint's name being the world orientation), a mode and a weight:

- ``override``: the masked channels move toward the layer's value by the weight
  (weight 1 replaces them);
- ``additive``: the layer adds weight x (its value - the rig's rest) to the masked channels.

Layers apply in order over the rig's rest pose. Within a layer the most recently recorded take
that covers t wins, so a new take overlays what is there. Outside its takes a layer contributes
nothing unless its ``hold`` says otherwise: ``first`` holds its first value before its first
take, ``last`` the last value it reached after (and between) its takes, ``both`` does both (how
shows of format version 1 played). Where a take starts or ends with nothing held on that side,
it blends in or out over ``BLEND`` seconds, so the joints never jump. A layer's weight can follow
the pen's pressure (press harder, move more) or its tilt (lean further, move more: 0 upright to 1
at 60 degrees). Angles blend the short way round. Muted layers are
skipped; if any layer is solo, only solo layers play. Evaluation is a pure function of t.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass, replace

import numpy as np

from penpuppet.perform import _compose
from penpuppet.perform.keys import KeySet, Mapper, compile_key_set
from penpuppet.perform.takes import ChannelTake, DirectTake, PenTake, Take, tilt_amount
from penpuppet.rig import Rig
from penpuppet.rig.ik import solve_ik
from penpuppet.rig.pose import ANGLES, Pose

MODES = ("override", "additive")
HOLDS = ("none", "first", "last", "both")
BLEND = 0.2  # seconds a take blends in or out where its layer holds nothing
WEIGHT_SOURCES = (None, "pressure", "tilt")
ROOT_CHANNELS = ("root_x", "root_y")


@dataclass(frozen=True)
class Layer:
    name: str
    takes: tuple[Take, ...] = ()
    mask: frozenset[str] | None = None  # None: every channel
    mode: str = "override"
    weight: float = 1.0
    weight_from: str | None = None
    mute: bool = False
    solo: bool = False
    hold: str = "none"  # what the layer plays outside its takes: see HOLDS
    colour: str | None = None  # how the app shows it ("#rrggbb"); None: by its place

    @property
    def end(self) -> float:
        return max((t.end for t in self.takes), default=0.0)

    def with_take(self, take: Take) -> Layer:
        return replace(self, takes=(*self.takes, take))


def channel_index(rig: Rig, channel: str) -> int:
    """Position of a channel in a pose vector; raises KeyError for an unknown one."""
    if channel == "root_x":
        return 0
    if channel == "root_y":
        return 1
    return ANGLES + rig.index[channel]


def channels(rig: Rig) -> tuple[str, ...]:
    return (*ROOT_CHANNELS, *rig.joint_names)


@dataclass(frozen=True)
class LiveInput:
    """A sample being performed now, standing in for ``layer``'s takes at the playhead."""

    layer: str
    x: float
    y: float
    pressure: float = 1.0
    key_set: str | None = None  # a pen sample; None with ``joint`` for a direct drag
    joint: str | None = None
    tilt_x: float = 0.0
    tilt_y: float = 0.0


# what one layer gives at a time: its channel values, the pressure and tilt behind them, its fade
_Value = tuple[np.ndarray, float, float, float]


class Composer:
    """A show's layers compiled for evaluation: ``pose_at(t)``."""

    def __init__(self, rig: Rig, key_sets: Sequence[KeySet], layers: Sequence[Layer]) -> None:
        self.rig = rig
        self.layers = tuple(layers)
        self._mappers: dict[str, Mapper] = {}
        for ks in key_sets:
            if ks.keys:
                self._mappers[ks.name] = compile_key_set(ks)
        self._rest = rig.rest.values.copy()
        n = self._rest.size
        self._soloing = any(layer.solo for layer in self.layers)
        # the layers that play, in order: each with its linear and angular channels, and
        # whether it adds to what is below (else it overrides it)
        self._playing = []
        is_angle = np.zeros(n, dtype=bool)
        is_angle[ANGLES:] = True
        for layer in self.layers:
            if layer.mute or (self._soloing and not layer.solo):
                continue
            mask = np.zeros(n, dtype=bool)
            if layer.mask is None:
                mask[:] = True
            else:
                for ch in layer.mask:
                    mask[channel_index(rig, ch)] = True
            linear, angular = np.nonzero(mask & ~is_angle)[0], np.nonzero(mask & is_angle)[0]
            self._playing.append((layer, linear, angular, layer.mode == "additive"))
        self._end = max((layer.end for layer in self.layers), default=0.0)

    def mapper(self, key_set: str) -> Mapper:
        return self._mappers[key_set]

    @property
    def duration(self) -> float:
        return max((layer.end for layer in self.layers), default=0.0)

    def pose_at(self, t: float, live: LiveInput | None = None) -> Pose:
        return Pose(self.values_at(t, live))

    def values_at(self, t: float, live: LiveInput | None = None) -> np.ndarray:
        out = self._rest.copy()
        for layer, linear, angular, additive in self._playing:
            if live is not None and live.layer == layer.name:
                got = self._live_value(live, out)
            else:
                got = self._layer_value(layer, t, out)
            if got is None:
                continue
            value, pressure, tilt, fade = got
            if layer.weight_from == "pressure":
                w = layer.weight * pressure
            elif layer.weight_from == "tilt":
                w = layer.weight * tilt
            else:
                w = layer.weight
            w *= fade
            # override: out += w (value - out); additive: out += w (value - rest); angles the
            # short way round (compose.c, numpy's numbers)
            _compose.blend(out, value, self._rest, linear, angular, w, additive)
        return out

    def _layer_value(self, layer: Layer, t: float, below: np.ndarray) -> _Value | None:
        take = active_take(layer.takes, t, layer.hold)
        if take is None:
            return None
        fade = take_fade(layer, take, t, self._end)
        if fade <= 0.0:
            return None
        if isinstance(take, ChannelTake):
            value = below.copy()
            value[[channel_index(self.rig, c) for c in take.channels]] = take.samples.at(
                t - take.start
            )
            return value, 1.0, 0.0, fade
        at = t - take.start
        x, y, pressure, _ = take.samples.at(at)
        tilted = layer.weight_from == "tilt"  # (the tilt is read only where it is used)
        if isinstance(take, PenTake):
            mapper = self._mappers.get(take.key_set)
            if mapper is None:
                return None
            tilted = tilted or mapper.key_set.axes == "xyt"
            tilt = tilt_amount(*take.samples.tilt_at(at)) if tilted else 0.0
            return mapper(x, y, _third(mapper, pressure, tilt)), pressure, tilt, fade
        tilt = tilt_amount(*take.samples.tilt_at(at)) if tilted else 0.0
        return self._direct(take.joint, x, y, below), pressure, tilt, fade

    def _live_value(self, live: LiveInput, below: np.ndarray) -> _Value | None:
        tilt = tilt_amount(live.tilt_x, live.tilt_y)
        if live.joint is not None:
            return self._direct(live.joint, live.x, live.y, below), live.pressure, tilt, 1.0
        mapper = self._mappers.get(live.key_set or "")
        if mapper is None:
            return None
        third = _third(mapper, live.pressure, tilt)
        return mapper(live.x, live.y, third), live.pressure, tilt, 1.0

    def _direct(self, joint: str, x: float, y: float, below: np.ndarray) -> np.ndarray:
        if joint == self.rig.root:
            value = below.copy()
            value[0], value[1] = x, y
            return value
        result = solve_ik(self.rig, Pose(below), {joint: (x, y)})
        return result.pose.values.copy()


def _third(mapper: Mapper, pressure: float, tilt: float) -> float:
    """The value on a key set's third axis: the pressure, or how far the pen leans."""
    return tilt if mapper.key_set.axes == "xyt" else pressure


def active_take(takes: Sequence[Take], t: float, hold: str = "both") -> Take | None:
    """The take a layer plays at t: the newest covering t, else the one it holds from (the
    last to end before t with ``hold`` last or both, the first with first or both), else None."""
    if not takes:
        return None
    for take in reversed(takes):
        if take.start <= t <= take.end:
            return take
    before = [k for k in takes if k.end < t]
    if before:
        if hold not in ("last", "both"):
            return None
        latest_end = max(k.end for k in before)
        return [k for k in before if k.end == latest_end][-1]
    if hold not in ("first", "both"):
        return None
    first_start = min(k.start for k in takes)
    return [k for k in takes if k.start == first_start][-1]


def _covered(takes: Sequence[Take], t: float, hold: str) -> bool:
    """Whether the layer plays something at t."""
    return active_take(takes, t, hold) is not None


def take_fade(layer: Layer, take: Take, t: float, show_end: float) -> float:
    """How much of ``take`` plays at t, 0 to 1: 1 inside it, ramping over BLEND seconds at a
    start or an end where the layer holds nothing on the other side, so that its joints would
    jump while the show plays (not at the show's own start or end)."""
    span = take.end - take.start
    blend = min(BLEND, span / 2)
    if blend <= 0.0 or not (take.start <= t <= take.end):
        return 1.0  # a held value, or a take too short to ramp
    fade, eps = 1.0, 1e-9
    if (
        t - take.start < blend
        and take.start > eps
        and not _covered(layer.takes, take.start - eps, layer.hold)
    ):
        fade = min(fade, (t - take.start) / blend)  # nothing played just before it: in
    if (
        take.end - t < blend
        and take.end < show_end - eps
        and not _covered(layer.takes, take.end + eps, layer.hold)
    ):
        fade = min(fade, (take.end - t) / blend)  # nothing played just after it: out
    return max(0.0, fade)


def takes_changed_by(layers: Sequence[Layer], old: KeySet, new: KeySet) -> list[tuple[str, int]]:
    """The pen takes (each as its layer's name and its place there) that play differently
    when key set ``old`` becomes ``new``: evaluated at every sample, as playback maps them (a
    take whose panel has no keys left plays nothing: changed too)."""

    def mapper(ks: KeySet) -> Mapper | None:
        try:
            return compile_key_set(ks)
        except ValueError:
            return None

    before, after = mapper(old), mapper(new)
    changed = []
    for layer in layers:
        for i, take in enumerate(layer.takes):
            if not isinstance(take, PenTake) or take.key_set != old.name:
                continue
            if before is None or after is None:
                if before is not after:
                    changed.append((layer.name, i))
                continue
            s = take.samples
            for k in range(len(s)):
                tilt = tilt_amount(float(s.tilt_x[k]), float(s.tilt_y[k]))
                x, y, p = float(s.x[k]), float(s.y[k]), float(s.pressure[k])
                a = before(x, y, _third(before, p, tilt))
                b = after(x, y, _third(after, p, tilt))
                if a.shape != b.shape or not np.allclose(a, b, rtol=0.0, atol=1e-9):
                    changed.append((layer.name, i))
                    break
    return changed


def layer_masks(rig: Rig, layers: Sequence[Layer]) -> Mapping[str, frozenset[str]]:
    return {layer.name: layer.mask or frozenset(channels(rig)) for layer in layers}


__all__ = [
    "BLEND",
    "HOLDS",
    "MODES",
    "WEIGHT_SOURCES",
    "ChannelTake",
    "Composer",
    "DirectTake",
    "Layer",
    "LiveInput",
    "PenTake",
    "active_take",
    "channel_index",
    "channels",
    "takes_changed_by",
]
