"""A scripted hand on the emulated bus (``penpuppet sim feetech --hand FILE``): what a
puppeteer does to the servos while ``calibrate`` or ``capture`` reads them, without hardware.

A script is JSON lines, one step a line, run in order from the moment the emulator starts
(host/docs/formats.md, "Hand script"): a move of one servo or several (``to`` in steps, ``deg``
in degrees from the centre), at once or in a straight line over ``over`` seconds; a ``wait``
(seconds, until the host has read a servo's position there, or until a servo's torque is off),
during which the hand holds every servo still; a ``say`` line printed for whoever watches. A
horn whose torque is on does not give: it holds, its load reads the push, and the step is
reported once.
``-`` reads the steps from standard input as they are typed (a console).
"""

from __future__ import annotations

import math
import os
import sys
import threading
from collections import deque
from collections.abc import Callable, Iterable, Mapping
from dataclasses import dataclass
from typing import IO, Any

from penpuppet.fileio import FileProblem, is_number, parse_json, read_bytes, shown_path, shown_value
from penpuppet.puppet.feetech.sim import Servo
from penpuppet.puppet.feetech.tables import Model

MAX_SECONDS = 3600.0  # a step lasts at most an hour: no rehearsal needs longer
SAY_LENGTH = 200
KEYS = {
    "to": ("id", "over", "to"),
    "deg": ("deg", "id", "over"),
    "wait": ("id", "reads", "wait"),
    "say": ("say",),
}
STEP_NAMES = {"to": "move", "deg": "move", "wait": "wait", "say": "say"}
EVENTS = ("read", "torque-off")
# A wait for a read: replies sent. A host that gives up on a late reply drops it when it tries
# again: one read of the host's bus is three tries, and a reply to the last comes to its next.
READS = 3
MAX_READS = 1000


@dataclass(frozen=True)
class Move:
    """Each servo to its position (steps), in a straight line over ``over`` seconds."""

    targets: tuple[tuple[int, float], ...]
    over: float
    where: str


@dataclass(frozen=True)
class Wait:
    """Hold still for ``seconds``, or until ``event`` on servo ``ident`` (None: every one):
    its torque off, or ``reads`` replies holding its position sent to the host."""

    seconds: float | None
    event: str | None
    ident: int | None
    where: str
    reads: int = READS


@dataclass(frozen=True)
class Say:
    text: str
    where: str


Step = Move | Wait | Say


# -- reading ----------------------------------------------------------------------------------


def ids_text(ids: Iterable[int]) -> str:
    """``1-3, 7``: the IDs as a message shows them."""
    runs: list[list[int]] = []
    for i in sorted(ids):
        if runs and i == runs[-1][1] + 1:
            runs[-1][1] = i
        else:
            runs.append([i, i])
    return ", ".join(f"{a}" if a == b else f"{a}-{b}" for a, b in runs)


class _Line:
    """One line's checks: each problem raised as a FileProblem naming the file, line and key."""

    def __init__(self, shown: str, where: str, ids: frozenset[int], model: Model) -> None:
        self.shown, self.where, self.ids, self.model = shown, where, ids, model

    def bad(self, key: str | None, message: str) -> FileProblem:
        return FileProblem(self.shown, f"{self.where}: {key}" if key else self.where, message)

    def ident(self, v: Any, key: str = "id") -> int:
        if isinstance(v, str) and v.isascii() and v.isdigit() and str(int(v)) == v:
            v = int(v)  # an object's keys are text (and "01" is not "1": no servo twice)
        if isinstance(v, bool) or not isinstance(v, int) or v not in self.ids:
            raise self.bad(
                key,
                f"expected a servo ID on the emulated bus ({ids_text(self.ids)}), got "
                f"{shown_value(v)}",
            )
        return v

    def steps(self, v: Any, key: str) -> float:
        top = self.model.resolution - 1
        if not is_number(v, math.inf) or not 0 <= v <= top:
            raise self.bad(key, f"expected steps 0..{top}, got {shown_value(v)}")
        return float(v)

    def degrees(self, v: Any, key: str) -> float:
        m = self.model
        lo, hi = -m.centre / m.steps_per_degree, (m.resolution - 1 - m.centre) / m.steps_per_degree
        if not is_number(v, math.inf) or not lo <= v <= hi:
            raise self.bad(
                key, f"expected degrees {lo:g}..{hi:g} from the centre, got {shown_value(v)}"
            )
        return m.centre + float(v) * m.steps_per_degree

    def seconds(self, v: Any, key: str, also: str = "") -> float:
        if not is_number(v, math.inf) or not 0 <= v <= MAX_SECONDS:
            raise self.bad(key, f"expected seconds 0..{MAX_SECONDS:g}{also}, got {shown_value(v)}")
        return float(v)


