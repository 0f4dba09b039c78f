"""The show: everything a performance needs, as plain immutable data."""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field, replace
from functools import cached_property

import numpy as np

from penpuppet.pen.source import PenSettings
from penpuppet.perform.cues import Cue, CueDeck
from penpuppet.perform.keys import KeySet
from penpuppet.perform.layers import Composer, Layer
from penpuppet.perform.takes import Take
from penpuppet.puppet.model import Puppet
from penpuppet.rig import Rig


@dataclass(frozen=True)
class Skin:
    """An image on a bone: the link ``(parent, child)``, drawn in the bone's frame (origin at
    the parent joint, x along the bone, rig units): its centre at ``offset``, turned by
    ``rotation`` degrees, ``scale`` rig units per image pixel; lower ``order`` drawn first.
    ``image`` is a path relative to the show's folder."""

    link: tuple[str, str]
    image: str
    offset: tuple[float, float] = (0.0, 0.0)
    rotation: float = 0.0
    scale: float = 1.0
    order: int = 0


@dataclass(frozen=True)
class AudioTrack:
    """A sound file on the show's timeline: its start at ``offset`` seconds (negative: the
    show starts that far into it), ``gain_db`` louder (negative: quieter), left out when
    ``mute``. ``file`` is a path relative to the show's folder, as a skin's image is."""

    file: str
    offset: float = 0.0
    gain_db: float = 0.0
    mute: bool = False


@dataclass(frozen=True)
class Show:
    name: str
    rig: Rig
    key_sets: tuple[KeySet, ...] = ()
    layers: tuple[Layer, ...] = ()
    puppet: Mapping[str, Puppet] = field(default_factory=dict)  # each back-end's puppet
    pen: PenSettings | None = None  # how a tablet drives the panel (None: the defaults)
    # where the show was loaded from, for puppet files it names by relative path
    folder: str | None = field(default=None, compare=False, repr=False)
    skins: tuple[Skin, ...] = ()  # images on the bones (the paper's users asked for them)
    # the back-ends whose puppet is a puppet file's: its path (relative to ``folder``), which
    # the show file names, and saving names again
    puppet_files: Mapping[str, str] = field(default_factory=dict)
    audio: tuple[AudioTrack, ...] = ()  # the sound the show plays, and its clock follows
    cues: tuple[Cue, ...] = ()  # clips fired live, each blending in (``perform/cues.py``)

    @cached_property
    def composer(self) -> Composer:
        return Composer(self.rig, self.key_sets, self.layers)

    def cue_deck(self, speed: np.ndarray | None = None) -> CueDeck:
        """The show's cues compiled for playing, each channel held to ``speed`` (see CueDeck)."""
        return CueDeck(self.rig, self.key_sets, self.layers, self.cues, speed)

    @property
    def duration(self) -> float:
        return max((layer.end for layer in self.layers), default=0.0)

    def key_set(self, name: str) -> KeySet:
        for ks in self.key_sets:
            if ks.name == name:
                return ks
        raise KeyError(f"no key set {name!r} in show {self.name!r}")

    def layer(self, name: str) -> Layer:
        for layer in self.layers:
            if layer.name == name:
                return layer
        raise KeyError(f"no layer {name!r} in show {self.name!r}")

    def with_layer(self, layer: Layer) -> Show:
        """This show with ``layer`` replacing the one of its name, or added after the others."""
        names = [x.name for x in self.layers]
        if layer.name in names:
            layers = tuple(layer if x.name == layer.name else x for x in self.layers)
        else:
            layers = (*self.layers, layer)
        return replace(self, layers=layers)

    def with_take(self, layer_name: str, take: Take) -> Show:
        return self.with_layer(self.layer(layer_name).with_take(take))

    def with_key_set(self, key_set: KeySet) -> Show:
        names = [k.name for k in self.key_sets]
        if key_set.name in names:
            sets = tuple(key_set if k.name == key_set.name else k for k in self.key_sets)
        else:
            sets = (*self.key_sets, key_set)
        return replace(self, key_sets=sets)


@dataclass(frozen=True)
class Placement:
    """Where a character stands on the show's stage: its rig's coordinates scaled by
    ``scale`` about the rig's origin, then moved by ``offset`` (stage units)."""

    offset: tuple[float, float] = (0.0, 0.0)
    scale: float = 1.0

    def stage_point(self, x: float, y: float) -> tuple[float, float]:
        return self.offset[0] + self.scale * x, self.offset[1] + self.scale * y


@dataclass(frozen=True)
class Character:
    """One character of a show: its part as a one-character ``Show`` (named for the
    character, without audio: the stage's sound is the ensemble's) and where it stands."""

    show: Show
    place: Placement = Placement()

    @property
    def name(self) -> str:
        return self.show.name


@dataclass(frozen=True)
class Ensemble:
    """A whole show: its characters, each with its own rig, takes, puppets and cues, on one
    timeline with one sound (``audio``, ``folder`` as in a Show). A show of one character
    named as the show and standing at the origin is just that Show (``solo``), as every
    one-character command reads it."""

    name: str
    characters: tuple[Character, ...]
    audio: tuple[AudioTrack, ...] = ()
    folder: str | None = field(default=None, compare=False, repr=False)

    @staticmethod
    def of(show: Show) -> Ensemble:
        """A one-character show as an ensemble of it."""
        own = replace(show, audio=())
        return Ensemble(show.name, (Character(own),), show.audio, show.folder)

    def solo(self) -> Show | None:
        """The one Show this is (its sound with it), or None when it has several characters,
        or its one is named otherwise or placed (a Show cannot keep that)."""
        if len(self.characters) != 1:
            return None
        (only,) = self.characters
        if only.name != self.name or only.place != Placement():
            return None
        return replace(only.show, audio=self.audio, folder=self.folder)

    @property
    def names(self) -> tuple[str, ...]:
        return tuple(c.name for c in self.characters)

    def character(self, name: str) -> Character:
        for c in self.characters:
            if c.name == name:
                return c
        raise KeyError(f"no character {name!r} in show {self.name!r}")

    @property
    def duration(self) -> float:
        return max((c.show.duration for c in self.characters), default=0.0)
