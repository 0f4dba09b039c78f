"""An emulated Feetech bus on a pseudo-terminal, for tests and for rehearsing without servos.

Each servo is a stateful control table (EEPROM and RAM areas, Lock guarding the EEPROM, torque
enable, angle limits that clamp goals, status return level, return delay, error bits) whose
present position moves toward its goal at the commanded speed (or, on SCS, in the commanded time)
and acceleration. The bus answers PING, READ, WRITE, REG_WRITE, ACTION, SYNC_READ (STS), SYNC_WRITE
and RESET, with broadcast, byte-exact to the protocol; packets with a bad checksum are ignored as a
servo ignores them; nothing is echoed. The emulator keeps its own slave end open, so clients may
close and reopen the port (the SDK does on every baud change).

Faults (``--faults``): ``drop=P`` drops a reply with probability P, ``corrupt=P`` flips a bit in
one, ``garbage=P`` sends stray bytes before one, ``silent=ID[+ID...]`` makes servos go quiet,
``error=ID:BITS`` sets a servo's error bits, ``stuck=ID[+ID...]`` blocks servos' horns (they
hold but cannot move), ``seed=N`` fixes the randomness. ``time_scale`` runs the servos' motion
faster than the clock (for tests); ``record=True`` keeps every instruction packet received in
``log`` (what was really sent, for checking it).

A hand (``hand``, ``penpuppet sim feetech --hand FILE``: ``hand.py``) moves servos as a script
says: a horn whose torque is off follows it, one whose torque is on holds and reads the load.
"""

from __future__ import annotations

import contextlib
import os
import random
import select
import termios
import threading
import time
import tty
from collections.abc import Iterable, Mapping
from dataclasses import dataclass, field
from typing import Protocol

from penpuppet.puppet.feetech import protocol as p
from penpuppet.puppet.feetech.tables import EEPROM_END, MODELS, Model, magnitude, sign_magnitude


@dataclass
class Faults:
    drop: float = 0.0
    corrupt: float = 0.0
    garbage: float = 0.0
    silent: set[int] = field(default_factory=set)
    stuck: set[int] = field(default_factory=set)
    errors: dict[int, int] = field(default_factory=dict)
    seed: int | None = None

    @classmethod
    def parse(cls, spec: str | None) -> Faults:
        f = cls()
        for item in filter(None, (spec or "").split(",")):
            key, _, value = item.partition("=")
            try:
                if key in ("drop", "corrupt", "garbage"):
                    v = float(value)
                    if not 0.0 <= v <= 1.0:
                        raise ValueError
                    setattr(f, key, v)
                elif key in ("silent", "stuck"):
                    setattr(f, key, {int(v) for v in value.split("+")})
                elif key == "error":
                    ident, bits = value.split(":")
                    f.errors[int(ident)] = int(bits, 0) & 0x7F
                elif key == "seed":
                    f.seed = int(value)
                else:
                    raise KeyError
            except KeyError:
                raise ValueError(
                    f"unknown fault {key!r} (drop, corrupt, garbage, silent, stuck, error, seed)"
                ) from None
            except ValueError:
                raise ValueError(f"fault {item!r}: bad value") from None
        return f


