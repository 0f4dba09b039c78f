"""Performing and recording in the app: the pen now, and the take it makes.

The app only translates pointer events: the pen over the panel gives ``perform(x, y, ...)``, a
joint dragged on the canvas ``perform(x, y, joint=...)``, and while recording each sample goes
into the take (and to the recorder's sink, see ``recording``). Where the take goes (its layer,
mask and hold) is the rule of ``perform.placement``; the whole recording is one edit.

Record arms: the take's clock starts at the first stroke (the pen touching the panel, or a joint
dragged), so that the time spent reaching for the pen is not a flat start of the take; its first
sample is at the take's own time 0, at the playhead where Record was pressed. Between the pen
lifting and the recording's end the last performed pose stays on the canvas.
"""

from __future__ import annotations

import math
from dataclasses import replace
from typing import Any

from penpuppet.gui.history import History
from penpuppet.gui.recording import Recording
from penpuppet.perform.layers import LiveInput, active_take
from penpuppet.perform.placement import place
from penpuppet.perform.takes import DirectTake, PenTake, Samples, Take


class Performer(History):
    """A :class:`History` that performs and records takes."""

    # -- performing and recording --------------------------------------------------------------

    def perform(
        self,
        x: float,
        y: float,
        pressure: float = 1.0,
        buttons: int = 1,
        tilt: tuple[float, float] = (0.0, 0.0),
        joint: str | None = None,
        at: float | None = None,
    ) -> None:
        """The pen now: over the panel (x, y in 0..1) for the current key set, or dragging
        ``joint`` on the canvas (x, y in rig units). Recorded while recording, at the
        timeline's time of the clock instant ``at`` (a sample's own stamp; default now)."""
        key_set = None if joint is not None else self.key_set_name
        rec = self.recording
        stroke = joint is not None or bool(buttons & 1)  # touching, not hovering
        now = self.clock() if at is None else at
        if rec is not None and rec.armed and stroke:
            if rec.key_set is None and rec.joint is None:
                rec.key_set, rec.joint = key_set, joint  # the first stroke says what it is
                rec.layer = self._place(key_set, joint)
            if (rec.joint, rec.key_set) == (joint, key_set):
                self.transport.seek(rec.start, now)  # the take's clock starts now
                self.transport.play(now)
                rec.armed = False
        layer = rec.layer if rec is not None else self.layer_name
        self.live = LiveInput(layer, x, y, pressure, key_set, joint, tilt[0], tilt[1])
        if rec is not None and not rec.armed and (rec.joint, rec.key_set) == (joint, key_set):
            t = max(0.0, self.transport.position(now) - rec.start)
            if not rec.rows or t > rec.rows[-1][0]:
                row = (t, x, y, pressure, buttons, tilt[0], tilt[1])
                if not rec.rows and self.recorder is not None and self.show is not None:
                    spec: dict[str, Any] = (
                        {"kind": "pen", "key_set": key_set, "start": rec.start}
                        if key_set is not None
                        else {"kind": "direct", "joint": joint, "start": rec.start}
                    )
                    rec.sink = self.recorder(self.show, self.layer(rec.layer), spec)
                rec.rows.append(row)
                if rec.sink is not None:
                    rec.sink.add(*row)

    def _place(self, key_set: str | None, joint: str | None) -> str:
        """Makes the layer a take goes to, or gives it its mask and hold, by the one rule of
        ``perform.placement``; it becomes the current layer."""
        rig = self.rig
        assert rig is not None
        key_sets = self.state.key_sets
        if key_set is not None and key_set not in [k.name for k in key_sets]:
            key_sets = (*key_sets, self.key_set)  # a blank panel (it drives every channel)
        layers = self.state.layers
        p = place(rig, key_sets, layers, self.layer_name, key_set=key_set, joint=joint)
        self.commit(replace(self.state, layers=p.layers(layers)))
        self.layer_name = p.layer.name
        return p.layer.name

    def lift(self) -> None:
        """The pen left the panel (or the drag ended): the layer plays its takes again. While
        a take is being recorded, its last pose stays (the take is not in its layer yet)."""
        if self.recording is None or not self.recording.rows:
            self.live = None

    def played_pen(self) -> tuple[float, float, float] | None:
        """Where the pen was on the current key set's panel at the playhead, in the take
        that plays there (x, y in 0..1, pressure): the current layer's if it plays a take of
        that panel, else the first layer's that does (the pressure 0 where the pen hovered).
        None when no such take plays."""
        show = self.show
        if show is None:
            return None
        t = self.time()
        layers = sorted(show.layers, key=lambda x: x.name != self.layer_name)
        soloing = any(x.solo for x in layers)
        for layer in layers:
            if layer.mute or (soloing and not layer.solo):
                continue
            take = active_take(layer.takes, t, layer.hold)
            if isinstance(take, PenTake) and take.key_set == self.key_set_name:
                x, y, pressure, buttons = take.samples.at(t - take.start)
                return x, y, pressure if buttons & 1 else 0.0
        return None

    def take_time(self) -> float | None:
        """How long the take being recorded runs so far; None while armed or not recording."""
        rec = self.recording
        if rec is None or rec.armed:
            return None
        return max(0.0, self.time() - rec.start)

    def start_recording(self, source: str | None = None) -> None:
        """Arms a recording into the current layer at the playhead: the pen over the panel
        (``"panel"``), a drag of the joint ``source`` on the canvas, or (None) whichever the
        first stroke is. The playhead waits there until that stroke, then runs: earlier layers
        play meanwhile, and the timeline runs on past the end, so a take can append."""
        if self.show is None:
            raise ValueError(
                "the character is not finished: " + "; ".join(m.message for m in self.marks())
            )
        if source == "panel" and not self.key_set.keys:
            raise ValueError("bind a pose to a block of the panel first")
        if source not in (None, "panel") and source not in self.show.rig.index:
            raise ValueError(f"no joint {source!r} to record")
        state0, depth, redo = self.state, len(self.undo_stack), list(self.redo_stack)
        key_set = self.key_set_name if source == "panel" else None
        joint = source if source not in (None, "panel") else None
        # armed (no source): the first input places the take
        layer = self._place(key_set, joint) if source is not None else self.layer_name
        now = self.clock()
        start = self.transport.position(now)
        self.transport = self.make_transport(math.inf)  # the sound plays with the take
        self.transport.seek(start, now)  # armed: it plays from the first stroke
        self.recording = Recording(layer, start, key_set, joint, state0, depth, redo)

    def stop_recording(self) -> Take | None:
        """Ends the take. It joins its layer, with the layer or mask made for it, as one edit
        (one undo takes it all back); a recording with nothing in it leaves no trace."""
        rec, self.recording = self.recording, None
        self.live = None
        now = self.clock()
        end = self.transport.position(now)
        self.transport.pause(now)
        if rec is None:
            return None
        assert rec.state0 is not None  # start_recording keeps the document as it was
        made = rec.layer in [x.name for x in self.state.layers]
        del self.undo_stack[rec.depth :]  # the layer and mask edits fold into the take's
        if not made or len(rec.rows) < 2 or (rec.key_set is None and rec.joint is None):
            self.redo_stack[:] = rec.redo
            self._set(rec.state0)
            self.transport.seek(end, now)
            if rec.sink is not None:
                rec.sink.finish(None)
            return None
        samples = Samples.from_rows(rec.rows)
        take: Take = (
            PenTake(rec.key_set, rec.start, samples)
            if rec.key_set is not None
            else DirectTake(rec.joint or "", rec.start, samples)
        )
        layers = tuple(x.with_take(take) if x.name == rec.layer else x for x in self.state.layers)
        self.undo_stack.append(rec.state0)
        self.redo_stack.clear()
        self._set(replace(self.state, layers=layers))
        self.transport.seek(end, now)
        if rec.sink is not None:
            rec.sink.finish(self.show)  # the take is in the document: its journal may go
        return take