def parse_step(text: str, shown: str, where: str, ids: Iterable[int], model: Model) -> Step | None:
    """One line of a script as its step (None for a blank or ``#`` line), or a FileProblem."""
    if not text.strip() or text.lstrip().startswith("#"):
        return None
    line = _Line(shown, where, frozenset(ids), model)
    obj = parse_json(text, shown, where)  # its problems name the line (and the key twice)
    if not isinstance(obj, dict):
        raise line.bad(None, "expected an object: a move (to or deg), a wait or a say")
    kinds = [k for k in KEYS if k in obj]
    if not kinds:
        raise line.bad(None, "expected a step: to or deg (a move), wait or say")
    if len(kinds) > 1:
        raise line.bad(None, f"{' and '.join(kinds)} on one line: one step a line")
    kind = kinds[0]
    for key in obj:
        if key not in KEYS[kind]:
            raise line.bad(
                None,
                f"unknown key {shown_value(key)} (a {STEP_NAMES[kind]} step takes "
                f"{', '.join(KEYS[kind])})",
            )
    if kind == "say":
        said = obj["say"]
        if not isinstance(said, str) or not said.isprintable() or not 0 < len(said) <= SAY_LENGTH:
            raise line.bad(
                "say",
                f"expected a line of text (1 to {SAY_LENGTH} characters), got {shown_value(said)}",
            )
        return Say(said, where)
    if kind == "wait":
        return _wait(line, obj)
    return _move(line, obj, kind)


def _wait(line: _Line, obj: dict[str, Any]) -> Wait:
    what = obj["wait"]
    ident = line.ident(obj["id"]) if "id" in obj else None
    if isinstance(what, str):
        if what not in EVENTS:
            raise line.bad(
                "wait", f'expected seconds, "read" or "torque-off", got {shown_value(what)}'
            )
        if what == "read" and ident is None:
            raise line.bad(None, "a wait for a read needs the id of the servo read")
        reads = obj.get("reads", READS)
        if what != "read" and "reads" in obj:
            raise line.bad("reads", "only a wait for a read counts reads")
        if isinstance(reads, bool) or not isinstance(reads, int) or not 1 <= reads <= MAX_READS:
            raise line.bad("reads", f"expected a count 1..{MAX_READS}, got {shown_value(reads)}")
        return Wait(None, what, ident, line.where, reads)
    if "reads" in obj:
        raise line.bad("reads", "only a wait for a read counts reads")
    if ident is not None:
        raise line.bad("id", "a wait of seconds holds every servo: it takes no id")
    return Wait(line.seconds(what, "wait", ', "read" or "torque-off"'), None, None, line.where)


def _move(line: _Line, obj: dict[str, Any], kind: str) -> Move:
    value = obj[kind]
    convert = line.steps if kind == "to" else line.degrees
    if isinstance(value, dict):
        if "id" in obj:
            raise line.bad(
                "id", f"give id with one number, or {kind} as an object of IDs, not both"
            )
        if not value:
            raise line.bad(kind, "an object that names no servo")
        targets = tuple(
            (line.ident(k, f"{kind}: {k}"), convert(v, f"{kind}: {k}")) for k, v in value.items()
        )
    else:
        if "id" not in obj:
            raise line.bad(
                None,
                f"a move needs the id of its servo (or {kind} as an object of "
                'IDs, like {"3": ...})',
            )
        targets = ((line.ident(obj["id"]), convert(value, kind)),)
    over = line.seconds(obj["over"], "over") if "over" in obj else 0.0
    return Move(targets, over, line.where)


