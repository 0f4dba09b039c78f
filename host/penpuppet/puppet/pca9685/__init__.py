"""``--output pca9685:BUS[:ADDR[,ADDR...]]``: PCA9685 PWM boards over I2C, for hobby servos.

BUS is the I2C bus number (``/dev/i2c-BUS``) or ``sim`` for the simulated chip; ADDR the boards'
addresses (default 0x40). Channel address ``16 * k + n`` is output n of the k-th board listed.
A puppet may give the board's measured ``oscillator_hz`` and the PWM ``frequency_hz``.
``registers.py`` is the chip, ``driver.py`` the boards and the back-end, ``sim.py`` the
simulated chip.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

from penpuppet.fileio import is_number, shown_value
from penpuppet.puppet.backend import HOBBY_SERVO, Ask, BackendDescriptor, Bad
from penpuppet.puppet.calibrate import calibrate_by_nudges
from penpuppet.puppet.model import Channel, Puppet
from penpuppet.puppet.pca9685.driver import PCA9685Backend, frequency_problem, open_bus
from penpuppet.puppet.pca9685.registers import DEFAULT_ADDRESS, OSCILLATOR_HZ

OPTIONS = (("oscillator_hz", 20e6, 30e6), ("frequency_hz", 24.0, 1526.0))  # and their ranges


def parse_spec(spec: str) -> tuple[str, list[int]]:
    """``pca9685:BUS[:ADDR[,ADDR...]]`` -> (bus, addresses)."""
    parts = spec.split(":")
    if parts[0] != "pca9685" or len(parts) not in (2, 3) or not parts[1]:
        raise ValueError(f"{spec!r}: expected pca9685:BUS[:ADDR[,ADDR...]] (BUS a number or sim)")
    bus = parts[1]
    if bus != "sim" and not bus.isdigit():
        raise ValueError(f"{spec!r}: the bus is an I2C bus number or sim, not {bus!r}")
    addresses = [DEFAULT_ADDRESS]
    if len(parts) == 3:
        try:
            addresses = [int(a, 0) for a in parts[2].split(",")]
        except ValueError:
            raise ValueError(f"{spec!r}: addresses are numbers like 0x40") from None
        bad = [a for a in addresses if not 0x40 <= a <= 0x7F or a == 0x70]
        if bad or len(set(addresses)) != len(addresses):
            raise ValueError(f"{spec!r}: board addresses are distinct, 0x40..0x7F, not 0x70")
    return bus, addresses


def open_backend(spec: str, puppet: Puppet) -> PCA9685Backend:
    bus_name, addresses = parse_spec(spec)
    return PCA9685Backend(
        open_bus(bus_name),
        addresses,
        [c.address for c in puppet.channels],
        frequency=puppet.options.get("frequency_hz") or 50.0,
        oscillator=puppet.options.get("oscillator_hz") or OSCILLATOR_HZ,
        longest_us=max(c.maximum for c in puppet.channels),
        spec=spec,
    )


def calibrate(spec: str, puppet: Puppet, ask: Ask) -> Puppet:
    """Each channel nudged to its centre and its ends (the servos cannot say where they are)."""
    bus_name, addresses = parse_spec(spec)
    pwm = PCA9685Backend(open_bus(bus_name), addresses, [c.address for c in puppet.channels])
    return calibrate_by_nudges(puppet, pwm, ask)


def check_options(data: Mapping[str, Any], where: str, bad: Bad) -> dict[str, Any]:
    options: dict[str, Any] = {}
    for key, lo, hi in OPTIONS:
        v = data.get(key)
        if v is not None and not (is_number(v, hi) and lo <= v <= hi):
            bad(f"{where}.{key}", f"expected {lo:g} to {hi:g}, got {shown_value(v)}")
        elif v is not None:
            options[key] = float(v)
    return options


def check_frequency(
    options: Mapping[str, Any],
    channels: Sequence[Channel],
    places: Sequence[int],
    data: Mapping[str, Any],
    where: str,
    bad: Bad,
) -> None:
    """The PWM period must hold the longest pulse of every channel (and a gap after it)."""
    given = data.get("frequency_hz")
    if not channels or (given is not None and "frequency_hz" not in options):
        return  # (a frequency that is not one is said already)
    frequency = options.get("frequency_hz") or 50.0
    longest = max(channels, key=lambda c: c.maximum)
    problem = frequency_problem(frequency, longest.maximum)
    if problem:
        at = f"{where}.frequency_hz" if given is not None else where
        bad(at, f"{problem} (channel {longest.address}'s maximum)")


DESCRIPTOR = BackendDescriptor(
    name="pca9685",
    usage="pca9685:BUS[:ADDR,...]",
    open=open_backend,
    addresses=range(16 * 62),
    defaults=lambda options: HOBBY_SERVO,
    rate_hz=HOBBY_SERVO.rate,
    options={key: "only PCA9685 puppets have one" for key, _, _ in OPTIONS},
    check_options=check_options,
    check_channels=check_frequency,
    calibrate=calibrate,
)
