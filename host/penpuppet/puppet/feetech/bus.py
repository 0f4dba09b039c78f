"""A Feetech bus through the official SDK (feetech-servo-sdk 1.x, module ``scservo_sdk``).

One bus abstraction in the manner of LeRobot's: open with a clear error, ping every servo and check
its model, read and write registers by name, one SYNC_WRITE of goal positions a frame, SYNC_READ
for telemetry (per servo on SCS, which has no SYNC_READ). The SDK sets the byte order for the whole
process, so one process drives one family (STS or SCS) at a time.
"""

from __future__ import annotations

import termios
import time
from collections.abc import Iterable, Mapping, Sequence

import numpy as np

from penpuppet.puppet.errors import OutputError, OutputLost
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
        self, port: str, baud: int = 1_000_000, model: Model = STS3215, retries: int = 2
    ) -> None:
        self.port_name, self.baud, self.model, self.retries = port, baud, model, retries
        self.port = None
        self.ph = None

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

    def ping(self, ident: int) -> int | None:
        """The model number of servo ``ident``, or None if it does not answer."""
        for attempt in range(self.retries + 1):
            self._drain(attempt)
            try:
                number, result, _ = self.ph.ping(self.port, ident)
            except IndexError:  # the SDK took a late reply for the model number's read
                continue
            if result == self.sdk.COMM_SUCCESS:
                return number
        return None

    def _drain(self, attempt: int) -> None:
        """Before a retry: a late reply to the last try must not be taken for this one's."""
        if attempt and self.port is not None and getattr(self.port, "ser", None) is not None:
            time.sleep(0.002)
            self.port.ser.reset_input_buffer()

    def check(self, ids: Iterable[int]) -> None:
        """Every servo answers and is the model the puppet expects; else one error naming all."""
        problems = []
        for ident in ids:
            number = self.ping(ident)
            if number is None:
                problems.append(f"servo {ident} does not answer")
            elif number != self.model.number:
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
        group = self.sdk.GroupSyncRead(self.port, self.ph, address, size)
        for ident in ids:
            group.addParam(ident)
        for attempt in range(self.retries + 1):
            self._drain(attempt)
            result = group.txRxPacket()
            if result == self.sdk.COMM_SUCCESS:
                return {i: group.getData(i, address, size) for i in ids}
            if attempt == self.retries:
                raise OutputError(f"{self.port_name}: sync read of {name}: {self._words(result)}")
        raise AssertionError("unreachable")

    def telemetry(self, ids: Iterable[int]) -> dict[int, dict[str, float]]:
        """Position, speed, load, voltage and temperature of each servo: one 8-byte block from
        address 56 (one SYNC_READ on STS, a READ per servo on SCS)."""
        ids = list(ids)
        blocks: dict[int, bytes] = {}
        if self.model.sync_read:
            group = self.sdk.GroupSyncRead(self.port, self.ph, 56, 8)
            for ident in ids:
                group.addParam(ident)
            result = group.txRxPacket()
            if result != self.sdk.COMM_SUCCESS:
                raise OutputError(f"{self.port_name}: telemetry: {self._words(result)}")
            blocks = {i: bytes(group.data_dict[i]) for i in ids}
        else:
            for ident in ids:
                data, result, _ = self.ph.readTxRx(self.port, ident, 56, 8)
                self._check("reading telemetry", ident, result, 0)
                blocks[ident] = bytes(data)
        m = self.model
        return {
            i: {
                "position": m.decode(b[0:2]) & 0x7FFF,
                "speed": float(from_sign_magnitude(m.decode(b[2:4]))),
                "load": float(from_sign_magnitude(m.decode(b[4:6]), 10)),
                "voltage": b[6] / 10.0,
                "temperature": float(b[7]),
            }
            for i, b in blocks.items()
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
    ) -> None:
        self.bus = bus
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
        """Torque on where each servo is, or at the nearest edge of its range, softly."""
        if self.channels is None:  # no calibration known: hold exactly where it is
            goals = dict(zip(self.ids, here.astype(int).tolist(), strict=True))
            self.bus.sync_write("goal_position", goals)
            self.bus.set_torque(self.ids, True)
            self.goals = here.copy()
            return
        lo, hi = np.asarray(self._lo), np.asarray(self._hi)
        goals = np.clip(np.rint(here), lo, hi)
        speeds, accels = self._registers(self.soft_start)
        m = self.bus.model
        block = {  # acceleration, goal position, goal time (0), goal speed: addresses 41..47
            i: bytes([a]) + m.encode(int(g), 2) + m.encode(0, 2) + m.encode(v, 2)
            for i, a, g, v in zip(self.ids, accels, goals.tolist(), speeds, strict=True)
        }
        self.bus.sync_write_block(m.address("acceleration"), block)
        self.bus.set_torque(self.ids, True)
        self.goals = goals
        outside = [k for k in range(len(self.ids)) if not lo[k] <= here[k] <= hi[k]]
        if outside:
            self._come_into_range(outside, here, goals, speeds)
        full, _ = self._registers(1.0)
        self.bus.sync_write("goal_speed", dict(zip(self.ids, full, strict=True)))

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
            self._take_hold(self.read_present())
        except Exception:
            self.bus.close()
            raise

    def read_present(self) -> np.ndarray:
        try:
            got = self.bus.sync_read("present_position", self.ids)
        except OutputError:  # one bad reply spoils a sync read: ask each servo on its own
            got = {i: self.bus.read(i, "present_position") for i in self.ids}
        return np.array([float(got[i] & 0x7FFF) for i in self.ids])

    def write(self, units: np.ndarray) -> None:
        goals = np.clip(np.rint(units), self._lo, self._hi)  # whole steps, inside the range
        try:
            self.bus.sync_write(
                "goal_position", dict(zip(self.ids, goals.astype(int).tolist(), strict=True))
            )
        except (OutputError, OSError, termios.error) as e:  # nothing goes out: the adapter is gone
            raise OutputLost(f"{self.bus.port_name}: cannot send ({e})") from None
        self.goals = goals

    def telemetry(self) -> dict[int, dict[str, float]]:
        got = self.bus.telemetry(self.ids)
        if self.goals is not None:
            self._compare(got)
        return got

    def _compare(self, got: Mapping[int, Mapping[str, float]]) -> None:
        """Report servos whose read-back is further than the margin from their goal."""
        assert self.goals is not None
        for ident, goal in zip(self.ids, self.goals.tolist(), strict=True):
            if ident not in got:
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
        if not self.disagreeing:
            return ""
        return ", ".join(
            f"servo {i} at {p} commanded {g}" for i, (p, g) in sorted(self.disagreeing.items())
        )

    def stop(self) -> None:
        self.bus.write(BROADCAST, "torque_enable", 0)

    def close(self) -> None:
        self.bus.close()
