"""``serve``: the headless show controller. The idle cue plays on the outputs, and cues, the
transport and live channels come over OSC (``control/osc.py``, ``host/docs/osc.md``); MIDI notes
fire cues too (``control/midi_cues.py``), and each frame's pose can go to another tool over OSC
(``PoseOut``). With ``--chase`` the cue clock is a MIDI timecode's (``control/timecode.py``,
``stage/showclock.py``): nothing is sent before it locks, and cues go at its time, so hosts
chasing one timecode play a cue alike; ``--mtc-out`` sends the cue clock as timecode.

The loop is ``play``'s: a pose each period from the cue engine (``perform/cues.py``) to every
output, each through its own output loop and safety layer, and one status line (``stage/status``).
A command that arrives between frames is applied at once and its pose sent then (at most every
quarter period), so a cue reaches the outputs within a fraction of a frame; at most ``PER_FRAME``
commands are taken a frame, the rest wait in the server's bounded queue. Loading a show happens
beside the loop (reading a file must not hold a frame back), and the new show's cues take over
blending from the pose last sent. The end (``max_seconds``), Ctrl-C or SIGTERM stops every output
in its safe state.
"""

from __future__ import annotations

import contextlib
import math
import threading
import time
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, replace
from pathlib import Path, PurePosixPath
from typing import Any

import numpy as np

from penpuppet.control.midi_cues import MidiCues
from penpuppet.control.osc import Command, OscServer, PoseOut
from penpuppet.control.timecode import MtcOut, TimecodeInput
from penpuppet.fileio import LIMIT
from penpuppet.perform.cues import CueDeck, CueState
from penpuppet.perform.layers import channels
from penpuppet.perform.transport import Transport
from penpuppet.puppet.backend import Output
from penpuppet.puppet.model import speed_limits
from penpuppet.puppet.output import PuppetOutput
from penpuppet.puppet.pacing import realtime_priority
from penpuppet.rig.pose import Pose
from penpuppet.show.model import Ensemble, Show
from penpuppet.show.recovery import open_ensemble
from penpuppet.stage.showclock import RUNNING, ChasedTime
from penpuppet.stage.status import Clock, Sleep, StatusLine, final_lines, live_line

PER_FRAME = 32  # commands taken a frame
EARLY = 0.25  # of a period: the least time between a frame and one sent early for a command
REWOUND = 0.05  # s back a running timecode went: a rewind (a chase's nudges take it 5 ms at most)


@dataclass(frozen=True)
class ServeResult:
    frames: int
    interrupted: bool
    lost: str | None = None  # an output was lost and had not come back at the end


def output_speed_limits(show: Show, outputs: Sequence[Output]) -> np.ndarray:
    """Each pose channel's speed limit that the outputs' puppets put on it (none for ``sim``)."""
    puppets = [o.puppet for o in outputs if isinstance(o, PuppetOutput)]
    return speed_limits(show.rig, puppets)


def show_spec_problem(spec: str) -> str | None:
    """Why ``/load`` may not read ``spec``: it names a bundled show, or a ``.json`` file by a
    path relative to the folder of the show served first, inside it (a sender on the network
    reads nothing else)."""
    p = PurePosixPath(spec.replace("\\", "/"))
    if p.is_absolute() or ".." in p.parts or any(c < " " for c in spec):
        return "a show is a bundled name or a path inside the served show's folder"
    if ("/" in spec or "." in spec) and p.suffix != ".json":
        return "a show file's name ends in .json"
    return None


@dataclass
class Actor:
    """One character served: its show, its outputs, the speed limits their puppets put on
    its channels, its cues compiled and what of them plays."""

    show: Show
    outputs: list[Output]
    speed: np.ndarray
    deck: CueDeck
    state: CueState

    @staticmethod
    def of(show: Show, outputs: Sequence[Output], t: float) -> Actor:
        speed = output_speed_limits(show, outputs)
        deck = show.cue_deck(speed)
        return Actor(show, list(outputs), speed, deck, deck.start(t))