class Servo:
    def __init__(self, ident: int, model: Model) -> None:
        self.model = model
        self.regs = bytearray(256)
        m = model
        self._set("firmware_major", 3)
        self._set("firmware_minor", 10)
        self._set("model_number", m.number)
        self._set("id", ident)
        self._set("return_delay", 0)
        self._set("status_return_level", 2)
        self._set("min_angle_limit", 0)
        self._set("max_angle_limit", m.resolution - 1)
        self._set("max_temperature", 70)
        self._set("lock", 1)
        self._set("present_voltage", 120)  # 12.0 V
        self._set("present_temperature", 31)
        self.position = float(m.centre)
        self.speed = 0.0
        self.hand_speed = 0.0  # steps a second a hand turns the horn at (torque off)
        self.load = 0  # -1000..1000: a hand pushing against the torque (per mille, signed)
        # replies that held the present position, each to a request read after the one
        # before was sent (a hand holding still until it is read waits on these: hand.py)
        self.position_reads = 0
        self.position_replied = -1  # the batch of requests the last one answered
        self._set("goal_position", m.centre)
        self._sync_present()
        self.pending: tuple[int, bytes] | None = None  # a REG_WRITE waiting for ACTION

    @property
    def ident(self) -> int:
        return self.regs[5]

    def _set(self, name: str, value: int) -> None:
        a, n = self.model.registers[name]
        self.regs[a : a + n] = self.model.encode(value, n)

    def get(self, name: str) -> int:
        a, n = self.model.registers[name]
        return self.model.decode(bytes(self.regs[a : a + n]))

    def _sync_present(self) -> None:
        self._set("present_position", magnitude(round(self.position)))
        raw_speed = magnitude(round(abs(self.speed)))
        self._set("present_speed", raw_speed | (0x8000 if self.speed < 0 else 0))  # sign bit 15
        self._set("present_load", sign_magnitude(self.load, 10))
        self.regs[self.model.address("moving")] = 1 if abs(self.speed) > 0.5 else 0

    def write(self, address: int, data: bytes) -> None:
        locked = self.regs[self.model.lock_address] != 0
        for i, value in enumerate(data):
            a = address + i
            if a >= 256 or a in range(0, 5):  # firmware and model are read-only
                continue
            if a < EEPROM_END and locked:
                continue  # EEPROM only takes with Lock 0
            if 56 <= a < 70:  # present values are read-only
                continue
            self.regs[a] = value
        if address <= self.model.address("goal_position") + 1 < address + len(data):
            self._clamp_goal()

    def _clamp_goal(self) -> None:
        lo, hi = self.get("min_angle_limit"), self.get("max_angle_limit")
        goal = magnitude(self.get("goal_position"))
        if lo or hi:  # both zero: no limits (wheel mode)
            goal = min(max(goal, lo), hi)
        self._set("goal_position", goal)

    def read(self, address: int, length: int) -> bytes:
        self._sync_present()
        return bytes(self.regs[address : address + length])

    def step(self, dt: float) -> None:
        """Move toward the goal for ``dt`` seconds (with the torque off, only a hand moves it)."""
        if not self.regs[self.model.address("torque_enable")]:
            self.speed = self.hand_speed
            self._sync_present()
            return
        goal = float(magnitude(self.get("goal_position")))
        err = goal - self.position
        if abs(err) < 1e-9:
            self.speed = 0.0
            self._sync_present()
            return
        goal_time = self.get("goal_time")
        vmax = float(magnitude(self.get("goal_speed"))) or self.model.max_speed
        if self.model.big_endian and goal_time:  # SCS: reach the goal in goal_time ms
            vmax = max(
                vmax if self.get("goal_speed") else 0.0, abs(err) / max(goal_time / 1000.0, dt)
            )
        accel = self.regs[self.model.address("acceleration")] * 100.0  # steps/s^2; 0: at once
        want = max(-vmax, min(vmax, err / dt))
        if accel > 0:
            want = max(self.speed - accel * dt, min(self.speed + accel * dt, want))
        move = want * dt
        if abs(move) >= abs(err):
            self.position, self.speed = goal, 0.0
        else:
            self.position += move
            self.speed = want
        self._sync_present()

    @property
    def torque(self) -> bool:
        return bool(self.regs[self.model.address("torque_enable")])

    def move_by_hand(self, position: float, speed: float = 0.0) -> bool:
        """Someone turns the horn toward ``position`` at ``speed`` steps a second; whether it
        gave. With the torque on it holds, and its load reads the push (full torque, signed as
        the push)."""
        if self.torque:
            self.load = (
                0 if position == self.position else 1000 if position > self.position else -1000
            )
            self._sync_present()
            return position == self.position  # a hand where the horn is has nothing to push
        self.position = float(min(max(position, 0), self.model.resolution - 1))
        self.hand_speed, self.load = speed, 0
        self.speed = speed
        self._sync_present()
        return True

    def let_go(self) -> None:
        """The hand stops turning or pushing: the horn rests where it is."""
        self.hand_speed, self.load = 0.0, 0
        if not self.torque:
            self.speed = 0.0
        self._sync_present()

    def factory_reset(self) -> None:
        keep = self.ident
        # a new servo's state, in place (the bus holds this object); mypy refuses __init__ on an
        # instance as unsound in general
        self.__init__(keep, self.model)  # type: ignore[misc]


