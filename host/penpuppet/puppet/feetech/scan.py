"""Looking for servos on a Feetech bus (``penpuppet scan``): a bus that does not wait long for
an absent ID, and the model a ping's answer names."""

from __future__ import annotations

from penpuppet.puppet.feetech.bus import FeetechBus
from penpuppet.puppet.feetech.tables import BY_NUMBER, MODELS, Model


def scan_bus(port: str, baud: int, model: str) -> FeetechBus:
    """A bus to ping every ID on (not yet open)."""
    # 3 tries a servo; the SDK would wait about 34 ms for every absent ID where a servo
    # answers within a millisecond: 5 ms, longer if replies come late
    return FeetechBus(port, baud, MODELS[model], retries=2, reply_ms=5.0)


def model_of(number: int) -> Model | None:
    """The model a ping's model number names, or None for a family we do not speak."""
    model = BY_NUMBER.get(number)
    if model is None:  # read in the other family's byte order (STS little, SCS big)
        model = BY_NUMBER.get(((number & 0xFF) << 8) | (number >> 8))
    return model