class Controller:
    """The show's characters (each an Actor), the one transport, and what each command does.
    A command that names no character is the first character's (a show's only one, often);
    ``play``, ``pause``, ``seek`` and ``load`` are the whole show's."""

    def __init__(
        self,
        show: Show | Ensemble,
        outputs: Sequence[Output] | Mapping[str, Sequence[Output]],
        clock: Clock,
        chase: TimecodeInput | None = None,
    ) -> None:
        """``show``: one character on ``outputs``, or a show of several, each character on
        its outputs by name."""
        if isinstance(show, Show):
            assert not isinstance(outputs, Mapping)
            show, outputs = Ensemble.of(show), {show.name: outputs}
        assert isinstance(outputs, Mapping)
        self.ensemble, self.clock = show, clock
        self.chase = chase
        self.chased = None if chase is None else ChasedTime(chase, math.inf)
        self.folder = Path(show.folder) if show.folder else Path.cwd()
        self.transport = Transport(math.inf)
        now = clock()
        self.transport.seek(0.0, now)
        self.transport.play(now)
        self.actors = [Actor.of(c.show, outputs[c.name], 0.0) for c in show.characters]
        self.frames = 0
        self._loading: threading.Thread | None = None
        self._loaded: tuple[Command, Ensemble | None, str | None] | None = None
        self.server: OscServer | None = None
        self.midi: MidiCues | None = None
        self.pose_out: PoseOut | None = None
        self.mtc_out: MtcOut | None = None

    @property
    def first(self) -> Actor:
        return self.actors[0]

    @property
    def state(self) -> CueState:
        """The first character's cues, as they play (``first.state``)."""
        return self.first.state

    @property
    def outputs(self) -> list[Output]:
        """Every character's outputs."""
        return [o for a in self.actors for o in a.outputs]

    @property
    def t(self) -> float | None:
        """The cue clock's time: None while waiting for timecode."""
        now = self.clock()
        return self.transport.position(now) if self.chased is None else self.chased.time(now)

    def frame(self) -> Pose | None:
        """The pose now of every character, each sent to its outputs, and the first's
        returned (none before the timecode locks: the outputs stay where they are)."""
        self._take_loaded()
        t = self.t
        if t is None:
            return None
        now = self.clock()
        shown: Pose | None = None
        for actor in self.actors:
            if self._rewound(actor, t):  # the idle cue from here, blending from the last pose
                actor.state = replace(actor.deck.start(t, actor.state), last_at=t)
            actor.state, values = actor.deck.advance(actor.state, t)
            pose = Pose(values)
            for output in actor.outputs:
                output.send(pose, now)
            if actor is self.first:
                shown = pose
                if self.pose_out is not None:
                    self.pose_out.send(values, now)
        if self.mtc_out is not None:
            self.mtc_out.frame(t, now)
        self.frames += 1
        return shown

    def _rewound(self, actor: Actor, t: float) -> bool:
        """The timecode runs again from before the last frame (the cue engine's time only goes
        on: its cues would hold until it came back where it was). While it is held (stopped,
        or parked at a full frame) the pose stands."""
        last = actor.state.last_at
        running = self.chased is not None and self.chased.state in RUNNING
        return running and last is not None and t < last - REWOUND

    def news(self) -> list[str]:
        """Lines to say once: the timecode locked, lost."""
        return [] if self.chased is None else self.chased.news()

    def apply(self, command: Command) -> tuple[str, Any]:
        """What ``command`` does: ``("ok", data)`` or ``("error", why)``."""
        shown, now = self.t, self.clock()
        name, args = command.name, command.args
        if self.chased is not None and name in ("play", "pause"):
            return "error", "the cue clock follows the timecode (--chase): its sender plays"
        if shown is None and name in ("go", "stop", "seek", "channel", "release", "note", "fader"):
            if name == "fader" and self.midi is not None:  # its value taken, so the next queues
                with contextlib.suppress(KeyError):
                    self.midi.fader_value(args[0])
            return "error", "waiting for timecode (--chase): cues go once it locks"
        t = 0.0 if shown is None else shown
        try:
            actor = self._actor(command.character)
            if name == "go":
                actor.state = actor.deck.go(actor.state, args[0], t)
            elif name == "stop":
                actor.state = actor.deck.stop(actor.state, t, args[0] if args else None)
            elif name == "play":
                self.transport.play(now)
            elif name == "pause":
                self.transport.pause(now)
            elif name == "seek":
                for a in self.actors:
                    a.state = a.deck.seek(a.state, float(args[0]), t)
            elif name == "channel":
                value = self._value(actor.show, *args)
                actor.state = actor.deck.set_live(actor.state, args[0], value)
            elif name == "release":
                actor.state = actor.deck.release(actor.state, t, args[0] if args else None)
            elif name == "fader":  # a MIDI controller holds a channel of the first character
                assert self.midi is not None  # only MIDI sends it
                channel, value = self.midi.fader_value(args[0])
                held = self._value(self.first.show, channel, value)
                self.first.state = self.first.deck.set_live(self.first.state, channel, held)
            elif name == "note":
                return self._note(args[0], t)
            elif name == "load":
                return self._load(command)
            elif name == "cues":
                return "ok", [
                    {"name": c.name, "policy": c.policy, "idle": c.idle, "loop": c.loops}
                    for c in actor.deck.cues.values()
                ]
            elif name == "status":
                return "ok", self.status()
            return "ok", None
        except KeyError as e:
            return "error", str(e.args[0] if e.args else e)
        except ValueError as e:
            return "error", str(e)

    def _actor(self, character: str | None) -> Actor:
        if character is None:
            return self.first
        for actor in self.actors:
            if actor.show.name == character:
                return actor
        names = ", ".join(a.show.name for a in self.actors)
        raise KeyError(f"no character {character!r} in show {self.ensemble.name!r} ({names})")

    def _note(self, note: int, t: float) -> tuple[str, Any]:
        """A MIDI note fires each character's cue of that note (one note can start a duet)."""
        fired = []
        for actor in self.actors:
            cue = next((c.name for c in actor.deck.cues.values() if c.note == note), None)
            if cue is not None:
                actor.state = actor.deck.go(actor.state, cue, t)
                fired.append(cue)
        return ("ok", None) if fired else ("error", f"no cue has note {note}")

    @staticmethod
    def _value(show: Show, channel: str, value: float) -> float:
        """A joint's value is given in degrees, the root's place in rig units."""
        if channel not in channels(show.rig):
            raise KeyError(f"no channel {channel!r} in rig {show.rig.name!r}")
        if not (math.isfinite(value) and abs(value) <= LIMIT):  # as a file's numbers are held
            unit = "rig units" if channel in ("root_x", "root_y") else "degrees"
            raise ValueError(f"{channel}: expected a value within {LIMIT:g} {unit}, got {value:g}")
        return float(value) if channel in ("root_x", "root_y") else math.radians(value)

    def status(self) -> dict[str, Any]:
        shown = self.t
        t = 0.0 if shown is None else shown
        chased, first = self.chased, self.first
        told = {
            "show": self.ensemble.name,
            "clock": None if shown is None else round(t, 4),
            "playing": self.transport.playing if chased is None else chased.state in RUNNING,
            **({"timecode": self.chase.describe(self.clock())} if self.chase else {}),
            **first.deck.describe(first.state, t),
            "frames": self.frames,
            "outputs": _told(self.outputs),
            "osc": self.server.counts.as_dict() if self.server else None,
            **({"midi": vars(self.midi.counts).copy()} if self.midi else {}),
        }
        if len(self.actors) > 1:  # the top level's cues are the first character's, as asked
            told["characters"] = [
                {"name": a.show.name, **a.deck.describe(a.state, t), "outputs": _told(a.outputs)}
                for a in self.actors
            ]
        return told

    # -- loading beside the loop ------------------------------------------------------------------

    def _load(self, command: Command) -> tuple[str, Any]:
        spec = command.args[0]
        if (why := show_spec_problem(spec)) is not None:
            return "error", why
        if self._loading is not None:
            return "error", "a show is loading already"
        path = str(self.folder / spec) if spec.endswith(".json") else spec

        def load() -> None:
            try:
                show, _ = open_ensemble(path)
            except Exception as e:  # a file that is not a show: said to the sender
                self._loaded = (command, None, str(e).splitlines()[0])
            else:
                self._loaded = (command, show, None)

        self._loading = threading.Thread(target=load, name="penpuppet-load", daemon=True)
        self._loading.start()
        return "loading", spec

    def _take_loaded(self) -> None:
        if self._loaded is None:
            return
        (command, show, error), self._loaded, self._loading = self._loaded, None, None
        if show is not None:
            error = self._take_over(show)
        if self.server is not None:
            self.server.reply(command, "error" if error else "ok", error or self.ensemble.name)

    def _take_over(self, show: Ensemble) -> str | None:
        """``show`` in place of the one served, or why not: as many characters, each with
        the joints of the one it replaces (in order), whose outputs it takes."""
        if len(show.characters) != len(self.actors):
            return f"{len(show.characters)} characters: the show served has {len(self.actors)}"
        decks = []
        for c, actor in zip(show.characters, self.actors, strict=True):
            rig, served = c.show.rig, actor.show.rig
            if rig.joint_names != served.joint_names:
                return f"rig {rig.name!r} has other joints than {served.name!r} served"
            try:
                decks.append(c.show.cue_deck(actor.speed))
            except ValueError as e:
                return str(e)
        t = self.t or 0.0
        for c, actor, deck in zip(show.characters, self.actors, decks, strict=True):
            actor.show, actor.deck = c.show, deck
            actor.state = deck.start(t, actor.state)
        self.ensemble = show
        return None


