"""``--output feetech:PORT[@BAUD]``: Feetech serial-bus servos (STS and SCS).

``protocol.py`` is the wire, ``tables.py`` the control tables, ``bus.py`` the bus through the
official SDK, ``backend.py`` the puppet back-end on it, ``sim.py`` the emulated bus
(``penpuppet sim feetech``), ``hand.py`` the scripted hand that moves its servos (``--hand``)
and ``contract.py`` the safety contract read off its wire. A puppet
names its servos' ``model``; channel addresses are servo IDs.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

from penpuppet.fileio import shown_value
from penpuppet.puppet.backend import Ask, BackendDescriptor, Bad, ChannelDefaults
from penpuppet.puppet.calibrate import calibrate_by_hand
from penpuppet.puppet.feetech.backend import FeetechBackend
from penpuppet.puppet.feetech.bus import FeetechBus
from penpuppet.puppet.feetech.tables import MODELS, SDK_BAUDS
from penpuppet.puppet.model import Puppet
from penpuppet.puppet.ports import parse_serial_spec

DEFAULT_MODEL = "sts3215"
# Feetech STS: 4096 steps a turn, +-90 degrees from the centre.
STS = ChannelDefaults(2048.0, 4096.0 / 360.0, 1024.0, 3072.0, 2400.0, 12000.0, 100.0)
# Feetech SCS0009: 1024 steps over 300 degrees.
SCS = ChannelDefaults(512.0, 1024.0 / 300.0, 205.0, 819.0, 600.0, 3000.0, 100.0)


def parse_spec(spec: str) -> tuple[str, int]:
    """``feetech:PORT[@BAUD]`` -> (port, baud); the baud one the SDK accepts."""
    port, baud = parse_serial_spec(spec, "feetech", 1_000_000)
    if baud not in SDK_BAUDS:
        raise ValueError(
            f"{spec!r}: Feetech buses run at one of {', '.join(map(str, SDK_BAUDS))} baud"
        )
    return port, baud


def open_bus(spec: str, puppet: Puppet) -> FeetechBus:
    """The bus of a spec, speaking the puppet's servo model (not yet open)."""
    port, baud = parse_spec(spec)
    return FeetechBus(port, baud, MODELS[puppet.options.get("model") or DEFAULT_MODEL])


def open_backend(spec: str, puppet: Puppet) -> FeetechBackend:
    return FeetechBackend(
        open_bus(spec, puppet), [c.address for c in puppet.channels], puppet.channels
    )


def calibrate(spec: str, puppet: Puppet, ask: Ask) -> Puppet:
    """By hand: each servo held at its centre, then moved through its range, read back."""
    return calibrate_by_hand(puppet, open_bus(spec, puppet), ask)


def check_options(data: Mapping[str, Any], where: str, bad: Bad) -> dict[str, Any]:
    model = data.get("model") or DEFAULT_MODEL
    if not isinstance(model, str) or model not in MODELS:
        bad(f"{where}.model", f"expected one of {', '.join(MODELS)}, got {shown_value(model)}")
    return {"model": model}


DESCRIPTOR = BackendDescriptor(
    name="feetech",
    usage="feetech:PORT[@BAUD]",
    open=open_backend,
    addresses=range(254),
    first_address=1,
    defaults=lambda options: SCS if options.get("model") == "scs0009" else STS,
    default_options={"model": DEFAULT_MODEL},
    rate_hz=STS.rate,
    options={"model": "only bus servos have a model"},
    check_options=check_options,
    calibrate=calibrate,
    readable=open_bus,
)
