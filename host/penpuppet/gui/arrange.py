"""Arranging the show on the timeline: takes as clips on their layers' rows (moved, trimmed,
removed), the layers themselves (renamed, reordered, duplicated), and the audio tracks (added,
muted, made louder or quieter, moved, removed). No Qt here.

A clip is addressed by its layer's name and the take's place in that layer (``(layer, i)``).
Every change is an edit of its own; a move or a trim dragged with the mouse is one edit however
many steps it has (``begin_drag`` / ``end_drag``).
"""

from __future__ import annotations

import math
from dataclasses import replace
from pathlib import Path

from penpuppet.fileio import FileProblem
from penpuppet.gui.performer import Performer
from penpuppet.perform.layers import Layer
from penpuppet.perform.takes import ChannelTake, DirectTake, PenTake, Take, trim
from penpuppet.show.attached import bring
from penpuppet.show.model import AudioTrack
from penpuppet.show.samples import TIME_LIMIT
from penpuppet.show.tracks import GAIN_DB, MAX_TRACKS
from penpuppet.sound.read import AudioError, read_sound

Clip = tuple[str, int]  # a layer's name, a take's place in it
MIN_CLIP = 0.05  # seconds: the shortest a trim leaves a take


def describe(take: Take) -> str:
    """What a take drives, in a few words (a clip's label)."""
    if isinstance(take, PenTake):
        return f"panel {take.key_set}"
    if isinstance(take, DirectTake):
        return f"drag {take.joint}"
    assert isinstance(take, ChannelTake)
    return "captured"