def _told(outputs: Sequence[Output]) -> list[dict[str, Any]]:
    figures = [o.figures() for o in outputs]
    return [
        {"name": f.name, "state": f.state, "frames": f.frames, "faults": list(f.faults)}
        for f in figures
    ]


def serve(
    show: Show | Ensemble,
    outputs: Sequence[Output] | Mapping[str, Sequence[Output]],
    server: OscServer,
    *,
    rate: float = 50.0,
    status: StatusLine | None = None,
    clock: Clock = time.monotonic,
    sleep: Sleep = time.sleep,
    max_seconds: float | None = None,
    ready: Callable[[Controller], None] | None = None,
    halt: threading.Event | None = None,
    midi: MidiCues | None = None,
    pose_out: PoseOut | None = None,
    chase: TimecodeInput | None = None,
    mtc_out: MtcOut | None = None,
) -> ServeResult:
    """Run until ``max_seconds``, ``halt`` or Ctrl-C (SIGTERM), then every output in its safe
    state; ``show`` and ``outputs`` as the Controller takes them. ``ready`` is given the
    controller before the first frame (a test's or bench's look inside). ``chase``: the cue
    clock follows that timecode; ``mtc_out``: sends the cue clock."""
    control = Controller(show, outputs, clock, chase)
    every = control.outputs
    control.server, control.midi, control.pose_out = server, midi, pose_out
    control.mtc_out = mtc_out
    if ready is not None:
        ready(control)
    period = 1.0 / rate
    start = clock()
    next_frame, last_frame = start, -math.inf
    interrupted = pending = False  # pending: a command applied, its pose not yet sent
    priority = realtime_priority() if sleep is time.sleep else contextlib.nullcontext(False)
    with priority:
        try:
            while (max_seconds is None or clock() - start < max_seconds) and not (
                halt is not None and halt.is_set()
            ):
                for command in server.take(PER_FRAME):
                    status_, data = control.apply(command)
                    server.reply(command, status_, data)
                    pending = True
                now = clock()
                due = now >= next_frame
                if due or (pending and now - last_frame >= EARLY * period):
                    control.frame()
                    last_frame, pending = now, False
                if due:
                    next_frame += period
                    if next_frame < now:
                        next_frame = now + period  # late: do not catch up in a burst
                for line in control.news():
                    if status:
                        status.say(line)
                if status and status.due():
                    status.update(live_line(_head(control), every[0].figures(), status.width))
                wake = min(next_frame, last_frame + EARLY * period) if pending else next_frame
                delay = wake - clock()
                if delay > 0:
                    server.arrived.wait(delay)  # a command wakes the loop early
        except KeyboardInterrupt:
            interrupted = True
        finally:
            for output in every:
                output.stop()
            server.close()
            if midi is not None:
                midi.close()
            for port in (pose_out, chase, mtc_out):
                if port is not None:
                    port.close()
    lost = "; ".join(o.lost for o in every if o.lost) or None
    if status:
        head = f"serve {control.ensemble.name}: {control.frames} frames"
        lines = [line for o in every for line in final_lines(head, o.figures(), status.end_width)]
        status.done(lines)
    return ServeResult(control.frames, interrupted, lost)


def _head(control: Controller) -> str:
    """``serve shadow-play wave+stand 1.20 s``: the show, what plays and where (and the
    timecode's state, chasing one)."""
    t, chased, name = control.t, control.chased, control.ensemble.name
    if t is None:
        return f"serve {name} waiting for timecode"
    words = "" if chased is None else f" {chased.words()}"
    parts = []
    for actor in control.actors:
        state, deck = actor.state, actor.deck
        base = state.base
        playing = "+".join([*(p.cue for p in state.layers), base.cue if base else "rest"])
        where = deck.clips[base.cue].local(base, t) if base else 0.0
        who = f"{actor.show.name} " if len(control.actors) > 1 else ""
        parts.append(f"{who}{playing} {where:.2f} s")
    paused = "" if control.transport.playing else " paused"
    return f"serve {name} {', '.join(parts)}{paused}{words}"
