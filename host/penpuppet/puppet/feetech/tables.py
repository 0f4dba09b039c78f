"""Feetech control tables as data (after LeRobot's ``motors/feetech/tables.py``).

Addresses below ``EEPROM_END`` are EEPROM: writes there only stick while Lock is 0. STS servos
are little-endian with 4096 steps a turn, SCS big-endian with 1024. STS fields that carry a sign
use sign-magnitude (bit 15 for positions and speeds).
"""

from __future__ import annotations

from dataclasses import dataclass, field

EEPROM_END = 40

COMMON = {
    "firmware_major": (0, 1),
    "firmware_minor": (1, 1),
    "model_number": (3, 2),
    "id": (5, 1),
    "baud_rate": (6, 1),
    "return_delay": (7, 1),
    "status_return_level": (8, 1),
    "min_angle_limit": (9, 2),
    "max_angle_limit": (11, 2),
    "max_temperature": (13, 1),
    "torque_enable": (40, 1),
    "acceleration": (41, 1),
    "goal_position": (42, 2),
    "goal_time": (44, 2),
    "goal_speed": (46, 2),
    "present_position": (56, 2),
    "present_speed": (58, 2),
    "present_load": (60, 2),
    "present_voltage": (62, 1),
    "present_temperature": (63, 1),
    "moving": (66, 1),
}


@dataclass(frozen=True)
class Model:
    name: str
    number: int
    big_endian: bool
    resolution: int
    lock_address: int
    registers: dict[str, tuple[int, int]] = field(default_factory=dict)
    sync_read: bool = True
    max_speed: float = 3400.0  # steps per second at goal speed 0 (as fast as it goes)
    span_deg: float = 360.0  # the degrees its ``resolution`` steps cover

    @property
    def steps_per_degree(self) -> float:
        return self.resolution / self.span_deg

    def address(self, name: str) -> int:
        return self.registers[name][0]

    def size(self, name: str) -> int:
        return self.registers[name][1]

    @property
    def centre(self) -> int:
        return self.resolution // 2

    def encode(self, value: int, size: int) -> bytes:
        return int(value).to_bytes(size, "big" if self.big_endian else "little")

    def decode(self, data: bytes) -> int:
        return int.from_bytes(data, "big" if self.big_endian else "little")


STS3215 = Model(
    "sts3215",
    777,
    False,
    4096,
    55,
    {
        **COMMON,
        "homing_offset": (31, 2),
        "operating_mode": (33, 1),
        "lock": (55, 1),
        "torque_limit": (48, 2),
        "present_current": (69, 2),
    },
)
SCS0009 = Model(
    "scs0009",
    1284,
    True,
    1024,
    48,
    {**COMMON, "lock": (48, 1)},
    sync_read=False,
    max_speed=1000.0,
    span_deg=300.0,
)
MODELS = {m.name: m for m in (STS3215, SCS0009)}
BY_NUMBER = {m.number: m for m in MODELS.values()}

# Baud-rate register index -> bits per second (indices 0-4 agree across sources; see the notes).
BAUD_INDEX = {
    0: 1_000_000,
    1: 500_000,
    2: 250_000,
    3: 128_000,
    4: 115_200,
    5: 57_600,
    6: 38_400,
    7: 19_200,
}
SDK_BAUDS = (4800, 9600, 14400, 19200, 38400, 57600, 115200, 128000, 250000, 500000, 1000000)


def sign_magnitude(value: int, bit: int = 15) -> int:
    """A signed host value as Feetech stores it: the sign in ``bit``, not two's complement."""
    return (-value) | (1 << bit) if value < 0 else value


def from_sign_magnitude(raw: int, bit: int = 15) -> int:
    return -(raw & ~(1 << bit)) if raw & (1 << bit) else raw


def magnitude(raw: int, bit: int = 15) -> int:
    """A sign-magnitude register's value without its sign (a position: the steps from 0)."""
    return raw & ((1 << bit) - 1)
