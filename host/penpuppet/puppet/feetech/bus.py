"""A Feetech bus through the official SDK (feetech-servo-sdk 1.x, module ``scservo_sdk``).

One bus abstraction in the manner of LeRobot's: open with a clear error, ping every servo and check
its model, read and write registers by name, one SYNC_WRITE of goal positions a frame, SYNC_READ
for telemetry (per servo on SCS, which has no SYNC_READ). The SDK sets the byte order for the whole
process, so one process drives one family (STS or SCS) at a time.
"""

from __future__ import annotations

import contextlib
import time
from collections.abc import Callable, Iterable, Iterator, Mapping
from typing import Any, Protocol

from penpuppet.fileio.devices import SERIAL, open_problem
from penpuppet.puppet.errors import DeviceError, OutputError, OutputLost
from penpuppet.puppet.feetech.protocol import BROADCAST, MAX_LENGTH, SYNC_WRITE
from penpuppet.puppet.feetech.tables import (
    BY_NUMBER,
    STS3215,
    Model,
    from_sign_magnitude,
    magnitude,
)
from penpuppet.puppet.ports import exclusive

HEARTBEAT_MS = 10.0  # a servo answers a READ within a millisecond; this long is no answer


class SdkPort(Protocol):
    """What we use of the SDK's ``PortHandler`` (the SDK ships no types)."""

    is_open: bool
    ser: Any  # the pyserial ``Serial`` it opened
    tx_time_per_byte: float  # ms
    # an attribute, not a method: ``reply_ms`` and ``_timeout`` put their own in its place
    setPacketTimeout: Callable[[int], None]
    is_using: bool  # a transaction is under way (the SDK's own flag)

    def openPort(self) -> bool: ...
    def clearPort(self) -> None: ...
    def writePort(self, packet: bytes | bytearray | list[int]) -> int: ...
    def setBaudRate(self, baudrate: int) -> bool: ...
    def closePort(self) -> None: ...
    def setPacketTimeoutMillis(self, msec: float) -> None: ...


