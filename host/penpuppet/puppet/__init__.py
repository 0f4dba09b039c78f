"""Puppet outputs: where poses go. ``open_output(spec, rig, puppets)`` picks one by its spec.

- ``sim``: the simulated puppet (takes every pose, reports what it got);
- ``pca9685:BUS[:ADDR,...]``: PWM servo boards over I2C (``pca9685:sim`` is a simulated chip);
- ``feetech:PORT[@BAUD]``: Feetech STS/SCS bus servos (``penpuppet sim feetech`` emulates a bus);
- ``link:PORT[@BAUD]``: penpuppet's own firmware (``penpuppet sim link`` runs it behind a pty);
- ``sacn:UNIVERSE[@HOST[:PORT]]``: DMX512 over E1.31 (multicast, or unicast to HOST);
- ``artnet:HOST[:UNIVERSE[:PORT]]``: DMX512 over Art-Net (the DMX code both share: ``dmx/``).

Every output but ``sim`` runs through the puppet's calibration and the safety layer. Each output
is a folder here whose package exports one ``DESCRIPTOR`` (``puppet/backend.py``); ``OUTPUTS``
names them, and a folder is imported only when its output is used (as pip's ``commands_dict``).
Adding an output is adding its folder and its line in ``OUTPUTS`` (``names.py``). This module is
light (the table and the errors); the rest (``table.py``) loads when first asked for.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

from penpuppet.puppet.errors import OutputError
from penpuppet.puppet.names import OUTPUTS

if TYPE_CHECKING:
    from penpuppet.puppet.table import (
        default_puppet,
        descriptor,
        descriptors,
        open_output,
        puppet_backends,
    )

__all__ = [
    "OUTPUTS",
    "OutputError",
    "default_puppet",
    "descriptor",
    "descriptors",
    "open_output",
    "puppet_backends",
]
_TABLE = {"default_puppet", "descriptor", "descriptors", "open_output", "puppet_backends"}


def __getattr__(name: str) -> Any:
    if name in _TABLE:
        from penpuppet.puppet import table  # numpy and the output loop: not for the CLI's help

        return getattr(table, name)
    raise AttributeError(f"module 'penpuppet.puppet' has no attribute {name!r}")
