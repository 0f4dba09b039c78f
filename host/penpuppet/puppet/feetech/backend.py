"""The puppet back-end over a Feetech bus: goals by SYNC_WRITE, the servos' own limits set from
the calibration, a heartbeat that finds a lost bus, and the servos' error bits reported."""

from __future__ import annotations

import termios
import time
from collections import deque
from collections.abc import Callable, Iterable, Mapping, Sequence

import numpy as np

from penpuppet.puppet.errors import OutputError, OutputLost
from penpuppet.puppet.feetech.bus import FeetechBus
from penpuppet.puppet.feetech.protocol import BROADCAST, SAFE_STATE_BITS, error_names
from penpuppet.puppet.model import Channel
from penpuppet.puppet.safety import SOFT_START

ACCEL_UNIT = 100.0  # steps/s^2 per unit of the acceleration register
HEARTBEAT_S = 0.015  # a servo asked where it is this often (at most once a frame)
FOLLOW_S = 0.1  # a servo's read-back is compared with its goals of this long (it follows them)
LOST_S = 0.08  # no servo answering this long: the bus is lost (found within 100 ms: a heartbeat
#                each 15 ms; 80 ms leaves a busy host room, a real bus answers in 1 ms)


class FeetechBackend:
    """The puppet back-end: goal positions by SYNC_WRITE, present positions read back.
    Stopping turns every servo's torque off (one broadcast packet).

    With the puppet's ``channels`` it also keeps the servos themselves inside the calibration:
    each servo's own acceleration register holds the calibrated acceleration and its goal-speed
    register the calibrated speed (so a goal can never be chased faster), and a servo found
    outside its range at the start is brought to the range's nearest edge at the soft-start
    speed before anything else moves; one that does not get there refuses the start. Read-back
    further than ``margin`` steps from every goal of the last ``FOLLOW_S`` (stalled, blocked,
    moved by hand) is reported: a servo following a moving goal is that long behind it.

    Every frame after the goals one servo (each in turn) is asked for its position: the bus
    answering nobody for ``LOST_S`` is a lost output. The error byte of every status packet is
    kept: new error bits are reported once, by name, and a servo reporting overheat, overload or
    over-current is put in its safe state (its torque off, no more goals) until the next start,
    while the others play on.
    """

    name = "feetech"
    can_read = True
    present_is_hint = False
    unit = 1.0  # whole steps

    def __init__(
        self,
        bus: FeetechBus,
        ids: Iterable[int],
        channels: Sequence[Channel] | None = None,
        *,
        soft_start: float = SOFT_START,
        margin: float | None = None,
        clock: Callable[[], float] = time.monotonic,
    ) -> None:
        self.bus = bus
        self.clock = clock
        self._heard = 0.0  # when a servo last answered
        self._asked = -1e9  # when the last heartbeat was asked
        self._turn = 0  # whose turn it is to answer the heartbeat
        self.reported_errors: dict[int, int] = {}  # id -> the error bits last reported
        self.safe_state: dict[int, str] = {}  # id -> why it was put in its safe state
        self.ids = [int(i) for i in ids]
        self._top = bus.model.resolution - 1
        self.channels = list(channels) if channels is not None else None
        if self.channels is not None and [c.address for c in self.channels] != self.ids:
            raise ValueError("the channels' addresses must be the servo IDs, in order")
        self.soft_start = soft_start
        self._lo: np.ndarray | float = 0
        self._hi: np.ndarray | float = self._top
        if self.channels is not None:
            self._lo = np.ceil([c.minimum for c in self.channels])
            self._hi = np.floor([c.maximum for c in self.channels])
        self.margin = bus.model.resolution / 50 if margin is None else margin
        self.goals: np.ndarray | None = None  # the last goals sent
        self._recent: deque[tuple[float, np.ndarray]] = deque()  # (when, goals) of FOLLOW_S
        self.events: list[str] = []  # one line each, for the output loop to report
        self.disagreeing: dict[int, tuple[int, int]] = {}  # id -> (present, goal)
        self.last_telemetry: dict[int, dict[str, float]] = {}  # id -> what it reported last

    # -- the servo's own limits ------------------------------------------------------------------

    def _registers(self, speed_scale: float) -> tuple[list[int], list[int]]:
        """Per servo: the goal-speed and acceleration register values for the calibration."""
        assert self.channels is not None
        speeds = [max(1, min(0x7FFF, int(c.max_speed * speed_scale))) for c in self.channels]
        accels = [max(1, min(254, int(c.max_accel / ACCEL_UNIT))) for c in self.channels]
        return speeds, accels

    def _take_hold(self, here: np.ndarray) -> None:
        """Torque on where each servo is, or at the nearest edge of its range, softly (not for
        a servo in its safe state)."""
        live = [k for k, i in enumerate(self.ids) if i not in self.safe_state]
        ids = [self.ids[k] for k in live]
        if self.channels is None:  # no calibration known: hold exactly where it is
            if ids:
                goals = {self.ids[k]: int(here[k]) for k in live}
                self.bus.sync_write("goal_position", goals)
                self.bus.set_torque(ids, True)
            self.goals = here.copy()
            return
        lo, hi = np.asarray(self._lo), np.asarray(self._hi)
        goals = np.clip(np.rint(here), lo, hi)
        self.goals = goals
        if not ids:
            return
        speeds, accels = self._registers(self.soft_start)
        m = self.bus.model
        block = {  # acceleration, goal position, goal time (0), goal speed: addresses 41..47
            self.ids[k]: bytes([accels[k]])
            + m.encode(int(goals[k]), 2)
            + m.encode(0, 2)
            + m.encode(speeds[k], 2)
            for k in live
        }
        self.bus.sync_write_block(m.address("acceleration"), block)
        self.bus.set_torque(ids, True)
        outside = [k for k in live if not lo[k] <= here[k] <= hi[k]]
        if outside:
            self._come_into_range(outside, here, goals, speeds)
        full, _ = self._registers(1.0)
        self.bus.sync_write("goal_speed", {self.ids[k]: full[k] for k in live})

    def _come_into_range(
        self, outside: list[int], here: np.ndarray, goals: np.ndarray, speeds: list[int]
    ) -> None:
        """Wait while the servos outside their range move in at the soft-start speed."""
        assert self.channels is not None
        longest = max(abs(here[k] - goals[k]) / speeds[k] for k in outside)
        deadline = time.monotonic() + 1.5 * longest + 0.5
        now = here
        while True:
            time.sleep(0.01)
            now = self.read_present()
            late = [k for k in outside if abs(now[k] - goals[k]) > self.margin / 4]
            if not late or time.monotonic() > deadline:
                break
        if late:
            self.bus.set_torque(self.ids, False)
            problems = "; ".join(
                f"servo {self.ids[k]} is at {here[k]:.0f}, outside its range "
                f"{self.channels[k].minimum:.0f}..{self.channels[k].maximum:.0f}, and did not "
                f"come into range (it stopped at {now[k]:.0f})"
                for k in late
            )
            raise OutputError(
                f"{self.bus.port_name}: {problems}: blocked? Torque is off: move it into its "
                "range by hand and start again"
            )
        for k in outside:
            self.events.append(
                f"servo {self.ids[k]} was at {here[k]:.0f}, outside its range "
                f"{self.channels[k].minimum:.0f}..{self.channels[k].maximum:.0f}: brought to "
                f"{goals[k]:.0f} at {speeds[k]} steps/s"
            )

    # -- the back-end ----------------------------------------------------------------------------

    def open(self) -> None:
        """Connect, check every servo, and take hold where each servo is: torque on alone
        would drive each servo to whatever goal it last stored, at full speed."""
        self.bus.open()
        try:
            self.bus.check(self.ids)
            self._check_errors()
            self._take_hold(self.read_present())
        except Exception:
            self.bus.close()
            raise
        self._heard = self.clock()

    def read_present(self) -> np.ndarray:
        try:
            got = self.bus.read_positions(self.ids)
        except OutputError:  # one bad reply spoils a sync read: ask each servo on its own
            got = {i: self.bus.read_position(i) for i in self.ids}
        return np.array([float(got[i]) for i in self.ids])

    def write(self, units: np.ndarray) -> None:
        goals = np.clip(np.rint(units), self._lo, self._hi)  # whole steps, inside the range
        send = {
            i: g
            for i, g in zip(self.ids, goals.astype(int).tolist(), strict=True)
            if i not in self.safe_state
        }
        try:
            if send:
                self.bus.sync_write("goal_position", send)
        except (OutputError, OSError, termios.error) as e:  # nothing goes out: the adapter is gone
            raise OutputLost(f"{self.bus.port_name}: cannot send ({e})") from None
        if self.goals is not None:
            for k, i in enumerate(self.ids):
                if i in self.safe_state:
                    goals[k] = self.goals[k]  # what it was last sent
        self.goals = goals
        self._recent.append((self.clock(), goals.copy()))
        while self._recent and self._recent[0][0] < self._recent[-1][0] - FOLLOW_S:
            self._recent.popleft()

    def after_write(self) -> None:
        """What follows the goals, once they are out: the heartbeat (which waits for its
        answer) and the servos' error bits."""
        self._heartbeat()
        self._check_errors()

    def _heartbeat(self) -> None:
        """Every HEARTBEAT_S, ask the next servo (two, if the first is silent) where it is;
        nobody answering for LOST_S means the bus is gone (power, a wire, the adapter)."""
        now = self.clock()
        asking = now - self._asked >= HEARTBEAT_S - 1e-9
        if asking:
            self._asked = now
        for _ in range((2 if len(self.ids) > 1 else 1) if asking else 0):
            ident = self.ids[self._turn % len(self.ids)]
            self._turn += 1
            late = self.bus.late
            try:
                answer = self.bus.heartbeat(ident)
            except (OSError, termios.error) as e:
                raise OutputLost(f"{self.bus.port_name}: cannot send ({e})") from None
            if answer is not None or self.bus.late > late:  # a late reply: slow, not silent
                self._heard = now
                return
        if now - self._heard >= LOST_S - 1e-9:
            raise OutputLost(
                f"{self.bus.port_name}: no servo answers (silent for "
                f"{1000 * (now - self._heard):.0f} ms: power, a wire, the adapter?)"
            )

    def _check_errors(self) -> None:
        """Report error bits as they appear or clear, once; put a servo in its safe state when
        its bits say it is overheating or overloaded."""
        for ident in self.ids:
            bits = self.bus.errors.get(ident, 0)
            last = self.reported_errors.get(ident, 0)
            if bits == last:
                continue
            self.reported_errors[ident] = bits
            names = ", ".join(error_names(bits))
            if bits & ~last & SAFE_STATE_BITS and ident not in self.safe_state:
                self.safe_state[ident] = names
                self._torque_off(ident)
                self.events.append(
                    f"servo {ident} reports {names}: put in its safe state (torque off)"
                )
            elif bits & ~last:
                self.events.append(f"servo {ident} reports {names}")
            elif not bits:
                stays = (
                    "; it stays in its safe state until the next start"
                    if ident in self.safe_state
                    else ""
                )
                self.events.append(
                    f"servo {ident} reports no error now "
                    f"(was {', '.join(error_names(last))}){stays}"
                )

    def _torque_off(self, ident: int) -> None:
        try:
            self.bus.write(ident, "torque_enable", 0)
        except OutputError:  # its reply lost: once more, not waiting for one
            self.bus.write_unanswered(ident, "torque_enable", 0)

    def telemetry(self) -> dict[int, dict[str, float]]:
        got = self.bus.telemetry(self.ids)
        self.last_telemetry = got
        self._heard = self.clock()
        self._check_errors()
        if self.goals is not None:
            self._compare(got)
        return got

    def _compare(self, got: Mapping[int, Mapping[str, float]]) -> None:
        """Report servos whose read-back is further than the margin from all their goals of
        the last FOLLOW_S (one still on its way to the newest is following, not stalled)."""
        assert self.goals is not None
        recent = np.array([g for _, g in self._recent]) if self._recent else self.goals[None]
        low, high = recent.min(axis=0), recent.max(axis=0)
        for k, (ident, goal) in enumerate(zip(self.ids, self.goals.tolist(), strict=True)):
            if ident not in got or ident in self.safe_state:
                continue
            present = int(got[ident]["position"])
            if present < low[k] - self.margin or present > high[k] + self.margin:
                if ident not in self.disagreeing:
                    self.events.append(
                        f"servo {ident} is at {present}, commanded {goal:.0f}: "
                        "stalled, blocked or moved by hand?"
                    )
                self.disagreeing[ident] = (present, int(goal))
            elif self.disagreeing.pop(ident, None) is not None:
                self.events.append(f"servo {ident} follows again ({present})")

    def faults(self) -> list[str]:
        """The servos reporting errors (by name) or in their safe state, and those whose
        read-back disagrees with their goal."""
        parts = []
        for i in self.ids:
            names = ", ".join(error_names(self.reported_errors.get(i, 0)))
            if i in self.safe_state:
                parts.append(f"servo {i}: {names or self.safe_state[i]} (safe state)")
            elif names:
                parts.append(f"servo {i}: {names}")
        parts += [
            f"servo {i} at {p} commanded {g}" for i, (p, g) in sorted(self.disagreeing.items())
        ]
        return parts

    def readings(self) -> list[str]:
        """The hottest servo and the lowest supply, from the last telemetry read."""
        got = self.last_telemetry.values()
        if not got:
            return []
        return [
            f"hottest {max(v['temperature'] for v in got):.0f} C",
            f"lowest {min(v['voltage'] for v in got):.1f} V",
        ]

    def stop(self) -> None:
        self.bus.write(BROADCAST, "torque_enable", 0)

    def close(self) -> None:
        self.bus.close()