class Mover(Protocol):
    """What moves the servos from outside, as time goes on (a hand: ``hand.Hand``)."""

    def tick(self, now: float, servos: Mapping[int, Servo]) -> None: ...


class FeetechEmulator:
    """Servos on one bus behind a pseudo-terminal; ``start()`` runs it in a thread."""

    def __init__(
        self,
        ids: Iterable[int],
        model: str = "sts3215",
        faults: Faults | None = None,
        step_s: float = 0.002,
        time_scale: float = 1.0,
        record: bool = False,
        hand: Mover | None = None,
    ) -> None:
        if model not in MODELS:
            raise ValueError(f"unknown model {model!r} ({', '.join(MODELS)})")
        self.model = MODELS[model]
        self.servos = {i: Servo(i, self.model) for i in ids}
        self.faults = faults or Faults()
        self._rngs: dict[int, random.Random] = {}  # one stream a servo (see _rng)
        self.step_s = step_s
        self.time_scale = time_scale
        self.hand = hand
        self.elapsed = 0.0  # seconds the servos have lived (scaled as their motion)
        self.log: list[p.Packet] | None = [] if record else None
        self.parser = p.Parser()
        self.master, self.slave = os.openpty()
        tty.setraw(self.slave)  # no echo, no line discipline: bytes as they are
        attrs = termios.tcgetattr(self.slave)
        attrs[3] &= ~termios.ECHO
        termios.tcsetattr(self.slave, termios.TCSANOW, attrs)
        self.path = os.ttyname(self.slave)
        self.received = 0
        self._batch = 0  # reads from the pty so far: which requests came after which replies
        self.replies = 0
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None
        self._lock = threading.Lock()

    # -- life cycle -------------------------------------------------------------------------------

    def start(self) -> FeetechEmulator:
        self._thread = threading.Thread(target=self.run, name="feetech-emulator", daemon=True)
        self._thread.start()
        return self

    def stop(self) -> None:
        self._stop.set()
        if self._thread is not None:
            self._thread.join(timeout=2)
        for fd in (self.master, self.slave):
            with contextlib.suppress(OSError):
                os.close(fd)

    def __enter__(self) -> FeetechEmulator:
        return self.start()

    def __exit__(self, *exc: object) -> None:
        self.stop()

    def run(self) -> None:
        last = time.monotonic()
        while not self._stop.is_set():
            ready, _, _ = select.select([self.master], [], [], self.step_s)
            now = time.monotonic()
            with self._lock:
                dt = (now - last) * self.time_scale
                self.elapsed += dt
                if self.hand is not None:  # first the hand, then what the servos do about it
                    self.hand.tick(self.elapsed, self.servos)
                for servo in self.servos.values():
                    if servo.ident not in self.faults.stuck:
                        servo.step(dt)
            last = now
            if ready:
                try:
                    data = os.read(self.master, 4096)
                except OSError:
                    continue
                self.received += len(data)
                self._batch += 1
                for packet in self.parser.feed(data):
                    with self._lock:
                        if self.log is not None:
                            self.log.append(packet)
                        self._handle(packet)

    # -- the protocol -----------------------------------------------------------------------------

    def _reply(
        self, servo: Servo, params: bytes = b"", *, ping: bool = False, read: bool = False
    ) -> bool:
        """Answer the host (as the servo's status return level and the faults let it);
        whether a reply went out."""
        if servo.ident in self.faults.silent:
            return False
        level = servo.get("status_return_level")
        if (level == 0 and not ping) or (level == 1 and not (ping or read)):
            return False
        rng = self._rng(servo.ident)
        if rng.random() < self.faults.drop:
            return False
        error = self.faults.errors.get(servo.ident, 0)
        out = bytearray(p.packet(servo.ident, error, params))
        if rng.random() < self.faults.corrupt:
            i = rng.randrange(2, len(out))
            out[i] ^= 1 << rng.randrange(8)
        if rng.random() < self.faults.garbage:
            out[:0] = bytes(rng.randrange(256) for _ in range(rng.randrange(1, 8)))
        delay = servo.get("return_delay") * 2e-6
        if delay:
            time.sleep(delay)
        os.write(self.master, bytes(out))
        self.replies += 1
        return True

    def _answer_read(self, servo: Servo, address: int, size: int) -> None:
        """A READ's (or one servo's part of a SYNC_READ's) reply. One that holds the present
        position counts as read if its request came in after the last such reply went out:
        a host that gave up waiting drops a late reply and asks again, and all the requests
        it sent meanwhile count once (the one it will take)."""
        at = self.model.address("present_position")
        if self._reply(servo, servo.read(address, size), read=True) and (
            address <= at and at + 2 <= address + size
        ):
            if self._batch > servo.position_replied:
                servo.position_reads += 1
            servo.position_replied = self._batch

    def _rng(self, ident: int) -> random.Random:
        """Each servo's faults from a stream of its own: with a seed, what happens to a servo's
        n-th reply does not depend on how the host talked to the others."""
        if ident not in self._rngs:
            seed = None if self.faults.seed is None else self.faults.seed * 1000 + ident
            self._rngs[ident] = random.Random(seed)
        return self._rngs[ident]

    def _targets(self, ident: int) -> list[Servo]:
        if ident == p.BROADCAST:
            return list(self.servos.values())
        servo = self._by_id(ident)
        return [servo] if servo else []

    def _by_id(self, ident: int) -> Servo | None:
        for servo in self.servos.values():
            if servo.ident == ident:
                return servo
        return None

    def _handle(self, pk: p.Packet) -> None:
        code, params, broadcast = pk.code, pk.params, pk.ident == p.BROADCAST
        if code == p.SYNC_WRITE and broadcast and len(params) >= 2:
            address, size = params[0], params[1]
            for k in range(2, len(params) - size, size + 1):
                servo = self._by_id(params[k])
                if servo:
                    servo.write(address, params[k + 1 : k + 1 + size])
            return
        if code == p.SYNC_READ and broadcast and len(params) >= 2:
            if not self.model.sync_read:
                return  # SCS servos do not know SYNC_READ
            address, size = params[0], params[1]
            for ident in params[2:]:
                servo = self._by_id(ident)
                if servo:
                    self._answer_read(servo, address, size)
            return
        for servo in self._targets(pk.ident):
            if code == p.PING:
                if not broadcast or len(self.servos) == 1:
                    self._reply(servo, ping=True)
            elif code == p.READ and len(params) == 2 and not broadcast:
                self._answer_read(servo, params[0], params[1])
            elif code == p.WRITE and params:
                servo.write(params[0], params[1:])
                if not broadcast:
                    self._reply(servo)
            elif code == p.REG_WRITE and params:
                servo.pending = (params[0], bytes(params[1:]))
                if not broadcast:
                    self._reply(servo)
            elif code == p.ACTION:
                if servo.pending:
                    servo.write(*servo.pending)
                    servo.pending = None
                if not broadcast:
                    self._reply(servo)
            elif code == p.RESET:
                servo.factory_reset()
                if not broadcast:
                    self._reply(servo)

    # -- for tests and rehearsals ----------------------------------------------------------------

    def servo(self, ident: int) -> Servo:
        servo = self._by_id(ident)
        if servo is None:
            raise KeyError(f"no servo {ident} on the emulated bus")
        return servo

    def move_by_hand(self, ident: int, position: float) -> bool:
        """Servo ``ident`` turned to ``position`` at once, and let go; whether it gave."""
        with self._lock:
            servo = self.servo(ident)
            gave = servo.move_by_hand(position)
            servo.let_go()
            return gave

    def goal(self, ident: int) -> int:
        with self._lock:
            return magnitude(self.servo(ident).get("goal_position"))

    def present(self, ident: int) -> int:
        with self._lock:
            return magnitude(self.servo(ident).get("present_position"))


def parse_ids(spec: str) -> list[int]:
    """``1-12`` or ``1,3,5`` or ``1-4,9``."""
    out: list[int] = []
    for part in spec.split(","):
        a, _, b = part.partition("-")
        try:
            lo, hi = int(a), int(b or a)
        except ValueError:
            raise ValueError(f"--ids {spec}: expected numbers like 1-12 or 1,3,5") from None
        if not 0 <= lo <= hi <= 253:
            raise ValueError(f"--ids {spec}: servo IDs run from 0 to 253")
        out.extend(range(lo, hi + 1))
    if len(set(out)) != len(out):
        raise ValueError(f"--ids {spec}: an ID is listed twice")
    return out