def read_script(path: str | os.PathLike[str], ids: Iterable[int], model: Model) -> list[Step]:
    """Every step of a script file; raises FileProblem naming the line of the first bad one."""
    raw = read_bytes(path)
    shown = shown_path(path)
    ids = frozenset(ids)
    steps: list[Step] = []
    for n, data in enumerate(raw.split(b"\n"), start=1):
        try:
            text = data.decode("utf-8")
        except UnicodeDecodeError:
            raise FileProblem(shown, f"line {n}", "not UTF-8 text") from None
        step = parse_step(text, shown, f"line {n}", ids, model)
        if step is not None:
            steps.append(step)
    if not steps:
        raise FileProblem(shown, None, "the script holds no steps")
    return steps


# -- running ----------------------------------------------------------------------------------


class Hand:
    """Runs steps against the servos, one after another, as the emulator's clock goes on
    (``tick``, with the emulator's lock held). ``say`` gets each ``say`` text and, once a
    finished script is done, that; ``warn`` each move a servo's torque refused."""

    def __init__(
        self,
        steps: Iterable[Step] = (),
        *,
        name: str = "hand",
        more: bool = False,
        say: Callable[[str], None] = print,
        warn: Callable[[str], None] = print,
    ) -> None:
        self.name = name
        self._steps: deque[Step] = deque(steps)
        self.more = more  # steps may still come (a console): no end to announce
        self.say, self.warn = say, warn
        self.refused = 0  # moves a servo held against, its torque on
        self.done = False
        self._step: Step | None = None
        self._began = 0.0
        self._from: dict[int, float] = {}
        self._reads = 0  # the servo's position replies when a wait for a read began
        self._held: set[int] = set()

    def add(self, step: Step) -> None:
        self._steps.append(step)  # one append: safe from the console's thread

    def tick(self, now: float, servos: Mapping[int, Servo]) -> None:
        while True:
            if self._step is None:
                if not self._steps:
                    if not self.more and not self.done:
                        self.done = True
                        held = (
                            f" ({self.refused} move(s) met a servo's torque)"
                            if self.refused
                            else ""
                        )
                        self.say(f"{self.name}: done{held}")
                    return
                self._begin(self._steps.popleft(), now, servos)
            if not self._advance(now, servos):
                return
            self._step = None

    def _begin(self, step: Step, now: float, servos: Mapping[int, Servo]) -> None:
        self._step, self._began = step, now
        self._held = set()
        if isinstance(step, Move):
            self._from = {i: servos[i].position for i, _ in step.targets}
        elif isinstance(step, Wait) and step.ident is not None:
            self._reads = servos[step.ident].position_reads

    def _advance(self, now: float, servos: Mapping[int, Servo]) -> bool:
        """The step carried on to ``now``; whether it is over."""
        step = self._step
        if isinstance(step, Say):
            self.say(f"{self.name}: {step.text}")
            return True
        if isinstance(step, Wait):
            if step.seconds is not None:
                return now - self._began >= step.seconds
            chosen = list(servos.values()) if step.ident is None else [servos[step.ident]]
            if step.event == "torque-off":
                return not any(s.torque for s in chosen)
            return chosen[0].position_reads - self._reads >= step.reads
        assert isinstance(step, Move)
        part = 1.0 if step.over <= 0 else min(1.0, (now - self._began) / step.over)
        for ident, target in step.targets:
            servo, start = servos[ident], self._from[ident]
            speed = (target - start) / step.over if part < 1.0 else 0.0
            gave = servo.move_by_hand(start + (target - start) * part, speed)
            if not gave and ident not in self._held:
                self._held.add(ident)
                self.refused += 1
                self.warn(
                    f"{self.name}: {step.where}: servo {ident} holds against the hand: its "
                    "torque is on"
                )
        if part < 1.0:
            return False
        for ident, _ in step.targets:
            servos[ident].let_go()
        return True


def console(hand: Hand, ids: Iterable[int], model: Model, stream: IO[str] | None = None) -> None:
    """Steps typed on ``stream`` (standard input) go to ``hand`` as they come, from a thread of
    their own; a bad line is said (``hand: -: line N: ...``) and skipped."""
    ids = frozenset(ids)
    source = sys.stdin if stream is None else stream

    def read() -> None:
        for n, text in enumerate(source, start=1):
            try:
                step = parse_step(text, "-", f"line {n}", ids, model)
            except FileProblem as e:
                hand.warn(f"{hand.name}: {e}")
                continue
            if step is not None:
                hand.add(step)

    threading.Thread(target=read, name="hand-console", daemon=True).start()
