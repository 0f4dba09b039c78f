"""The document in time: the undo and redo stacks, a drag as one edit, the playhead, and what
the current state shows. No Qt here.

``modified`` says whether the document differs from the one last opened or saved: every edit
makes a new state object, and undoing back to the saved one gives that very object again.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from pathlib import Path

from penpuppet.gui.document import PANEL, State, same_document
from penpuppet.gui.drawing import Mark, marks_of
from penpuppet.gui.playback import AudioTransport, ShowSound
from penpuppet.gui.recording import Recorder, Recording
from penpuppet.perform.keys import KeySet
from penpuppet.perform.layers import Layer, LiveInput
from penpuppet.perform.takes import PenTake
from penpuppet.perform.transport import Transport
from penpuppet.rig.kinematics import forward
from penpuppet.rig.model import Rig
from penpuppet.rig.pose import ANGLES, Pose
from penpuppet.show.model import Show

Point = tuple[float, float]
UNDO_DEPTH = 200


class History:
    """The document, its undo history, the playhead, and what they show."""

    def __init__(self, state: State, clock: Callable[[], float]) -> None:
        self.state = state
        self.undo_stack: list[State] = []
        self.redo_stack: list[State] = []
        self.clock = clock
        self.speed = 1.0  # playback's, and its loop range: how the show plays, not the show
        self.loop: tuple[float, float] | None = None
        self.transport = Transport(self._duration())
        self.recording: Recording | None = None
        self.key_set_name = state.key_sets[0].name if state.key_sets else "keys"
        # the key set chosen for a layer (how the panel is used is not saved: a layer's pen
        # takes say which key set they play through)
        self.layer_key_sets: dict[str, str] = {}
        self.layer_name = state.layers[0].name if state.layers else "limbs"
        self.live: LiveInput | None = None
        self.path: Path | None = None
        self.mode = "pose"  # "draw", "pose" or "perform": what the canvas and the pen do
        self._drag_from: State | None = None
        self.listeners: list[Callable[[], None]] = []
        self.recorder: Recorder | None = None
        self.sound: ShowSound | None = None  # the show's sound, once the app gives it a device
        self._saved: State | None = state  # the document as last opened or saved

    @property
    def modified(self) -> bool:
        """Whether there is work that is not in the file: an edit since it was opened or
        saved, or a recording going on."""
        return self.recording is not None or not same_document(self.state, self._saved)

    @property
    def layer_name(self) -> str:
        """The current layer: what the timeline's edits and a recording go to. The panel
        follows it, showing the key set it uses (see ``key_set_of``)."""
        return self._layer_name

    @layer_name.setter
    def layer_name(self, name: str) -> None:
        self._layer_name = name
        ks = self.key_set_of(name)
        if ks is not None and self.recording is None:  # a take keeps its panel
            self.key_set_name = ks

    def key_set_of(self, layer: str) -> str | None:
        """The key set a layer is performed with: the one chosen for it, else the one its
        last pen take plays through; None for neither (it takes the panel as it is)."""
        names = [k.name for k in self.state.key_sets]
        chosen = self.layer_key_sets.get(layer)
        if chosen in names:
            return chosen
        for x in self.state.layers:
            if x.name == layer:
                used = [t.key_set for t in x.takes if isinstance(t, PenTake)]
                return next((k for k in reversed(used) if k in names), None)
        return None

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
            # (undone, say): the one the layer plays through, else the first
            self.key_set_name = self.key_set_of(self.layer_name) or state.key_sets[0].name
        if state.layers and self.layer_name not in [x.name for x in state.layers]:
            self.layer_name = state.layers[0].name
        if self.recording is not None:  # its open-ended timeline runs on
            for listener in self.listeners:
                listener()
            return
        self._new_transport()
        for listener in self.listeners:
            listener()

    def _new_transport(self) -> None:
        """The transport for the document as it is, the playhead where it was (a loop that
        reaches past the end of the show is cut to it; one left with nothing is dropped)."""
        now = self.clock()
        t = self.transport.position(now)
        playing = self.transport.playing
        duration = self._duration()
        loop = self.loop
        if loop is not None and min(loop[1], duration) <= loop[0]:
            loop = None
        elif loop is not None:
            loop = (loop[0], min(loop[1], duration))
        self.transport = self.make_transport(duration, self.speed, loop)
        self.transport.seek(t, now)
        if playing:
            self.transport.play(now)

    def make_transport(
        self, duration: float, speed: float = 1.0, loop: tuple[float, float] | None = None
    ) -> Transport:
        """A transport for the document: with the app's sound, one that plays the show's
        audio and follows its device (see ``playback``), else the transport's own clock."""
        if self.sound is None:
            return Transport(duration, speed, loop)
        return self.sound.transport(self.state.show, duration, speed, loop)

    def attach_sound(self, sound: ShowSound | None) -> None:
        """Plays the show's audio with ``sound`` from now on (None: silent)."""
        if self.sound is not None and self.sound is not sound:
            self.sound.close()
        self.sound = sound
        if self.recording is None:
            self._new_transport()

    def set_speed(self, speed: float) -> None:
        """How fast the show plays (above 0). Like the loop, not an edit of the show: it is
        not saved, and undo leaves it."""
        if not (math.isfinite(speed) and speed > 0):
            raise ValueError("playback speed must be above 0")
        self.speed = float(speed)
        self._playback_changed()

    def set_loop(self, span: tuple[float, float] | None) -> None:
        """The range that playback loops over (start, end in seconds), or None for none."""
        if span is not None:
            a, b = float(span[0]), float(span[1])
            if not 0 <= a < b:
                raise ValueError(f"a loop runs from an earlier time to a later one, got {a}..{b}")
            span = (a, b)
        self.loop = span
        self._playback_changed()

    def _playback_changed(self) -> None:
        if self.recording is None:  # a take is recorded in real time, without a loop
            self._new_transport()
        for listener in self.listeners:
            listener()

    def _duration(self) -> float:
        return max((layer.end for layer in self.state.layers), default=0.0)

    # -- drags: one edit however many moves ----------------------------------------------------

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
        shown = pose or self.pose
        assert shown is not None  # (a rig has a pose)
        xy = forward(rig, shown)
        return {n: (float(x), float(y)) for n, (x, y) in zip(rig.joint_names, xy, strict=True)}

    def marks(self) -> list[Mark]:
        """The drawing's problems, each on the joints and links it concerns."""
        return marks_of(self.state.drawing)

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

    def layer(self, name: str | None = None) -> Layer:
        name = name or self.layer_name
        for layer in self.state.layers:
            if layer.name == name:
                return layer
        raise KeyError(name)

    # -- the timeline --------------------------------------------------------------------------

    def play(self) -> None:
        self.transport.play(self.clock())

    def pause(self) -> None:
        self.transport.pause(self.clock())

    def seek(self, t: float) -> None:
        self.transport.seek(t, self.clock())

    def scrub(self, t: float) -> None:
        """The playhead dragged to ``t``: there, and paused, a snippet of the sound plays."""
        self.seek(t)
        if isinstance(self.transport, AudioTransport):
            self.transport.snippet()
