"""A simulated PCA9685 behind an SMBus-compatible object, faithful to the datasheet's registers.

Modelled: MODE1/MODE2 with their power-on values, SLEEP (no output while asleep), PRE_SCALE that
only takes while asleep (and never below 3), auto-increment (without AI a block write lands on one
register; with it the pointer runs to 0x45 and rolls over to 0x00), ALL_LED registers fanning out
to every channel, the full-on and full-off bits (full-off wins), and RESTART reading 1 after a sleep
that interrupted running PWM until a 1 is written to it. ``pulse_us(n)`` is what output n drives.
Addresses with no chip raise OSError 121, as Linux does; ``fail_next`` injects bus errors.
"""

from __future__ import annotations

import errno
from collections.abc import Sequence

from penpuppet.puppet.pca9685.registers import (
    AI,
    ALL_LED_ON_L,
    FULL,
    LAST_LED,
    LED0_ON_L,
    MODE1,
    MODE1_POWER_ON,
    MODE2,
    MODE2_POWER_ON,
    OSCILLATOR_HZ,
    PRE_SCALE,
    PRE_SCALE_POWER_ON,
    RESTART,
    SLEEP,
    frequency_for,
)


class SimChip:
    def __init__(self, oscillator: float = OSCILLATOR_HZ) -> None:
        self.oscillator = oscillator
        self.regs = bytearray(256)
        self.regs[MODE1] = MODE1_POWER_ON
        self.regs[MODE2] = MODE2_POWER_ON
        self.regs[PRE_SCALE] = PRE_SCALE_POWER_ON
        for n in range(16):
            self.regs[LED0_ON_L + 4 * n + 3] = FULL  # every output full-off at power-on
        self.writes = 0

    @property
    def asleep(self) -> bool:
        return bool(self.regs[MODE1] & SLEEP)

    @property
    def frequency(self) -> float:
        return frequency_for(self.regs[PRE_SCALE], self.oscillator)

    def _running(self) -> bool:
        return any(self.pulse_counts(n) for n in range(16))

    def write(self, reg: int, value: int) -> None:
        self.writes += 1
        value &= 0xFF
        if reg == MODE1:
            old = self.regs[MODE1]
            restart = old & RESTART
            if value & RESTART and restart and not value & SLEEP:
                restart = 0  # writing 1 clears it and resumes the outputs
            if value & SLEEP and not old & SLEEP and self._running():
                restart = RESTART
            self.regs[MODE1] = (value & 0x7F) | restart
        elif reg == PRE_SCALE:
            if self.asleep:
                self.regs[PRE_SCALE] = max(3, value)
        elif ALL_LED_ON_L <= reg <= ALL_LED_ON_L + 3:
            for n in range(16):
                self.regs[LED0_ON_L + 4 * n + reg - ALL_LED_ON_L] = value
        elif reg < ALL_LED_ON_L or reg == 0xFF:
            self.regs[reg] = value

    def read(self, reg: int) -> int:
        if ALL_LED_ON_L <= reg <= ALL_LED_ON_L + 3:
            return 0  # the ALL_LED registers read back as zero
        return self.regs[reg]

    def next_register(self, reg: int) -> int:
        if not self.regs[MODE1] & AI:
            return reg
        return 0x00 if reg == LAST_LED else (reg + 1) & 0xFF

    def pulse_counts(self, n: int) -> int:
        base = LED0_ON_L + 4 * n
        on = self.regs[base] | (self.regs[base + 1] & 0x0F) << 8
        off = self.regs[base + 2] | (self.regs[base + 3] & 0x0F) << 8
        if self.regs[base + 3] & FULL:
            return 0
        if self.regs[base + 1] & FULL:
            return 4096
        return (off - on) % 4096

    def pulse_us(self, n: int) -> float:
        """The high time output n drives each period, in microseconds (0 while asleep)."""
        if self.asleep or self.regs[MODE1] & RESTART:
            return 0.0
        return self.pulse_counts(n) * 1e6 / (self.frequency * 4096.0)


class SimBus:
    """An SMBus with simulated PCA9685 chips on it (one at 0x40 unless told otherwise)."""

    def __init__(
        self,
        addresses: Sequence[int] = (0x40, 0x41, 0x42, 0x43),
        oscillator: float = OSCILLATOR_HZ,
        chips: dict[int, SimChip] | None = None,
    ) -> None:
        """``chips``: the chips of another bus object (the same boards, opened again)."""
        self.chips = chips if chips is not None else {a: SimChip(oscillator) for a in addresses}
        self.log: list[tuple[int, int, bytes]] | None = None  # set to [] to record writes
        self.fail_next = 0
        self.closed = False

    def _chip(self, addr: int) -> SimChip:
        if self.closed:
            raise OSError(errno.EBADF, "the bus is closed")
        if self.fail_next > 0:
            self.fail_next -= 1
            raise OSError(errno.EIO, "injected bus error")
        chip = self.chips.get(addr)
        if chip is None:
            raise OSError(errno.EREMOTEIO, "Remote I/O error")
        return chip

    def write_byte_data(self, i2c_addr: int, register: int, value: int) -> None:
        self._chip(i2c_addr).write(register, value)
        if self.log is not None:
            self.log.append((i2c_addr, register, bytes([value & 0xFF])))

    def read_byte_data(self, i2c_addr: int, register: int) -> int:
        return self._chip(i2c_addr).read(register)

    def write_i2c_block_data(self, i2c_addr: int, register: int, data: Sequence[int]) -> None:
        if len(data) > 32:
            raise OSError(errno.EINVAL, "an SMBus block carries at most 32 bytes")
        chip = self._chip(i2c_addr)
        reg = register
        for value in data:
            chip.write(reg, value)
            reg = chip.next_register(reg)
        if self.log is not None:
            self.log.append((i2c_addr, register, bytes(v & 0xFF for v in data)))

    def read_i2c_block_data(self, i2c_addr: int, register: int, length: int) -> list[int]:
        chip = self._chip(i2c_addr)
        out, reg = [], register
        for _ in range(length):
            out.append(chip.read(reg))
            reg = chip.next_register(reg)
        return out

    def close(self) -> None:
        self.closed = True

    def reopen(self) -> None:
        """Opened again (the same chips): a lost output's reconnection does this."""
        self.closed = False
