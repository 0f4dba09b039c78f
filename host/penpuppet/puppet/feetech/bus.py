"""A Feetech bus through the official SDK (feetech-servo-sdk 1.x, module ``scservo_sdk``).

One bus abstraction in the manner of LeRobot's: open with a clear error, ping every servo and check
its model, read and write registers by name, one SYNC_WRITE of goal positions a frame, SYNC_READ
for telemetry (per servo on SCS, which has no SYNC_READ). The SDK sets the byte order for the whole
process, so one process drives one family (STS or SCS) at a time.
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping

import numpy as np

from penpuppet.puppet.errors import OutputError
from penpuppet.puppet.feetech.tables import (
    BY_NUMBER,
    SDK_BAUDS,
    STS3215,
    Model,
    from_sign_magnitude,
)
from penpuppet.puppet.ports import parse_serial_spec

BROADCAST = 0xFE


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

    def _check(self, what: str, ident: int, result: int, error: int) -> None:
        if result != self.sdk.COMM_SUCCESS:
            raise OutputError(f"servo {ident}: {what}: {self.ph.getTxRxResult(result)}")

    def ping(self, ident: int) -> int | None:
        """The model number of servo ``ident``, or None if it does not answer."""
        for _ in range(self.retries + 1):
            number, result, _ = self.ph.ping(self.port, ident)
            if result == self.sdk.COMM_SUCCESS:
                return number
        return None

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
            raise OutputError(
                f"{self.port_name}: sync write of {name}: {self.ph.getTxRxResult(result)}"
            )

    def sync_read(self, name: str, ids: Iterable[int]) -> dict[int, int]:
        address, size = self.model.registers[name]
        ids = list(ids)
        if not self.model.sync_read:
            return {i: self.read(i, name) for i in ids}
        group = self.sdk.GroupSyncRead(self.port, self.ph, address, size)
        for ident in ids:
            group.addParam(ident)
        for attempt in range(self.retries + 1):
            result = group.txRxPacket()
            if result == self.sdk.COMM_SUCCESS:
                return {i: group.getData(i, address, size) for i in ids}
            if attempt == self.retries:
                raise OutputError(
                    f"{self.port_name}: sync read of {name}: {self.ph.getTxRxResult(result)}"
                )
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
                raise OutputError(f"{self.port_name}: telemetry: {self.ph.getTxRxResult(result)}")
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
    Stopping turns every servo's torque off (one broadcast packet)."""

    name = "feetech"
    can_read = True

    def __init__(self, bus: FeetechBus, ids: Iterable[int]) -> None:
        self.bus = bus
        self.ids = [int(i) for i in ids]
        self._top = bus.model.resolution - 1

    def open(self) -> None:
        """Connect, check every servo, and take hold where each servo is: torque on alone
        would drive each servo to whatever goal it last stored, at full speed."""
        self.bus.open()
        try:
            self.bus.check(self.ids)
            here = self.read_present()
            self.bus.sync_write(
                "goal_position", dict(zip(self.ids, here.astype(int).tolist(), strict=True))
            )
            self.bus.set_torque(self.ids, True)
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
        goals = np.clip(np.rint(units), 0, self._top).astype(int).tolist()
        self.bus.sync_write("goal_position", dict(zip(self.ids, goals, strict=True)))

    def telemetry(self) -> dict[int, dict[str, float]]:
        return self.bus.telemetry(self.ids)

    def stop(self) -> None:
        self.bus.write(BROADCAST, "torque_enable", 0)

    def close(self) -> None:
        self.bus.close()
