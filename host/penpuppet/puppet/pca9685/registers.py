"""The PCA9685's registers as the datasheet gives them: addresses, bits, power-on values and the
prescaler's arithmetic. The driver and its simulated twin both read them from here.

``LEDn_ON_L/ON_H/OFF_L/OFF_H`` are at ``LED0_ON_L + 4 n`` (n = 0..15); bit 4 of ON_H means
full on and bit 4 of OFF_H full off (full off wins). PRE_SCALE only takes while SLEEP is set.
"""

from __future__ import annotations

MODE1, MODE2, PRE_SCALE = 0x00, 0x01, 0xFE
LED0_ON_L = 0x06
LAST_LED = LED0_ON_L + 4 * 16 - 1  # 0x45
ALL_LED_ON_L, ALL_LED_OFF_H = 0xFA, 0xFD
RESTART, SLEEP, AI, ALLCALL = 0x80, 0x10, 0x20, 0x01
OUTDRV = 0x04
FULL = 0x10  # bit 4 of LEDn_ON_H (full on) and LEDn_OFF_H (full off)
MODE1_POWER_ON, MODE2_POWER_ON, PRE_SCALE_POWER_ON = 0x11, 0x04, 0x1E
DEFAULT_ADDRESS = 0x40
OSCILLATOR_HZ = 25_000_000.0


def prescale_for(frequency: float, oscillator: float = OSCILLATOR_HZ) -> int:
    value = round(oscillator / (4096.0 * frequency)) - 1
    if not 3 <= value <= 255:
        raise ValueError(f"{frequency} Hz is outside what a PCA9685 makes (about 24 to 1526 Hz)")
    return value


def frequency_for(prescale: int, oscillator: float = OSCILLATOR_HZ) -> float:
    """The PWM frequency a prescale value makes."""
    return oscillator / (4096.0 * (prescale + 1))
