"""``--output link:PORT[@BAUD]``: our own AVR puppet controller over a serial link
(``firmware/PROTOCOL.md``).

``protocol.py`` is the wire, ``driver.py`` the bus and the puppet back-end on it, and
``firmware.py`` runs the firmware itself on this machine behind a pty (``penpuppet sim link``).
Channel n drives pin n + 2; device units are microseconds of pulse, as for PWM boards.
"""

from __future__ import annotations

from penpuppet.puppet.backend import HOBBY_SERVO, BackendDescriptor
from penpuppet.puppet.link.driver import DEFAULT_BAUD, LinkBackend, LinkBus
from penpuppet.puppet.model import Puppet
from penpuppet.puppet.ports import parse_serial_spec


def parse_spec(spec: str) -> tuple[str, int]:
    """``link:PORT[@BAUD]`` -> (port, baud)."""
    return parse_serial_spec(spec, "link", DEFAULT_BAUD)


def open_backend(spec: str, puppet: Puppet) -> LinkBackend:
    return LinkBackend(LinkBus(*parse_spec(spec)), puppet.channels)


DESCRIPTOR = BackendDescriptor(
    name="link",
    usage="link:PORT[@BAUD]",
    open=open_backend,
    addresses=range(12),  # the firmware's channels
    defaults=lambda options: HOBBY_SERVO,
    rate_hz=100.0,  # a puppet file's rate if it gives none (its default puppet's is 50 Hz)
)