class Arranger(Performer):
    """A :class:`Performer` whose takes and layers can be arranged."""

    def take(self, clip: Clip) -> Take:
        """The take of a clip; raises KeyError for one that is not there."""
        takes = self.layer(clip[0]).takes
        if not 0 <= clip[1] < len(takes):
            raise KeyError(clip)
        return takes[clip[1]]

    def _with_take(self, clip: Clip, take: Take | None) -> None:
        layer = self.layer(clip[0])
        takes = list(layer.takes)
        if take is None:
            del takes[clip[1]]
        else:
            takes[clip[1]] = take
        self._with_layer(replace(layer, takes=tuple(takes)), clip[0])

    def _with_layer(self, layer: Layer, name: str) -> None:
        layers = tuple(layer if x.name == name else x for x in self.state.layers)
        self._drag_update(replace(self.state, layers=layers))

    # -- clips ---------------------------------------------------------------------------------

    def move_take(self, clip: Clip, start: float) -> None:
        """Puts a take at ``start`` on the timeline (not before 0)."""
        self._with_take(clip, replace(self.take(clip), start=max(0.0, float(start))))

    def trim_take(self, clip: Clip, start: float | None = None, end: float | None = None) -> None:
        """Cuts a take's beginning to ``start`` or its end to ``end`` (times on the timeline,
        kept within the take and at least ``MIN_CLIP`` apart); what is cut is gone from the
        take (undo brings it back). Trimming a trimmed take trims the trimmed one: start from
        the original (the drag's first state) to lengthen it again."""
        base = self._drag_from or self.state
        take = next(
            (x.takes[clip[1]] for x in base.layers if x.name == clip[0] and clip[1] < len(x.takes)),
            None,
        )
        if take is None:
            raise KeyError(clip)
        a = 0.0 if start is None else float(start) - take.start
        b = take.samples.duration if end is None else float(end) - take.start
        a = min(max(a, 0.0), take.samples.duration - MIN_CLIP)
        b = max(min(b, take.samples.duration), a + MIN_CLIP)
        trimmed = trim(take, a, b) if (a, b) != (0.0, take.samples.duration) else take
        layer = next(x for x in self.state.layers if x.name == clip[0])
        takes = list(layer.takes)
        takes[clip[1]] = trimmed
        self._with_layer(replace(layer, takes=tuple(takes)), clip[0])

    def remove_take(self, clip: Clip) -> None:
        self.take(clip)  # (raises for a clip that is not there)
        self._with_take(clip, None)

    # -- layers --------------------------------------------------------------------------------

    def rename_layer(self, name: str, new: str) -> None:
        new = new.strip()
        if not new:
            raise ValueError("a layer needs a name")
        if new != name and new in [x.name for x in self.state.layers]:
            raise ValueError(f"there is a layer {new!r} already")
        layers = tuple(replace(x, name=new) if x.name == name else x for x in self.state.layers)
        cues = tuple(  # the cues that play it name it anew
            replace(c, layers=tuple(new if n == name else n for n in c.layers))
            if c.layers is not None
            else c
            for c in self.state.cues
        )
        self._drag_update(replace(self.state, layers=layers, cues=cues))
        if name in self.layer_key_sets:
            self.layer_key_sets[new] = self.layer_key_sets.pop(name)
        if self.layer_name == name:
            self.layer_name = new

    def move_layer(self, name: str, by: int) -> bool:
        """Moves a layer up (``by`` -1: applied earlier) or down the stack; False at an end."""
        layers = list(self.state.layers)
        i = [x.name for x in layers].index(name)
        j = i + by
        if not 0 <= j < len(layers):
            return False
        layers.insert(j, layers.pop(i))
        self.commit(replace(self.state, layers=tuple(layers)))
        return True

    def duplicate_layer(self, name: str) -> str:
        """A copy of a layer (its takes, mask and settings) next in the stack (over it), as
        the current layer."""
        layer = self.layer(name)
        taken = {x.name for x in self.state.layers}
        n, copy = 1, f"{name} copy"
        while copy in taken:
            n += 1
            copy = f"{name} copy {n}"
        layers = list(self.state.layers)
        layers.insert(layers.index(layer) + 1, replace(layer, name=copy, solo=False))
        self.commit(replace(self.state, layers=tuple(layers)))
        if name in self.layer_key_sets:
            self.layer_key_sets[copy] = self.layer_key_sets[name]
        self.layer_name = copy
        return copy

    # -- audio tracks --------------------------------------------------------------------------

    def add_audio(self, source: str) -> AudioTrack:
        """Adds a sound file as a track from the show's start. Like a sound editor's import,
        the file is copied beside the saved show (into ``NAME-audio/``, under a free name;
        one already in its folder is named where it is), so the show names it by a path of
        its own: a show not saved yet must be saved first. ValueError says why a file will not do
        (the file itself, or the copy that could not be made)."""
        if self.path is None:
            raise ValueError("save the show first: its audio is copied beside it")
        if len(self.state.audio) >= MAX_TRACKS:
            raise ValueError(f"a show has at most {MAX_TRACKS} audio tracks")
        try:
            read_sound(source)  # (a file that cannot be played is refused before any copy)
        except AudioError as e:
            raise ValueError(str(e)) from None
        target = Path(self.path).resolve().parent
        try:
            name = bring(Path(source), target, f"{Path(self.path).stem}-audio")
        except FileProblem as e:
            raise ValueError(str(e)) from None
        track = AudioTrack(name)
        self.commit(replace(self.state, audio=(*self.state.audio, track), folder=str(target)))
        return track

    def set_audio(
        self,
        i: int,
        *,
        mute: bool | None = None,
        gain_db: float | None = None,
        offset: float | None = None,
    ) -> AudioTrack:
        """Mutes (or not), sets the gain of (-60 to 60 dB), or moves (``offset``: where on the
        show its first frame plays) track ``i``: an edit."""
        tracks = list(self.state.audio)
        track = tracks[i]
        if gain_db is not None:
            if not (math.isfinite(gain_db) and abs(gain_db) <= GAIN_DB):
                raise ValueError(f"a track's gain runs from -{GAIN_DB:g} to {GAIN_DB:g} dB")
            track = replace(track, gain_db=float(gain_db))
        if offset is not None:
            if not (math.isfinite(offset) and abs(offset) <= TIME_LIMIT):
                raise ValueError(f"a track's offset is within {TIME_LIMIT:g} s of the start")
            track = replace(track, offset=float(offset))
        if mute is not None:
            track = replace(track, mute=bool(mute))
        tracks[i] = track
        self.commit(replace(self.state, audio=tuple(tracks)))
        return track

    def remove_audio(self, i: int) -> None:
        tracks = list(self.state.audio)
        del tracks[i]
        self.commit(replace(self.state, audio=tuple(tracks)))
