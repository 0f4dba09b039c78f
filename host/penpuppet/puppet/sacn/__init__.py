"""``--output sacn:UNIVERSE[@HOST[:PORT]]``: DMX512 over E1.31 (streaming ACN), for a lighting
network's DMX servo decoders, or anything else that takes sACN.

UNIVERSE is 1..63999; without HOST the frames go to the universe's multicast group
(239.255.hi.lo, by the system's route for it), with one (a name, an address, or another
multicast group) to that host alone; PORT is 5568 unless given. A channel's address is its DMX
slot (1..512) and the puppet's ``bits`` (8 or 16) its width (``puppet/dmx/slots.py``); the rate
is the puppet's (44 Hz by default). ``driver.py`` is the back-end, ``sim.py`` its twin: a
receiver on loopback.
"""

from __future__ import annotations

from penpuppet.puppet.dmx import slots
from penpuppet.puppet.model import Puppet
from penpuppet.puppet.sacn.driver import PORT, SacnBackend

USAGE = "sacn:UNIVERSE[@HOST[:PORT]]"


def parse_spec(spec: str) -> tuple[int, str | None, int]:
    """``sacn:UNIVERSE[@HOST[:PORT]]`` -> (universe, host or None for multicast, port)."""
    kind, _, rest = spec.partition(":")
    universe_text, at, target = rest.partition("@")
    if kind != "sacn" or not universe_text:
        raise ValueError(f"{spec!r}: expected {USAGE}")
    if not universe_text.isdigit() or not 1 <= int(universe_text) <= 63999:
        raise ValueError(f"{spec!r}: the universe is a number from 1 to 63999")
    host: str | None = None
    port = PORT
    if at:
        host, colon, port_text = target.partition(":")
        if not host:
            raise ValueError(f"{spec!r}: expected a host after @ ({USAGE})")
        if colon and not (port_text.isdigit() and 1 <= int(port_text) <= 65535):
            raise ValueError(f"{spec!r}: the port is a number from 1 to 65535")
        port = int(port_text) if colon else PORT
    return int(universe_text), host, port


def open_backend(spec: str, puppet: Puppet) -> SacnBackend:
    universe, host, port = parse_spec(spec)
    return SacnBackend(
        universe,
        host,
        port,
        [c.address for c in puppet.channels],
        slots.widths(puppet),
        puppet.minimum.tolist(),
        puppet.maximum.tolist(),
        spec=spec,
    )


DESCRIPTOR = slots.descriptor("sacn", USAGE, open_backend)