class SdkPackets(Protocol):
    """What we use of the SDK's ``PacketHandler``: each call returns its data (bytes as ints),
    its result code and the status packet's error byte, as the SDK does."""

    def txRxPacket(
        self, port: SdkPort, txpacket: list[int]
    ) -> tuple[list[int] | None, int, int]: ...
    def readTxRx(
        self, port: SdkPort, scs_id: int, address: int, length: int
    ) -> tuple[list[int], int, int]: ...
    def readRx(self, port: SdkPort, scs_id: int, length: int) -> tuple[list[int], int, int]: ...
    def read1ByteTxRx(self, port: SdkPort, scs_id: int, address: int) -> tuple[int, int, int]: ...
    def read2ByteTxRx(self, port: SdkPort, scs_id: int, address: int) -> tuple[int, int, int]: ...
    def write1ByteTxOnly(self, port: SdkPort, scs_id: int, address: int, data: int) -> int: ...
    def write2ByteTxOnly(self, port: SdkPort, scs_id: int, address: int, data: int) -> int: ...
    def write1ByteTxRx(
        self, port: SdkPort, scs_id: int, address: int, data: int
    ) -> tuple[int, int]: ...
    def write2ByteTxRx(
        self, port: SdkPort, scs_id: int, address: int, data: int
    ) -> tuple[int, int]: ...
    def syncReadTx(
        self, port: SdkPort, start_address: int, data_length: int, param: list[int], count: int
    ) -> int: ...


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
        self.port: SdkPort | None = None
        self.ph: SdkPackets | None = None
        self.errors: dict[int, int] = {}  # id -> the error byte of its newest status packet

    def open(self) -> None:
        try:
            import scservo_sdk as sdk  # an optional dependency, needed only once a bus opens
        except ImportError:
            raise OutputError(
                "the feetech output needs feetech-servo-sdk 1.x (pip install 'feetech-servo-sdk<2')"
            ) from None
        self.sdk = sdk
        port: SdkPort = sdk.PortHandler(self.port_name)
        try:  # (setBaudRate opens the port again, at that rate)
            ok = port.openPort() and port.setBaudRate(self.baud)
        except Exception as e:  # the SDK's pyserial error, the path in each of its layers
            raise DeviceError(f"feetech: {open_problem(self.port_name, SERIAL, e)}") from None
        if not ok:
            raise DeviceError(f"feetech: cannot open {self.port_name} at {self.baud} baud")
        self.port = port
        held = exclusive(port.ser, self.port_name)
        if held:
            port.closePort()
            raise DeviceError(f"feetech: {held}")
        self.ph = sdk.PacketHandler(1 if self.model.big_endian else 0)
        if self.reply_ms is not None:

            def timeout(n: int) -> None:  # reply_ms read at each call: _drain may double it
                assert self.reply_ms is not None  # it is doubled, never unset
                port.setPacketTimeoutMillis(self.reply_ms + n * port.tx_time_per_byte)

            port.setPacketTimeout = timeout

    def close(self) -> None:
        if self.port is not None and self.port.is_open:
            self.port.closePort()

    def _link(self) -> tuple[SdkPort, SdkPackets]:
        """The open port and its packet handler."""
        if self.port is None or self.ph is None:
            raise OutputError(f"{self.port_name}: the bus is not open")
        return self.port, self.ph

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
        port, _ = self._link()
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

    def _drain_output(self) -> None:
        """Wait until what was written has left (tcdrain): nothing answers a broadcast, so
        nothing else says it went, and the safe state's broadcast is followed by a close."""
        ser = getattr(self.port, "ser", None)
        if ser is not None:
            ser.flush()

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
        port, ph = self._link()
        with self._timeout(HEARTBEAT_MS):
            data, result, error = ph.readTxRx(port, ident, address, size)
        if result != self.sdk.COMM_SUCCESS or len(data) != size:
            return None
        self.errors[ident] = error
        return magnitude(self.model.decode(bytes(data)))

    def ping(self, ident: int) -> int | None:
        """The model number of servo ``ident``, or None if it does not answer. As the SDK's
        ``ping`` (a PING, then a READ of the model number), but each of the two with its own
        tries: a lost reply to the READ does not make an answering servo absent."""
        sdk = self.sdk
        port, ph = self._link()
        for attempt in range(self.retries + 1):
            self._drain(attempt)
            packet = [0, 0, ident, 2, sdk.INST_PING, 0]  # the SDK adds the header and checksum
            try:
                _, result, error = ph.txRxPacket(port, packet)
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
                data, result, error = ph.readTxRx(port, ident, address, size)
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
        port, ph = self._link()
        fn = {1: ph.read1ByteTxRx, 2: ph.read2ByteTxRx}[size]
        for attempt in range(self.retries + 1):
            self._drain(attempt)
            value, result, error = fn(port, ident, address)
            if result == self.sdk.COMM_SUCCESS or attempt == self.retries:
                self._check(f"reading {name}", ident, result, error)
                return value
        raise AssertionError("unreachable")

    def write(self, ident: int, name: str, value: int) -> None:
        address, size = self.model.registers[name]
        port, ph = self._link()
        if ident == BROADCAST:
            send = {1: ph.write1ByteTxOnly, 2: ph.write2ByteTxOnly}[size]
            result = send(port, ident, address, value)
            self._check(f"writing {name}", ident, result, 0)
            self._drain_output()  # on the wire before anything else, a close included
            return
        fn = {1: ph.write1ByteTxRx, 2: ph.write2ByteTxRx}[size]
        for attempt in range(self.retries + 1):
            self._drain(attempt)
            result, error = fn(port, ident, address, value)
            if result == self.sdk.COMM_SUCCESS or attempt == self.retries:
                self._check(f"writing {name}", ident, result, error)
                return

    def write_unanswered(self, ident: int, name: str, value: int) -> None:
        """One write that asks for no reply and checks nothing: the last try of one whose
        reply was lost."""
        address, size = self.model.registers[name]
        port, ph = self._link()
        {1: ph.write1ByteTxOnly, 2: ph.write2ByteTxOnly}[size](port, ident, address, value)

    def sync_write(self, name: str, values: Mapping[int, int]) -> None:
        address, size = self.model.registers[name]
        m = self.model
        self._sync_write(name, address, size, {i: m.encode(v, size) for i, v in values.items()})

    def sync_write_block(self, address: int, blocks: Mapping[int, bytes]) -> None:
        """One SYNC_WRITE of a block of registers from ``address`` (the same length each)."""
        size = len(next(iter(blocks.values())))
        self._sync_write(f"address {address}", address, size, blocks)

    def _sync_write(self, what: str, address: int, size: int, blocks: Mapping[int, bytes]) -> None:
        """The SDK's GroupSyncWrite, byte for byte, in one pass: the packet's bytes made at once
        (the SDK builds lists, then sums them; the goals go out every frame, and their time is
        the puppet's latency), then its port's own clear and write, as its txPacket does."""
        port, _ = self._link()
        packet = bytearray((0xFF, 0xFF, BROADCAST, len(blocks) * (1 + size) + 4, SYNC_WRITE))
        packet += bytes((address, size))
        for ident, data in blocks.items():
            if len(data) != size:
                raise OutputError(f"{self.port_name}: sync write of {what}: blocks of one size")
            packet.append(ident)
            packet += data
        packet.append(~sum(packet[2:]) & 0xFF)
        if len(packet) > MAX_LENGTH:
            raise OutputError(f"{self.port_name}: sync write of {what}: a malformed request")
        if port.is_using:
            raise OutputError(f"{self.port_name}: sync write of {what}: {self.port_name} is busy")
        port.is_using = True
        try:
            port.clearPort()
            written = port.writePort(packet)
        finally:
            port.is_using = False
        if written != len(packet):
            raise OutputError(
                f"{self.port_name}: sync write of {what}: could not send on {self.port_name} "
                "(unplugged?)"
            )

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
        port, ph = self._link()
        result = ph.syncReadTx(port, address, size, ids, len(ids))
        blocks: dict[int, bytes] = {}
        for ident in ids if result == self.sdk.COMM_SUCCESS else ():
            data, result, error = ph.readRx(port, ident, size)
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
            port, ph = self._link()
            for ident in ids:
                data, result, error = ph.readTxRx(port, ident, 56, 8)
                self._check("reading telemetry", ident, result, error)
                blocks[ident] = bytes(data)
        return {i: self._decode_telemetry(b) for i, b in blocks.items()}

    def status(self, ident: int) -> dict[str, float]:
        """One servo's telemetry (as ``telemetry``), by one READ with retries."""
        port, ph = self._link()
        for attempt in range(self.retries + 1):
            self._drain(attempt)
            data, result, error = ph.readTxRx(port, ident, 56, 8)
            if result == self.sdk.COMM_SUCCESS and len(data) == 8:
                self.errors[ident] = error
                return self._decode_telemetry(bytes(data))
        self._check("reading its status", ident, result, error)
        raise OutputError(f"servo {ident}: reading its status: a garbled answer")

    def _decode_telemetry(self, b: bytes) -> dict[str, float]:
        m = self.model
        return {
            "position": magnitude(m.decode(b[0:2])),
            "speed": float(from_sign_magnitude(m.decode(b[2:4]))),
            "load": float(from_sign_magnitude(m.decode(b[4:6]), 10)),
            "voltage": b[6] / 10.0,
            "temperature": float(b[7]),
        }

    def read_position(self, ident: int) -> int:
        """Servo ``ident``'s present position, by one READ with retries."""
        return magnitude(self.read(ident, "present_position"))

    def read_positions(self, ids: Iterable[int]) -> dict[int, int]:
        """Each servo's present position, by one SYNC_READ (a READ each on SCS)."""
        return {i: magnitude(v) for i, v in self.sync_read("present_position", ids).items()}

    def set_torque(self, ids: Iterable[int], on: bool) -> None:
        """Torque on stops at the first servo that fails (the caller goes to its safe state);
        torque off is written to every servo, past any that fail, so one silent servo does not
        leave the rest holding, and the failures are raised together after."""
        failed: list[str] = []
        for ident in ids:
            try:
                self.write(ident, "torque_enable", int(on))
            except OutputLost:
                raise
            except OutputError as e:
                if on:
                    raise
                failed.append(str(e))
        if failed:
            raise OutputError("; ".join(failed))

    def write_limits(self, ident: int, low: int, high: int) -> None:
        """The angle limits into the servo's EEPROM (unlocked for the write), so it clamps too."""
        self.write(ident, "lock", 0)
        self.write(ident, "min_angle_limit", low)
        self.write(ident, "max_angle_limit", high)
        self.write(ident, "lock", 1)
