"""A Feetech bus through the official SDK (feetech-servo-sdk 1.x, module ``scservo_sdk``).

One bus abstraction in the manner of LeRobot's: open with a clear error, ping every servo and check
its model, read and write registers by name, one SYNC_WRITE of goal positions a frame, SYNC_READ
for telemetry (per servo on SCS, which has no SYNC_READ). The SDK sets the byte order for the whole
process, so one process drives one family (STS or SCS) at a time.
"""

from __future__ import annotations

import contextlib
import termios
import time
from collections.abc import Callable, Iterable, Iterator, Mapping, Sequence

import numpy as np

from penpuppet.puppet.errors import OutputError, OutputLost
from penpuppet.puppet.feetech.protocol import SAFE_STATE_BITS, error_names
from penpuppet.puppet.feetech.tables import (
    BY_NUMBER,
    SDK_BAUDS,
    STS3215,
    Model,
    from_sign_magnitude,
)
from penpuppet.puppet.model import Channel
from penpuppet.puppet.ports import parse_serial_spec
from penpuppet.puppet.safety import SOFT_START

BROADCAST = 0xFE
ACCEL_UNIT = 100.0  # steps/s^2 per unit of the acceleration register
HEARTBEAT_MS = 10.0  # a servo answers a READ within a millisecond; this long is no answer
HEARTBEAT_S = 0.015  # a servo asked where it is this often (at most once a frame)
LOST_S = 0.06  # no servo answering this long: the bus is lost (found within 100 ms)


def parse_spec(spec: str) -> tuple[str, int]:
    """``feetech:PORT[@BAUD]`` -> (port, baud); the baud one the SDK accepts."""
    port, baud = parse_serial_spec(spec, "feetech", 1_000_000)
    if baud not in SDK_BAUDS:
        raise ValueError(
            f"{spec!r}: Feetech buses run at one of {', '.join(map(str, SDK_BAUDS))} baud"
        )
    return port, baud


