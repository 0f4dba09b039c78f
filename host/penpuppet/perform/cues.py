"""Cues: named clips of a show fired live, each blending in from wherever the puppet is.

A cue plays a clip: one take of a layer, a group of layers, or a time range of the show (of its
layers, or of some), composed by the show's own ``Composer``. Its policy says how it enters:

- ``interrupt``: cut in now, in place of what plays (the queue waits behind it);
- ``queue``: after the cue playing now ends (at once over the idle cue; a looping cue yields at
  the end of its current cycle);
- ``layer``: on top of what plays, on its mask only (by default its layers' masks).

A character has at most one idle cue: it loops whenever nothing else plays, and every cue that
ends goes back to it. Whatever changes what plays (a cue entering or ending, a seek, a stop, a
channel released, a loop whose end is not its start) starts a *fade*: the channels it changes
blend from the pose last output to the new clip over the cue's ``Blend`` (linear or ease-in-out),
stretched so that the blend alone never moves a channel faster than its speed limit. Given speed
limits, the output is also held to them step by step (the clip itself may be faster): so no step
at a cue change, or anywhere else, moves a channel further than its limit allows in that time.

Everything here is plain data and pure functions of it: ``CueDeck`` (the cues compiled against a
show's rig, key sets and layers) takes a ``CueState`` and a time on the cue clock and returns the
next state (``go``, ``stop``, ``seek``, ``set_live``, ``release``) or the next state and the pose
(``advance``). Time is the cue clock: a paused clock stands still and so does the puppet.
Values blend as they are (not the short way round an angle), as the puppet's channels follow
them.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field, replace

import numpy as np

from penpuppet.perform.keys import KeySet
from penpuppet.perform.layers import Composer, Layer, channel_index, channels
from penpuppet.rig import Rig

POLICIES = ("interrupt", "queue", "layer")
EASINGS = ("linear", "ease-in-out")
MAX_BLEND = 60.0  # s: the longest blend a cue may ask for
MAX_QUEUE = 64  # cues waiting at once; one more is refused
SEAMLESS = 1e-4  # a looping clip whose end is this near its start loops without a fade
_SLOPE = {"linear": 1.0, "ease-in-out": 1.5}  # the easing's steepest slope (smoothstep: 3/2)


@dataclass(frozen=True)
class Blend:
    seconds: float = 0.5
    easing: str = "ease-in-out"

    def weight(self, u: float) -> float:
        """How far along the blend is at ``u`` (0 to 1 of its time)."""
        u = min(max(u, 0.0), 1.0)
        return u if self.easing == "linear" else u * u * (3.0 - 2.0 * u)


@dataclass(frozen=True)
class Cue:
    name: str
    layers: tuple[str, ...] | None = None  # None: every layer of the show
    take: int | None = None  # with one layer: that take alone
    span: tuple[float, float] | None = None  # the show's time range; None: the clip's own
    policy: str = "interrupt"
    loop: bool = False
    idle: bool = False  # the character's idle cue (it loops)
    mask: frozenset[str] | None = None  # a layer cue's channels; None: its layers' masks
    blend_in: Blend = field(default_factory=Blend)
    blend_out: Blend = field(default_factory=Blend)
    note: int | None = None  # the MIDI note (0 to 127) that fires it

    @property
    def loops(self) -> bool:
        return self.loop or self.idle


def clip_layers(cue: Cue, layers: Sequence[Layer]) -> tuple[Layer, ...]:
    """The layers a cue's clip composes, played as they are (mute and solo are the timeline's);
    a take cue's one take moved to start the clip at 0. Raises KeyError for a name not there."""
    by_name = {layer.name: layer for layer in layers}
    chosen = list(layers) if cue.layers is None else [by_name[name] for name in cue.layers]
    chosen = [replace(layer, mute=False, solo=False) for layer in chosen]
    if cue.take is not None:
        take = chosen[0].takes[cue.take]
        chosen = [replace(chosen[0], takes=(replace(take, start=0.0),))]
    return tuple(chosen)


def clip_span(cue: Cue, layers: Sequence[Layer]) -> tuple[float, float]:
    """The part of the timeline the cue plays: its ``span``, else its take's length (from 0),
    else its layers' takes from the first start to the last end."""
    if cue.span is not None:
        return cue.span
    chosen = clip_layers(cue, layers)
    takes = [t for layer in chosen for t in layer.takes]
    if not takes:
        return (0.0, 0.0)
    return (min(t.start for t in takes), max(t.end for t in takes))


