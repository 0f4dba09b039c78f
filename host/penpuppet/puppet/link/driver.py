"""The ``link:PORT[@BAUD]`` output: penpuppet's own firmware over a serial port.

Connecting identifies the firmware and checks its protocol version, configures each channel from
the puppet (pins D2 upward: channel n on pin n + 2), and sets the failsafe (relax after 500 ms
without frames) before the first target, so a host that dies leaves the servos limp. Targets
stream newest-wins, in half-microseconds; other commands are acknowledged and resent (after 64
idle sync bytes) up to three times. A port that vanishes is reopened and reconfigured, at most
twice a second, while the firmware's failsafe covers the gap. A STATUS heartbeat between targets
notices a frozen firmware within 100 ms, and a restarted one (its watchdog, a reset button, a
brown-out: no configured channel, or its uptime back at zero), which is configured again.
Connecting waits up to HANDSHAKE_S for an answer: opening the port of an Uno or Nano resets it,
and its bootloader runs first. Stopping relaxes every channel.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Sequence
from typing import Protocol

import numpy as np

from penpuppet.fileio.devices import SERIAL, open_problem
from penpuppet.puppet.errors import DeviceError, OutputError, OutputLost
from penpuppet.puppet.link import protocol as p
from penpuppet.puppet.model import Channel
from penpuppet.puppet.ports import exclusive

DEFAULT_BAUD = 115200
# the commands the firmware remembers for resends (PROTOCOL.md, "What is remembered")
REMEMBERED = {
    bytes([c])
    for c in (
        p.CONFIG_CHANNEL,
        p.HOLD,
        p.RELAX,
        p.FAILSAFE,
        p.IMAGE_WRITE,
        p.IMAGE_COMMIT,
        p.IMAGE_CLEAR,
    )
}
BUSY_WAIT_S = 0.02  # between tries of an IMAGE_WRITE the EEPROM is not ready for
BUSY_TRIES = 100  # an EEPROM byte takes 3.4 ms: 56 of them 0.2 s, tried for 2 s


def channel_config(c: Channel) -> tuple[int, int, int, int, int, int]:
    """A calibrated channel as CONFIG_CHANNEL takes it: channel, pin (channel n on pin n + 2),
    min, max, speed and rest in whole microseconds (a show image's channel table the same)."""
    return (
        c.address,
        c.address + 2,
        round(c.minimum),
        round(c.maximum),
        round(c.max_speed),
        round(c.rest),
    )


class Refused(OutputError):
    """The firmware answered ERROR ``code`` (PROTOCOL.md) to a command."""

    def __init__(self, message: str, code: int) -> None:
        super().__init__(message)
        self.code = code


REPLY_TIMEOUT_S = 0.05
RETRIES = 3
RECONNECT_S = 0.5
HANDSHAKE_S = 2.5  # optiboot waits about 1 s after a reset, the older Nano bootloader longer
FAILSAFE_MS = 500
HEARTBEAT_S = 0.015  # a STATUS request between targets this often (at most one a frame)
LOST_S = 0.06  # a request unanswered this long: the firmware is gone (found within 100 ms)


class SerialPort(Protocol):
    """What we use of a pyserial ``Serial`` opened with ``timeout=0`` (pyserial ships no types)."""

    # an attribute, not a method: a test or a scenario may put a tap in its place
    write: Callable[[bytes], int | None]

    def read(self, size: int) -> bytes: ...  # what has come, at most ``size``; b"" for none
    def reset_input_buffer(self) -> None: ...
    def close(self) -> None: ...


class LinkBus:
    def __init__(self, port: str, baud: int = DEFAULT_BAUD) -> None:
        self.port, self.baud = port, baud
        self.serial: SerialPort | None = None
        self.parser = p.Parser()
        self._seq = 0
        self._remembered: tuple[int, bytes] | None = None  # the firmware's resend memory
        self.identity: p.Identity | None = None

    def open(self) -> None:
        try:
            import serial  # an optional dependency, needed only once this output opens
        except ImportError:
            raise OutputError("the link output needs pyserial (pip install pyserial)") from None
        try:
            opened = serial.Serial(self.port, self.baud, timeout=0)
        except (serial.SerialException, OSError, ValueError) as e:  # pyserial: path twice or more
            raise DeviceError(f"link: {open_problem(self.port, SERIAL, e)}") from None
        held = exclusive(opened, self.port)
        if held:
            opened.close()
            raise DeviceError(f"link: {held}")
        self.serial = opened
        self.parser = p.Parser()

    def close(self) -> None:
        if self.serial is not None:
            try:
                self.serial.close()
            finally:
                self.serial = None

    def serial_port(self) -> SerialPort:
        """The open port; OutputLost where it was closed (or never opened)."""
        if self.serial is None:
            raise OutputLost(f"{self.port}: the port is closed")
        return self.serial

    def _next_seq(self) -> int:
        self._seq = (self._seq + 1) & 0x0F
        return self._seq

    def command(self, payload: bytes) -> bool | p.Identity | p.StatusReport:
        """Sends a command and returns its reply, resending as PROTOCOL.md says."""
        serial = self.serial_port()
        seq = self._next_seq()
        if self._remembered == (seq, payload):  # after a wrap it would read as a resend
            seq = self._next_seq()
        frame = p.frame(seq, payload)
        # Bytes already waiting predate this command, so none can be its answer: a stale
        # reply with the same sequence number (after a wrap, or to someone else's frame on
        # the wire) must not be taken for it.
        serial.reset_input_buffer()
        self.parser = p.Parser()
        for attempt in range(RETRIES + 1):
            if attempt:
                serial.write(bytes([p.SYNC]) * p.MAX_LEN)  # release a stalled parser
            serial.write(frame)
            deadline = time.monotonic() + REPLY_TIMEOUT_S * (attempt + 1)
            while time.monotonic() < deadline:
                data = serial.read(256)
                if not data:
                    time.sleep(0.001)
                    continue
                for reply in self.parser.feed(data):
                    if reply.seq == seq:
                        answer = p.parse_reply(reply.payload)
                        if isinstance(answer, tuple):
                            raise Refused(
                                f"{self.port}: the firmware refused command "
                                f"0x{payload[0]:02x} (error {answer[1]})",
                                answer[1],
                            )
                        if payload[:1] in REMEMBERED:
                            self._remembered = (seq, payload)
                        return answer
        raise OutputError(
            f"{self.port}: no answer from the penpuppet firmware "
            f"(is it flashed? penpuppet flash --port {self.port})"
        )

    def handshake(self, wait_s: float = HANDSHAKE_S) -> p.Identity:
        deadline = time.monotonic() + wait_s
        while True:
            try:
                identity = self.command(p.identify())
                break
            except OutputError as e:
                if "no answer" not in str(e) or time.monotonic() >= deadline:
                    raise
        if not isinstance(identity, p.Identity):
            raise OutputError(f"{self.port}: an unexpected answer to IDENTIFY")
        if identity.protocol != p.PROTOCOL_VERSION:
            raise OutputError(
                f"{self.port}: the firmware speaks link protocol {identity.protocol}"
                f", this penpuppet speaks {p.PROTOCOL_VERSION}: flash the firmware "
                "that comes with it (penpuppet flash)"
            )
        self.identity = identity
        return identity

    def upload_image(self, image: bytes) -> p.StatusReport:
        """A show image into the firmware's EEPROM (firmware 0.3 on), written a command at a
        time (each tried again while the EEPROM is busy), committed, and the status after."""
        identity = self.identity or self.handshake()
        if (identity.fw_major, identity.fw_minor) < (0, 3):
            raise OutputError(
                f"{self.port}: firmware {identity.fw_major}.{identity.fw_minor} takes no "
                "image (0.3 on does: penpuppet flash)"
            )
        if len(image) > p.EEPROM_BYTES:
            raise OutputError(f"the image is {len(image)} bytes: the EEPROM holds {p.EEPROM_BYTES}")
        # the magic last: an upload cut short (the host killed, the cable pulled) leaves no
        # image at boot (the flash's plays), never a half-written one
        blank = b"\xff" * 4 + image[4:]
        for at in range(0, len(image), p.MAX_IMAGE_WRITE):
            self._until_ready(p.image_write(at, blank[at : at + p.MAX_IMAGE_WRITE]))
        self._until_ready(p.image_write(0, image[:4]))
        try:
            self._until_ready(p.image_commit(len(image)))
        except Refused as e:
            if e.code != p.ERR_IMAGE:
                raise
            why = p.SHOW_STATUS.get(self.status().show or 0, "an image it refused")
            raise OutputError(f"{self.port}: the firmware refused the image: {why}") from None
        return self.status()

    def clear_image(self) -> p.StatusReport:
        """The EEPROM's image erased (the flash's plays again, if there is one)."""
        self._until_ready(p.image_clear())
        return self.status()

    def _until_ready(self, payload: bytes) -> None:
        for _ in range(BUSY_TRIES):
            try:
                self.command(payload)
                return
            except Refused as e:
                if e.code != p.ERR_BUSY:
                    raise
                time.sleep(BUSY_WAIT_S)
        raise OutputError(f"{self.port}: the firmware's EEPROM stayed busy")

    def status(self) -> p.StatusReport:
        """The firmware's STATUS_REPORT, asked for and waited for."""
        status = self.command(p.status())
        if not isinstance(status, p.StatusReport):
            raise OutputError(f"{self.port}: an unexpected answer to STATUS")
        return status

    def targets(self, half_us: Sequence[int]) -> None:
        self.serial_port().write(p.frame(0, p.set_targets(half_us)))


class LinkBackend:
    """The puppet back-end over the link. Between targets it asks for STATUS every HEARTBEAT_S
    without waiting; replies are read as they come. No reply for LOST_S (a frozen firmware), a
    port that fails (vanished), or a status saying the firmware restarted (unconfigured, or its
    uptime went back) raises OutputLost: the output loop reports it and reconnects, which
    identifies and configures the firmware again."""

    name = "link"
    can_read = False
    present_is_hint = False
    unit = 0.5  # half microseconds on the wire

    def __init__(self, bus: LinkBus, channels: Sequence[Channel]) -> None:
        self.bus = bus
        self.channels = list(channels)
        self._addresses = [c.address for c in self.channels]
        self._width = max(self._addresses, default=-1) + 1  # targets a frame carries
        self.events: list[str] = []
        self.safe_state: dict[int, str] = {}  # (the firmware's own failsafe covers them all)
        self.reconnects = 0
        self.restarts = 0  # the firmware came back unconfigured and was configured again
        self.last_status: p.StatusReport | None = None
        self.first_status: p.StatusReport | None = None  # this run's first
        self._opened = 0
        self._waiting_since: float | None = None
        self._asked_at = 0.0
        self._parser = p.Parser()

    def _configure(self) -> None:
        identity = self.bus.handshake()
        top = max(c.address for c in self.channels)
        if top >= identity.channels:
            raise OutputError(
                f"{self.bus.port}: the firmware drives {identity.channels} "
                f"channels; the puppet uses channel {top}"
            )
        for c in self.channels:
            self.bus.command(p.config_channel(*channel_config(c)))
        self.bus.command(p.failsafe(FAILSAFE_MS, "relax"))

    def open(self) -> None:
        self.bus.open()
        try:
            self._configure()
        except Exception:
            self.bus.close()
            raise
        self._opened += 1
        self.reconnects = self._opened - 1
        self.last_status = None
        self._parser = p.Parser()
        self._waiting_since = None  # the oldest STATUS request still unanswered
        self._asked_at = time.monotonic()

    def read_present(self) -> np.ndarray | None:
        return None

    def write(self, microseconds: np.ndarray) -> None:
        if self.bus.serial is None:
            raise OutputLost(f"{self.bus.port}: the port is closed")
        targets = [0] * self._width
        for address, us in zip(self._addresses, microseconds.tolist(), strict=True):
            targets[address] = round(2 * us)
        try:
            self._replies()  # first: targets for a firmware found lost are never sent
            self.bus.targets(targets)
        except OSError as e:  # pyserial's SerialException is one: the adapter was pulled out
            self.bus.close()
            raise OutputLost(f"{self.bus.port}: the port vanished ({e})") from None

    def after_write(self) -> None:
        """After the targets: a STATUS request every HEARTBEAT_S (its reply read as it comes)."""
        now = time.monotonic()
        if now - self._asked_at < HEARTBEAT_S:
            return
        try:
            self.bus.serial_port().write(p.frame(self.bus._next_seq(), p.status()))
        except OSError as e:
            self.bus.close()
            raise OutputLost(f"{self.bus.port}: the port vanished ({e})") from None
        self._asked_at = now
        if self._waiting_since is None:
            self._waiting_since = now

    def _replies(self) -> None:
        """Read the replies that came; a request unanswered for LOST_S means a lost firmware."""
        now = time.monotonic()
        serial = self.bus.serial_port()
        data = serial.read(512)
        for reply in self._parser.feed(data) if data else ():
            try:
                answer = p.parse_reply(reply.payload)
            except ValueError:
                continue
            if isinstance(answer, p.StatusReport):
                self._waiting_since = None
                self._status(answer)
        if self._waiting_since is not None and now - self._waiting_since > LOST_S:
            silent = now - self._waiting_since
            self.bus.close()
            raise OutputLost(
                f"{self.bus.port}: no answer from the firmware for {1000 * silent:.0f} ms "
                "(frozen, or gone?)"
            )

    def _status(self, status: p.StatusReport) -> None:
        last, self.last_status = self.last_status, status
        if self.first_status is None:
            self.first_status = status  # this run's counters start here
        went_back = last is not None and status.uptime_ms < last.uptime_ms
        if not status.configured or went_back:
            self.restarts += 1
            self.bus.close()
            raise OutputLost(
                f"{self.bus.port}: the firmware restarted (uptime {status.uptime_ms} ms"
                f"{', unconfigured' if not status.configured else ''})"
            )

    def telemetry(self) -> dict[int, dict[str, float]]:
        """The firmware's counters (as channel 0's telemetry), from the newest heartbeat."""
        status = self.last_status
        if status is None:
            return {}
        return {
            0: {
                "good_frames": status.good,
                "bad_frames": status.bad,
                "failsafes": status.failsafes,
                "watchdog_resets": status.watchdog_resets,
                "uptime_s": status.uptime_ms / 1000,
            }
        }

    def faults(self) -> list[str]:
        """What the firmware counted going wrong since this run's first status (what it
        counted in an earlier run is not this run's; a counter that went back, after a reset,
        counts from nought), and its restarts."""
        s, first = self.last_status, self.first_status
        if s is None or first is None:
            return []
        counted = (
            (s.bad, first.bad, "bad frames"),
            (s.failsafes, first.failsafes, "failsafes"),
            (s.watchdog_resets, first.watchdog_resets, "watchdog resets"),
        )
        parts = [f"{n - (was if n >= was else 0)} {what}" for n, was, what in counted]
        parts = [p for p in parts if not p.startswith("0 ")]
        if self.restarts:
            parts.append(f"firmware restarted {self.restarts}x")
        return parts

    def readings(self) -> list[str]:
        return []  # the firmware counts what went wrong (faults), it measures nothing

    def stop(self) -> None:
        if self.bus.serial is not None:
            self.bus.command(p.relax())

    def close(self) -> None:
        self.bus.close()
