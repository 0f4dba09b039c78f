"""PCA9685 16-channel PWM boards over I2C (smbus2), for hobby servos, and the puppet back-end on
them. Channel address ``16 * k + n`` is output n of the k-th board; device units are
microseconds of pulse.

Start-up follows the datasheet: MODE1 cleared, SLEEP set, PRE_SCALE written (it only takes while
asleep), SLEEP cleared, at least 500 us for the oscillator, then RESTART with auto-increment.
``prescale = round(osc / (4096 f)) - 1``; the oscillator is only roughly 25 MHz, so it is a
calibration value. Stop turns every output full-off (ALL_LED_OFF_H bit 4): the servos go limp.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Sequence
from typing import Protocol

import numpy as np

from penpuppet.fileio.devices import I2C, open_problem
from penpuppet.puppet.errors import DeviceError, OutputError
from penpuppet.puppet.pca9685.registers import (
    AI,
    ALL_LED_OFF_H,
    DEFAULT_ADDRESS,
    FULL,
    LED0_ON_L,
    MODE1,
    MODE2,
    OSCILLATOR_HZ,
    OUTDRV,
    PRE_SCALE,
    RESTART,
    SLEEP,
    frequency_for,
    prescale_for,
)
from penpuppet.puppet.pca9685.sim import SimBus

SERVO_HZ = (40.0, 400.0)  # analog servos want about 50 Hz, digital ones take up to 333
MIN_GAP_US = 500.0  # the low time a servo needs between pulses to see a new frame


class SMBusLike(Protocol):
    def write_byte_data(self, i2c_addr: int, register: int, value: int) -> None: ...
    def read_byte_data(self, i2c_addr: int, register: int) -> int: ...
    def write_i2c_block_data(self, i2c_addr: int, register: int, data: Sequence[int]) -> None: ...
    def close(self) -> None: ...
    def reopen(self) -> None:
        """Opened again after a lost output closed it (nothing if it is open)."""
        ...


def frequency_problem(frequency: float, longest_us: float) -> str | None:
    """Why ``frequency`` cannot drive servos whose longest pulse is ``longest_us``, or None.

    Only servo frequencies are made, and each period must hold the longest pulse of every
    channel and a gap after it: at 1000 Hz a 1500 us pulse would be a 100 % duty cycle."""
    lo, hi = SERVO_HZ
    if not lo <= frequency <= hi:
        return (
            f"{frequency:g} Hz is not a servo frequency (servos take {lo:g} to {hi:g} Hz; "
            "50 Hz for most)"
        )
    period = 1e6 / frequency
    if longest_us + MIN_GAP_US > period:
        most = 1e6 / (longest_us + MIN_GAP_US)
        return (
            f"{frequency:g} Hz leaves a {period:.0f} us period, too short for the longest "
            f"pulse ({longest_us:g} us) and a {MIN_GAP_US:g} us gap: at most {most:.0f} Hz"
        )
    return None


class PCA9685:
    """One board."""

    def __init__(
        self, bus: SMBusLike, address: int = DEFAULT_ADDRESS, oscillator: float = OSCILLATOR_HZ
    ) -> None:
        self.bus, self.address, self.oscillator = bus, address, oscillator
        self.frequency = 0.0

    def configure(
        self, frequency: float = 50.0, sleep: Callable[[float], None] = time.sleep
    ) -> float:
        """Set the PWM frequency by the datasheet sequence; returns the frequency achieved."""
        prescale = prescale_for(frequency, self.oscillator)
        bus, a = self.bus, self.address
        bus.write_byte_data(a, MODE1, 0x00)  # awake, all-call off, no auto-increment yet
        bus.write_byte_data(a, MODE2, OUTDRV)  # totem-pole outputs, as servos want
        old = bus.read_byte_data(a, MODE1)
        bus.write_byte_data(a, MODE1, (old & 0x7F) | SLEEP)
        bus.write_byte_data(a, PRE_SCALE, prescale)
        bus.write_byte_data(a, MODE1, old & ~SLEEP & 0x7F)
        sleep(0.0005)  # the oscillator needs 500 us
        bus.write_byte_data(a, MODE1, (old & ~SLEEP & 0x7F) | RESTART | AI)
        self.frequency = frequency_for(prescale, self.oscillator)
        return self.frequency

    def counts(self, microseconds: float) -> int:
        """The pulse in counts; one that does not fit the period is refused, never saturated."""
        c = round(microseconds * self.frequency * 4096.0 / 1e6)
        if not 0 <= c <= 4095 - round(MIN_GAP_US * self.frequency * 4096.0 / 1e6):
            raise ValueError(
                f"a {microseconds:g} us pulse does not fit a {self.frequency:.1f} Hz period"
            )
        return int(c)

    def set_pulses(self, first: int, microseconds: Sequence[float]) -> None:
        """Pulses for consecutive outputs from ``first``, in as few block writes as fit."""
        data: list[int] = []
        for us in microseconds:
            c = self.counts(us)
            data += [0, 0, c & 0xFF, c >> 8]
        for k in range(0, len(data), 32):  # an SMBus block carries at most 32 bytes
            self.bus.write_i2c_block_data(self.address, LED0_ON_L + 4 * first + k, data[k : k + 32])

    def all_off(self) -> None:
        self.bus.write_byte_data(self.address, ALL_LED_OFF_H, FULL)

    def limp(self, outputs: Sequence[int]) -> None:
        """Outputs full-off, each keeping its last pulse in its registers (read back on the
        next start, so it resumes from there rather than jumping to rest)."""
        a = self.address
        for n in outputs:
            off_h = self.bus.read_byte_data(a, LED0_ON_L + 4 * n + 3)
            self.bus.write_byte_data(a, LED0_ON_L + 4 * n + 3, off_h | FULL)

    def last_pulse_us(self, n: int) -> float:
        """The pulse output n drives, or last drove before going full-off (NaN if none)."""
        base, a = LED0_ON_L + 4 * n, self.address
        on_l, on_h, off_l, off_h = (self.bus.read_byte_data(a, base + i) for i in range(4))
        prescale = self.bus.read_byte_data(a, PRE_SCALE)
        if on_h & FULL and not off_h & FULL:
            return float("nan")  # full on: not a servo pulse
        counts = ((off_l | (off_h & 0x0F) << 8) - (on_l | (on_h & 0x0F) << 8)) % 4096
        if not counts:
            return float("nan")
        return counts * 1e6 * 4096.0 * (prescale + 1) / (self.oscillator * 4096.0)


class PCA9685Backend:
    """The puppet back-end over one or more boards. The servos cannot be read back, but the
    boards can: a start begins from the pulse each output last drove (stopping keeps it in the
    registers), or from rest on a board fresh from power-on."""

    name = "pca9685"
    can_read = True
    present_is_hint = True  # the boards' last pulses, not the servos: used only where in range
    unit = 0.0  # microseconds; its counts are a frequency's own fraction of them, not a grid

    def __init__(
        self,
        bus: SMBusLike,
        addresses: Sequence[int],
        channels: Sequence[int],
        frequency: float = 50.0,
        oscillator: float = OSCILLATOR_HZ,
        longest_us: float = 2500.0,
        spec: str = "pca9685",
    ) -> None:
        """``spec``: the output's spec, as errors name it."""
        self.longest_us = longest_us
        self.spec = spec
        self.events: list[str] = []
        self.safe_state: dict[int, str] = {}  # (no channel is ever taken out of a run)
        self._present: np.ndarray | None = None
        self.bus = bus
        self.boards = [PCA9685(bus, a, oscillator) for a in addresses]
        self.channels = np.asarray(channels, dtype=np.intp)
        self.requested = frequency
        top = len(self.boards) * 16
        if len(self.channels) and (self.channels.min() < 0 or self.channels.max() >= top):
            raise ValueError(
                f"channel addresses must lie in 0..{top - 1} for {len(self.boards)} board(s)"
            )

    def open(self) -> None:
        """Refuses a frequency that would not leave room for the longest pulse (checked again
        with the frequency the prescaler really makes), before any output is driven."""
        problem = frequency_problem(self.requested, self.longest_us)
        if problem:
            raise OutputError(f"pca9685: {problem}")
        try:
            self.bus.reopen()  # closed when the output was lost
            self._present = np.array(
                [self.boards[a // 16].last_pulse_us(a % 16) for a in self.channels.tolist()]
            )
            for board in self.boards:
                board.configure(self.requested)
                problem = frequency_problem(board.frequency, self.longest_us)
                if problem:
                    board.all_off()
                    raise OutputError(f"pca9685 at 0x{board.address:02x}: {problem}")
        except OSError as e:
            raise OutputError(
                f"{self.spec}: the board does not answer ({e.strerror or e}); check the "
                "wiring, the power and the address (i2cdetect -y BUS)"
            ) from None

    def read_present(self) -> np.ndarray | None:
        """The pulses found on the boards when they opened (NaN where none)."""
        return self._present

    def write(self, microseconds: np.ndarray) -> None:
        per_board: dict[int, dict[int, float]] = {}
        for addr, us in zip(self.channels.tolist(), microseconds.tolist(), strict=True):
            per_board.setdefault(addr // 16, {})[addr % 16] = us
        for k, outputs in per_board.items():
            board = self.boards[k]
            run: list[float] = []
            start = prev = -2
            for n in sorted(outputs):
                if n != prev + 1 and run:
                    board.set_pulses(start, run)
                    run = []
                if not run:
                    start = n
                run.append(outputs[n])
                prev = n
            if run:
                board.set_pulses(start, run)

    def stop(self) -> None:
        per_board: dict[int, list[int]] = {}
        for addr in self.channels.tolist():
            per_board.setdefault(addr // 16, []).append(addr % 16)
        for k, board in enumerate(self.boards):
            try:
                board.limp(per_board.get(k, []))
            except OSError:
                board.all_off()  # every output off in one write, the pulses forgotten
                raise

    def close(self) -> None:
        self.bus.close()

    def telemetry(self) -> dict[int, dict[str, float]]:
        return {}  # the boards only drive: nothing to report

    def faults(self) -> list[str]:
        return []  # a board cannot tell: its errors are the bus's, and they lose the output

    def readings(self) -> list[str]:
        return []


def open_bus(bus: str) -> SMBusLike:
    if bus == "sim":
        return SimBus()
    try:
        from smbus2 import SMBus  # an optional dependency, needed only for a real bus
    except ImportError:
        raise OutputError("the pca9685 output needs smbus2 (pip install smbus2)") from None

    class ReopeningSMBus(SMBus):
        """smbus2's bus, opened again by the backend after a lost output closed it."""

        def reopen(self) -> None:
            if self.fd is None:
                self.open(int(bus))

    try:
        return ReopeningSMBus(int(bus))
    except OSError as e:  # smbus2 opens the node itself: its error is the system's
        raise DeviceError(f"pca9685: {open_problem(f'/dev/i2c-{bus}', I2C, e)}") from None