@dataclass(frozen=True)
class Playing:
    cue: str
    started: float  # the cue clock at the clip's start
    until: float | None = None  # where it ends (a looping one: once a cue waits for it)


@dataclass(frozen=True, eq=False)
class Fade:
    """Channels ``index`` blending from ``start`` (the pose output when it began) to what plays."""

    start: np.ndarray
    index: np.ndarray
    at: float
    blend: Blend


@dataclass(frozen=True, eq=False)
class CueState:
    base: Playing | None = None  # the idle cue, or the cue in its place; None: the rest pose
    queue: tuple[str, ...] = ()
    layers: tuple[Playing, ...] = ()  # layer cues on top, in the order fired
    fades: tuple[Fade, ...] = ()
    live: Mapping[int, float] = field(default_factory=dict)  # channels set from outside
    last: np.ndarray | None = None  # the pose last output
    last_at: float | None = None


class _Clip:
    def __init__(self, cue: Cue, rig: Rig, key_sets: Sequence[KeySet], layers: Sequence[Layer]):
        self.cue = cue
        chosen = clip_layers(cue, layers)
        self.composer = Composer(rig, key_sets, chosen)
        self.a, self.b = clip_span(cue, layers)
        self.length = self.b - self.a
        if not self.length > 0:
            raise ValueError(f"cue {cue.name!r} plays nothing (an empty clip)")
        if cue.mask is not None:
            names: frozenset[str] | None = cue.mask
        elif any(layer.mask is None for layer in chosen):
            names = None
        else:
            names = frozenset().union(*(layer.mask or () for layer in chosen))
        every = channels(rig)
        self.index = np.array(
            [channel_index(rig, ch) for ch in every if names is None or ch in names], np.intp
        )
        start, end = self.composer.values_at(self.a), self.composer.values_at(self.b)
        self.seamless = bool(np.allclose(start, end, rtol=0.0, atol=SEAMLESS))

    def local(self, playing: Playing, t: float) -> float:
        u = max(0.0, t - playing.started)
        return math.fmod(u, self.length) if self.cue.loops else min(u, self.length)

    def values(self, playing: Playing, t: float) -> np.ndarray:
        return self.composer.values_at(self.a + self.local(playing, t))

    def cycle(self, playing: Playing, t: float) -> int:
        return int(max(0.0, t - playing.started) // self.length)


class CueDeck:
    """A show's cues compiled for playing: ``speed`` is each channel's limit in pose units a
    second (radians for angles, rig units for the root; ``inf`` or None: none)."""

    def __init__(
        self,
        rig: Rig,
        key_sets: Sequence[KeySet],
        layers: Sequence[Layer],
        cues: Sequence[Cue],
        speed: np.ndarray | None = None,
    ) -> None:
        self.rig = rig
        self.cues = {c.name: c for c in cues}
        self.clips = {c.name: _Clip(c, rig, key_sets, layers) for c in cues}
        idle = [c.name for c in cues if c.idle]
        if len(idle) > 1:
            raise ValueError(f"a character has one idle cue, not {len(idle)}: {', '.join(idle)}")
        self.idle = idle[0] if idle else None
        self.rest = rig.rest.values.copy()
        n = self.rest.size
        self.speed = np.full(n, np.inf) if speed is None else np.asarray(speed, np.float64)
        if self.speed.shape != (n,) or np.any(~(self.speed > 0)):
            raise ValueError(f"speed limits: {n} positive values, one per channel")
        self._limited = np.isfinite(self.speed)
        self.every = np.arange(n, dtype=np.intp)

    # -- events ----------------------------------------------------------------------------------

    def start(self, t: float, after: CueState | None = None) -> CueState:
        """The state at the start: the idle cue playing (or the rest pose); ``after`` another
        deck's state (a show loaded in place of another): from the pose it output, blending,
        its live channels kept."""
        state = CueState(base=self._playing(self.idle, t) if self.idle else None)
        if after is None or after.last is None:
            return state
        state = replace(state, live=after.live, last=after.last, last_at=after.last_at)
        blend = self.cues[self.idle].blend_in if self.idle else Blend()
        return self._fade(state, self.every, t, blend)

    def go(self, state: CueState, name: str, t: float) -> CueState:
        """Fire cue ``name`` at ``t`` by its policy. Raises KeyError for a cue not there and
        ValueError for a queue already full."""
        if name not in self.cues:
            raise KeyError(f"no cue {name!r} (there are {', '.join(self.cues) or 'none'})")
        cue = self.cues[name]
        if cue.policy == "layer":
            layers = tuple(p for p in state.layers if p.cue != name)
            state = replace(state, layers=(*layers, self._playing(name, t)))
            return self._fade(state, self.clips[name].index, t, cue.blend_in)
        base = state.base
        busy = base is not None and base.cue != self.idle
        if cue.policy == "queue" and busy:
            assert base is not None
            if len(state.queue) >= MAX_QUEUE:
                raise ValueError(f"{MAX_QUEUE} cues wait already; {name!r} is not queued")
            return replace(state, base=self._yield(base, t), queue=(*state.queue, name))
        return self._enter(state, name, t, cue.blend_in)

    def stop(self, state: CueState, t: float, name: str | None = None) -> CueState:
        """Stop cue ``name`` (the one playing goes to the next queued, else to idle; a layer
        cue leaves its channels; a queued one leaves the queue), or with None every cue: back
        to idle. Raises KeyError for a cue that is not playing or waiting."""
        if name is None:
            out = self._blend_out(state.base)
            state = replace(state, queue=(), layers=())
            return self._enter(state, self.idle, t, out)
        if name not in self.cues:
            raise KeyError(f"no cue {name!r}")
        if any(p.cue == name for p in state.layers):
            layers = tuple(p for p in state.layers if p.cue != name)
            state = replace(state, layers=layers)
            return self._fade(state, self.clips[name].index, t, self.cues[name].blend_out)
        if name in state.queue:
            return replace(state, queue=tuple(q for q in state.queue if q != name))
        if state.base is not None and state.base.cue == name:
            return self._next(state, t, self._blend_out(state.base))
        raise KeyError(f"cue {name!r} is not playing")

    def seek(self, state: CueState, seconds: float, t: float) -> CueState:
        """Move the cue playing to ``seconds`` into its clip (blending there from the pose)."""
        base = state.base
        if base is None:
            raise ValueError("no cue is playing to seek in")
        clip = self.clips[base.cue]
        at = min(max(seconds, 0.0), clip.length)
        playing = replace(self._playing(base.cue, t - at), until=None)
        if not clip.cue.loops:
            playing = replace(playing, until=playing.started + clip.length)
        elif state.queue:
            playing = self._yield(playing, t)
        state = replace(state, base=playing)
        return self._fade(state, self.every, t, clip.cue.blend_in)

    def set_live(self, state: CueState, channel: str, value: float) -> CueState:
        """Hold ``channel`` (a joint in radians, root_x or root_y in rig units) at ``value`` over
        whatever plays, until released; it moves there within its speed limit."""
        if not math.isfinite(value):
            raise ValueError(f"{channel}: expected a finite value, got {value}")
        i = channel_index(self.rig, channel)
        return replace(state, live={**state.live, i: float(value)})

    def release(self, state: CueState, t: float, channel: str | None = None) -> CueState:
        """Give ``channel`` (None: every live channel) back to what plays, blending."""
        index = sorted(state.live) if channel is None else [channel_index(self.rig, channel)]
        live = {i: v for i, v in state.live.items() if i not in index}
        state = replace(state, live=live)
        return self._fade(state, np.array(index, np.intp), t, Blend())

    # -- output ----------------------------------------------------------------------------------

    def advance(self, state: CueState, t: float) -> tuple[CueState, np.ndarray]:
        """The pose at ``t`` (no earlier than the last), and the state after it."""
        state = self._ends(state, t)
        target = self.target(state, t)
        out = target.copy()
        fades = []
        for fade in state.fades:
            u = (t - fade.at) / fade.blend.seconds if fade.blend.seconds > 0 else 1.0
            if u >= 1.0:
                continue
            w = fade.blend.weight(u)
            ix = fade.index
            out[ix] = fade.start[ix] + w * (out[ix] - fade.start[ix])
            fades.append(fade)
        for channel, v in state.live.items():  # set from outside: at once (within the limits)
            out[channel] = v
        if state.last is not None and state.last_at is not None:
            dt = max(0.0, t - state.last_at)
            room = np.full(self.speed.size, np.inf)  # a hair inside each limit: rounding
            room[self._limited] = self.speed[self._limited] * dt * (1.0 - 1e-9)  # never passes
            out = state.last + np.clip(out - state.last, -room, room)
        return replace(state, fades=tuple(fades), last=out, last_at=t), out.copy()

    def target(self, state: CueState, t: float) -> np.ndarray:
        """What plays at ``t`` before any fade: the cue playing (or the rest pose), the layer
        cues on their masks, the live channels."""
        base = state.base
        out = self.rest.copy() if base is None else self.clips[base.cue].values(base, t)
        for p in state.layers:
            clip = self.clips[p.cue]
            out[clip.index] = clip.values(p, t)[clip.index]
        for i, v in state.live.items():
            out[i] = v
        return out

    def describe(self, state: CueState, t: float) -> dict[str, object]:
        """What plays, as plain data (for a status reply)."""
        base = state.base
        return {
            "cue": None if base is None else base.cue,
            "cue_time": None if base is None else self.clips[base.cue].local(base, t),
            "queue": list(state.queue),
            "layers": [p.cue for p in state.layers],
            "live": sorted(channels(self.rig)[i] for i in state.live),
            "blending": bool(state.fades),
        }

    # -- the parts -------------------------------------------------------------------------------

    def _playing(self, name: str, t: float) -> Playing:
        clip = self.clips[name]
        return Playing(name, t, None if clip.cue.loops else t + clip.length)

    def _yield(self, playing: Playing, t: float) -> Playing:
        """A looping cue, made to end at the end of its cycle at ``t`` (a cue waits for it)."""
        clip = self.clips[playing.cue]
        if not clip.cue.loops or playing.until is not None:
            return playing
        return replace(playing, until=playing.started + (clip.cycle(playing, t) + 1) * clip.length)

    def _blend_out(self, playing: Playing | None) -> Blend:
        return Blend() if playing is None else self.cues[playing.cue].blend_out

    def _enter(self, state: CueState, name: str | None, t: float, blend: Blend) -> CueState:
        """``name`` (None: the rest pose) in place of the cue playing, blending over ``blend``."""
        playing = None if name is None else self._playing(name, t)
        if playing is not None and state.queue:
            playing = self._yield(playing, t)
        return self._fade(replace(state, base=playing), self.every, t, blend)

    def _next(self, state: CueState, t: float, out: Blend) -> CueState:
        """The cue playing ended at ``t``: the first queued enters (by its blend), else idle."""
        if state.queue:
            name, queue = state.queue[0], state.queue[1:]
            return self._enter(replace(state, queue=queue), name, t, self.cues[name].blend_in)
        return self._enter(state, self.idle, t, out)

    def _ends(self, state: CueState, t: float) -> CueState:
        """Every cue that ended by ``t``, each where it ended; a loop that is not seamless
        fades over its wrap."""
        for _ in range(MAX_QUEUE + 2):  # each turn ends one cue: the queue and idle at most
            base = state.base
            if base is None or base.until is None or t < base.until:
                break
            state = self._next(state, base.until, self._blend_out(base))
        base = state.base
        if base is not None and state.last_at is not None:
            clip = self.clips[base.cue]
            if clip.cue.loops and not clip.seamless:
                wrap = clip.cycle(base, t)
                if wrap > clip.cycle(base, state.last_at) and state.last_at >= base.started:
                    at = base.started + wrap * clip.length
                    state = self._fade(state, self.every, at, clip.cue.blend_in)
        layers = []
        for p in state.layers:
            if p.until is not None and t >= p.until:
                cue = self.cues[p.cue]
                state = self._fade(state, self.clips[p.cue].index, p.until, cue.blend_out)
            else:
                layers.append(p)
        return replace(state, layers=tuple(layers))

    def _fade(self, state: CueState, index: np.ndarray, t: float, blend: Blend) -> CueState:
        """Channels ``index`` blend from the pose last output to what plays from ``t`` on, over
        ``blend`` made long enough for their speed limits. Older fades those channels cover
        are done with: the pose they gave is where this one starts."""
        if state.last is None or index.size == 0:
            return state  # nothing output yet: what plays is where the output starts
        target = self.target(state, t)[index]
        need = np.abs(target - state.last[index]) / self.speed[index]
        slowest = float(np.max(need)) * _SLOPE[blend.easing] if need.size else 0.0
        blend = replace(blend, seconds=max(blend.seconds, slowest))
        covered = set(index.tolist())
        kept = tuple(f for f in state.fades if not set(f.index.tolist()) <= covered)
        fade = Fade(state.last.copy(), index, t, blend)
        return replace(state, fades=(*kept, fade))