class FeetechBus:
    def __init__(
        self,
        port: str,
        baud: int = 1_000_000,
        model: Model = STS3215,
        retries: int = 2,
        reply_ms: float | None = None,
    ) -> None:
        """``reply_ms``: how long to wait for a reply beyond its bytes' time (None: the SDK's
        own 34 ms); a late reply seen before a retry doubles it, up to 50 ms."""
        self.port_name, self.baud, self.model, self.retries = port, baud, model, retries
        self.reply_ms = reply_ms
        self.late = 0  # replies that came after their wait was over
        self.port = None
        self.ph = None
        self.errors: dict[int, int] = {}  # id -> the error byte of its newest status packet

    def open(self) -> None:
        try:
            import scservo_sdk as sdk
        except ImportError:
            raise OutputError(
                "the feetech output needs feetech-servo-sdk 1.x (pip install 'feetech-servo-sdk<2')"
            ) from None
        self.sdk = sdk
        self.port = sdk.PortHandler(self.port_name)
        try:
            ok = self.port.openPort() and self.port.setBaudRate(self.baud)
        except Exception as e:
            raise OutputError(
                f"cannot open {self.port_name}: {e}; is the adapter plugged in? "
                "(ls /dev/serial/by-id lists the USB serial adapters)"
            ) from None
        if not ok:
            raise OutputError(f"cannot open {self.port_name} at {self.baud} baud")
        self.ph = sdk.PacketHandler(1 if self.model.big_endian else 0)
        if self.reply_ms is not None:
            port = self.port
            port.setPacketTimeout = lambda n: port.setPacketTimeoutMillis(
                self.reply_ms + n * port.tx_time_per_byte
            )

    def close(self) -> None:
        if self.port is not None and self.port.is_open:
            self.port.closePort()

    # -- registers -------------------------------------------------------------------------------

    def _words(self, result: int) -> str:
        """What an SDK result code means, in our words (the SDK's own text is for its authors)."""
        sdk = self.sdk
        return {
            sdk.COMM_RX_TIMEOUT: "no answer",
            sdk.COMM_RX_CORRUPT: "a garbled answer",
            sdk.COMM_RX_FAIL: "no answer",
            sdk.COMM_TX_FAIL: f"could not send on {self.port_name} (unplugged?)",
            sdk.COMM_TX_ERROR: "a malformed request",
            sdk.COMM_PORT_BUSY: f"{self.port_name} is busy",
            sdk.COMM_NOT_AVAILABLE: "not possible with this servo family",
        }.get(result, f"bus error {result}")

    def _check(self, what: str, ident: int, result: int, error: int) -> None:
        if result != self.sdk.COMM_SUCCESS:
            raise OutputError(f"servo {ident}: {what}: {self._words(result)}")
        self.errors[ident] = error

    @contextlib.contextmanager
    def _timeout(self, ms: float) -> Iterator[None]:
        """Replies waited for ``ms`` (plus their bytes' time) instead of the SDK's 34 ms."""
        port = self.port
        before = port.__dict__.get("setPacketTimeout")
        port.setPacketTimeout = lambda n: port.setPacketTimeoutMillis(
            ms + n * port.tx_time_per_byte
        )
        try:
            yield
        finally:
            if before is None:
                del port.setPacketTimeout
            else:
                port.setPacketTimeout = before

    def _flush(self) -> bool:
        """Drop whatever has come in unasked; whether anything had (a late reply)."""
        ser = getattr(self.port, "ser", None)
        if ser is None:
            return False
        late = ser.in_waiting > 0
        ser.reset_input_buffer()
        if late:
            self.late += 1
        return late

    def heartbeat(self, ident: int) -> int | None:
        """One quick READ of servo ``ident``'s present position (its error byte kept), or None
        if it does not answer at once."""
        self._flush()  # a late reply to an earlier one is not this one (but it counts)
        address, size = self.model.registers["present_position"]
        with self._timeout(HEARTBEAT_MS):
            data, result, error = self.ph.readTxRx(self.port, ident, address, size)
        if result != self.sdk.COMM_SUCCESS or len(data) != size:
            return None
        self.errors[ident] = error
        return self.model.decode(bytes(data)) & 0x7FFF

    def ping(self, ident: int) -> int | None:
        """The model number of servo ``ident``, or None if it does not answer. As the SDK's
        ``ping`` (a PING, then a READ of the model number), but each of the two with its own
        tries: a lost reply to the READ does not make an answering servo absent."""
        sdk = self.sdk
        for attempt in range(self.retries + 1):
            self._drain(attempt)
            packet = [0, 0, ident, 2, sdk.INST_PING, 0]  # the SDK adds the header and checksum
            try:
                _, result, error = self.ph.txRxPacket(self.port, packet)
            except IndexError:  # the SDK took a late reply for this one
                continue
            if result == sdk.COMM_SUCCESS:
                self.errors[ident] = error
                break
        else:
            return None
        address, size = self.model.registers["model_number"]
        for attempt in range(self.retries + 1):
            self._drain(attempt)
            try:
                data, result, error = self.ph.readTxRx(self.port, ident, address, size)
            except IndexError:
                continue
            if result == sdk.COMM_SUCCESS and len(data) == size:
                self.errors[ident] = error
                return sdk.SCS_MAKEWORD(data[0], data[1])  # as the SDK reads it, either family
        return None

    def _drain(self, attempt: int) -> None:
        """Before a retry: a late reply to the last try must not be taken for this one's."""
        if attempt and self.port is not None:
            time.sleep(0.002)
            if self._flush() and self.reply_ms is not None:  # the bus is slower than we waited
                self.reply_ms = min(2 * self.reply_ms, 50.0)

    def check(self, ids: Iterable[int]) -> None:
        """Every servo answers and is the model the puppet expects; else one error naming all.
        A bus where the first two servos asked do not answer is silent: no need to ask on."""
        problems: list[str] = []
        answered = 0
        for ident in ids:
            number = self.ping(ident)
            if number is None:
                problems.append(f"servo {ident} does not answer")
                if not answered and len(problems) == 2:
                    raise OutputError(
                        f"{self.port_name}: no servo answers ({problems[0]}, nor the next): "
                        f"powered, wired, at {self.baud} baud?"
                    )
                continue
            answered += 1
            if number != self.model.number:
                found = BY_NUMBER.get(number)
                swapped = BY_NUMBER.get(((number & 0xFF) << 8) | (number >> 8))
                if found:
                    what = f"{found.name} (model {number})"
                elif swapped:  # the other family's byte order: its model number reads swapped
                    what = f"{swapped.name} (model {swapped.number}, read as {number})"
                else:
                    what = f"an unknown model ({number})"
                problems.append(
                    f"servo {ident} is {what}, the puppet expects "
                    f"{self.model.name} ({self.model.number})"
                )
        if problems:
            raise OutputError(
                f"{self.port_name}: "
                + "; ".join(problems)
                + " (penpuppet scan feetech:PORT lists the bus)"
            )

    def read(self, ident: int, name: str) -> int:
        address, size = self.model.registers[name]
        fn = {1: self.ph.read1ByteTxRx, 2: self.ph.read2ByteTxRx}[size]
        for attempt in range(self.retries + 1):
            self._drain(attempt)
            value, result, error = fn(self.port, ident, address)
            if result == self.sdk.COMM_SUCCESS or attempt == self.retries:
                self._check(f"reading {name}", ident, result, error)
                return value
        raise AssertionError("unreachable")

    def write(self, ident: int, name: str, value: int) -> None:
        address, size = self.model.registers[name]
        if ident == BROADCAST:
            fn = {1: self.ph.write1ByteTxOnly, 2: self.ph.write2ByteTxOnly}[size]
            result = fn(self.port, ident, address, value)
            self._check(f"writing {name}", ident, result, 0)
            return
        fn = {1: self.ph.write1ByteTxRx, 2: self.ph.write2ByteTxRx}[size]
        for attempt in range(self.retries + 1):
            self._drain(attempt)
            result, error = fn(self.port, ident, address, value)
            if result == self.sdk.COMM_SUCCESS or attempt == self.retries:
                self._check(f"writing {name}", ident, result, error)
                return

    def sync_write(self, name: str, values: Mapping[int, int]) -> None:
        address, size = self.model.registers[name]
        group = self.sdk.GroupSyncWrite(self.port, self.ph, address, size)
        for ident, value in values.items():
            data = (
                [self.sdk.SCS_LOBYTE(value), self.sdk.SCS_HIBYTE(value)] if size == 2 else [value]
            )
            group.addParam(ident, data)
        result = group.txPacket()
        if result != self.sdk.COMM_SUCCESS:
            raise OutputError(f"{self.port_name}: sync write of {name}: {self._words(result)}")

    def sync_write_block(self, address: int, blocks: Mapping[int, bytes]) -> None:
        """One SYNC_WRITE of a block of registers from ``address`` (the same length each)."""
        size = len(next(iter(blocks.values())))
        group = self.sdk.GroupSyncWrite(self.port, self.ph, address, size)
        for ident, data in blocks.items():
            group.addParam(ident, list(data))
        result = group.txPacket()
        if result != self.sdk.COMM_SUCCESS:
            raise OutputError(f"{self.port_name}: sync write at {address}: {self._words(result)}")

    def sync_read(self, name: str, ids: Iterable[int]) -> dict[int, int]:
        address, size = self.model.registers[name]
        ids = list(ids)
        if not self.model.sync_read:
            return {i: self.read(i, name) for i in ids}
        for attempt in range(self.retries + 1):
            self._drain(attempt)
            result, blocks = self._sync_read(address, size, ids)
            if result == self.sdk.COMM_SUCCESS:
                return {i: self.model.decode(b) for i, b in blocks.items()}
            if attempt == self.retries:
                raise OutputError(f"{self.port_name}: sync read of {name}: {self._words(result)}")
        raise AssertionError("unreachable")

    def _sync_read(self, address: int, size: int, ids: list[int]) -> tuple[int, dict[int, bytes]]:
        """One SYNC_READ, as the SDK's GroupSyncRead does it (its request, then each servo's
        reply in turn), keeping what GroupSyncRead drops: each reply's error byte."""
        result = self.ph.syncReadTx(self.port, address, size, ids, len(ids))
        blocks: dict[int, bytes] = {}
        for ident in ids if result == self.sdk.COMM_SUCCESS else ():
            data, result, error = self.ph.readRx(self.port, ident, size)
            if result != self.sdk.COMM_SUCCESS:
                break
            if len(data) != size:
                result = self.sdk.COMM_RX_CORRUPT
                break
            self.errors[ident] = error
            blocks[ident] = bytes(data)
        return result, blocks

    def telemetry(self, ids: Iterable[int]) -> dict[int, dict[str, float]]:
        """Position, speed, load, voltage and temperature of each servo: one 8-byte block from
        address 56 (one SYNC_READ on STS, a READ per servo on SCS)."""
        ids = list(ids)
        blocks: dict[int, bytes] = {}
        if self.model.sync_read:
            result, blocks = self._sync_read(56, 8, ids)
            if result != self.sdk.COMM_SUCCESS:
                raise OutputError(f"{self.port_name}: telemetry: {self._words(result)}")
        else:
            for ident in ids:
                data, result, error = self.ph.readTxRx(self.port, ident, 56, 8)
                self._check("reading telemetry", ident, result, error)
                blocks[ident] = bytes(data)
        return {i: self._decode_telemetry(b) for i, b in blocks.items()}

    def status(self, ident: int) -> dict[str, float]:
        """One servo's telemetry (as ``telemetry``), by one READ with retries."""
        for attempt in range(self.retries + 1):
            self._drain(attempt)
            data, result, error = self.ph.readTxRx(self.port, ident, 56, 8)
            if result == self.sdk.COMM_SUCCESS and len(data) == 8:
                self.errors[ident] = error
                return self._decode_telemetry(bytes(data))
        self._check("reading its status", ident, result, error)
        raise OutputError(f"servo {ident}: reading its status: a garbled answer")

    def _decode_telemetry(self, b: bytes) -> dict[str, float]:
        m = self.model
        return {
            "position": m.decode(b[0:2]) & 0x7FFF,
            "speed": float(from_sign_magnitude(m.decode(b[2:4]))),
            "load": float(from_sign_magnitude(m.decode(b[4:6]), 10)),
            "voltage": b[6] / 10.0,
            "temperature": float(b[7]),
        }

    def set_torque(self, ids: Iterable[int], on: bool) -> None:
        for ident in ids:
            self.write(ident, "torque_enable", int(on))

    def write_limits(self, ident: int, low: int, high: int) -> None:
        """The angle limits into the servo's EEPROM (unlocked for the write), so it clamps too."""
        self.write(ident, "lock", 0)
        self.write(ident, "min_angle_limit", low)
        self.write(ident, "max_angle_limit", high)
        self.write(ident, "lock", 1)


