"""Puppet outputs: where poses go. ``open_output(spec, rig, settings)`` picks one by its spec.

- ``sim``: the simulated puppet (takes every pose, reports what it got);
- ``pca9685:BUS[:ADDR,...]``: PWM servo boards over I2C (``pca9685:sim`` is a simulated chip);
- ``feetech:PORT[@BAUD]``: Feetech STS/SCS bus servos (``penpuppet sim feetech`` emulates a bus);
- ``link:PORT[@BAUD]``: penpuppet's own firmware (``penpuppet sim link`` runs it behind a pty).

Every output but ``sim`` runs through the puppet's calibration and the safety layer.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

from penpuppet.puppet.errors import OutputError
from penpuppet.puppet.model import Puppet, default_puppet, puppets_of
from penpuppet.puppet.output import PuppetOutput
from penpuppet.puppet.sim import SimOutput
from penpuppet.rig import Rig

OUTPUTS = ("sim", "pca9685", "feetech", "link")
__all__ = ["OUTPUTS", "OutputError", "open_output", "puppet_for"]


def puppet_for(
    rig: Rig, backend: str, settings: Mapping[str, Any] | None = None, folder: str | None = None
) -> Puppet:
    """The show's puppet for a back-end, or the default one (a channel per joint)."""
    return puppets_of(rig, settings, folder).get(backend) or default_puppet(rig, backend)


def open_output(
    spec: str,
    rig: Rig,
    settings: Mapping[str, Any] | None = None,
    puppet: Puppet | None = None,
    folder: str | None = None,
) -> SimOutput | PuppetOutput:
    """The output a spec names; ``puppet`` (a calibrated one) overrides the show's settings."""
    if puppet is not None and puppet.backend != spec.split(":", 1)[0]:
        raise ValueError(f"the puppet is for {puppet.backend}, the output is {spec}")
    kind = spec.split(":", 1)[0]
    if kind == "sim":
        return SimOutput(rig)
    if kind == "pca9685":
        from penpuppet.puppet.pca9685 import OSCILLATOR_HZ, PCA9685Backend, open_bus, parse_spec

        bus_name, addresses = parse_spec(spec)
        puppet = puppet or puppet_for(rig, "pca9685", settings, folder)
        bus = open_bus(bus_name)
        backend = PCA9685Backend(
            bus,
            addresses,
            [c.address for c in puppet.channels],
            frequency=puppet.frequency_hz or 50.0,
            oscillator=puppet.oscillator_hz or OSCILLATOR_HZ,
            longest_us=max(c.maximum for c in puppet.channels),
        )
        try:
            return PuppetOutput(rig, puppet, backend).start()
        except OutputError:
            bus.close()
            raise
        except OSError as e:
            bus.close()
            raise OutputError(
                f"{spec}: the board does not answer ({e.strerror or e}); check the "
                "wiring, the power and the address (i2cdetect -y BUS)"
            ) from None
    if kind == "feetech":
        from penpuppet.puppet.feetech.bus import FeetechBackend, FeetechBus, parse_spec
        from penpuppet.puppet.feetech.tables import MODELS

        port, baud = parse_spec(spec)
        puppet = puppet or puppet_for(rig, "feetech", settings, folder)
        bus = FeetechBus(port, baud, MODELS[puppet.model or "sts3215"])
        backend = FeetechBackend(bus, [c.address for c in puppet.channels], puppet.channels)
        return PuppetOutput(rig, puppet, backend).start()
    if kind == "link":
        from penpuppet.puppet.link.driver import LinkBackend, LinkBus, parse_spec

        port, baud = parse_spec(spec)
        puppet = puppet or puppet_for(rig, "link", settings, folder)
        backend = LinkBackend(LinkBus(port, baud), puppet.channels)
        return PuppetOutput(rig, puppet, backend).start()
    raise ValueError(f"unknown output {spec!r}: this version drives {', '.join(OUTPUTS)}")