class FeetechBackend:
    """The puppet back-end: goal positions by SYNC_WRITE, present positions read back.
    Stopping turns every servo's torque off (one broadcast packet).

    With the puppet's ``channels`` it also keeps the servos themselves inside the calibration:
    each servo's own acceleration register holds the calibrated acceleration and its goal-speed
    register the calibrated speed (so a goal can never be chased faster), and a servo found
    outside its range at the start is brought to the range's nearest edge at the soft-start
    speed before anything else moves; one that does not get there refuses the start. Read-back
    further than ``margin`` steps from the goal (stalled, blocked, moved by hand) is reported.

    Every frame after the goals one servo (each in turn) is asked for its position: the bus
    answering nobody for ``LOST_S`` is a lost output. The error byte of every status packet is
    kept: new error bits are reported once, by name, and a servo reporting overheat, overload or
    over-current is put in its safe state (its torque off, no more goals) until the next start,
    while the others play on.
    """

    name = "feetech"
    can_read = True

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
        self.events: list[str] = []  # one line each, for the output loop to report
        self.disagreeing: dict[int, tuple[int, int]] = {}  # id -> (present, goal)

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
            got = self.bus.sync_read("present_position", self.ids)
        except OutputError:  # one bad reply spoils a sync read: ask each servo on its own
            got = {i: self.bus.read(i, "present_position") for i in self.ids}
        return np.array([float(got[i] & 0x7FFF) for i in self.ids])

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
            address, _ = self.bus.model.registers["torque_enable"]
            self.bus.ph.write1ByteTxOnly(self.bus.port, ident, address, 0)

    def telemetry(self) -> dict[int, dict[str, float]]:
        got = self.bus.telemetry(self.ids)
        self._heard = self.clock()
        self._check_errors()
        if self.goals is not None:
            self._compare(got)
        return got

    def _compare(self, got: Mapping[int, Mapping[str, float]]) -> None:
        """Report servos whose read-back is further than the margin from their goal."""
        assert self.goals is not None
        for ident, goal in zip(self.ids, self.goals.tolist(), strict=True):
            if ident not in got or ident in self.safe_state:
                continue
            present = int(got[ident]["position"])
            if abs(present - goal) > self.margin:
                if ident not in self.disagreeing:
                    self.events.append(
                        f"servo {ident} is at {present}, commanded {goal:.0f}: "
                        "stalled, blocked or moved by hand?"
                    )
                self.disagreeing[ident] = (present, int(goal))
            elif self.disagreeing.pop(ident, None) is not None:
                self.events.append(f"servo {ident} follows again ({present})")

    def note(self) -> str:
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
        return ", ".join(parts)

    def stop(self) -> None:
        self.bus.write(BROADCAST, "torque_enable", 0)

    def close(self) -> None:
        self.bus.close()
