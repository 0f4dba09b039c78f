"""``--output artnet:HOST[:UNIVERSE[:PORT]]``: DMX512 over Art-Net to one node (or a broadcast
address such as 2.255.255.255), for a lighting network's DMX servo decoders.

UNIVERSE is the 15-bit port-address, 0..32767 (net, sub-net and universe: 0 unless given); PORT
is 6454 unless given. A channel's address is its DMX slot (1..512) and the puppet's ``bits``
(8 or 16) its width (``puppet/dmx/slots.py``); the rate is the puppet's (44 Hz by default).
``driver.py`` is the back-end, ``sim.py`` its twin: a node on loopback.
"""

from __future__ import annotations

from penpuppet.puppet.artnet.driver import PORT, ArtnetBackend
from penpuppet.puppet.dmx import slots
from penpuppet.puppet.model import Puppet

USAGE = "artnet:HOST[:UNIVERSE[:PORT]]"


def parse_spec(spec: str) -> tuple[str, int, int]:
    """``artnet:HOST[:UNIVERSE[:PORT]]`` -> (host, universe, port)."""
    parts = spec.split(":")
    if parts[0] != "artnet" or not 2 <= len(parts) <= 4 or not parts[1]:
        raise ValueError(f"{spec!r}: expected {USAGE}")
    universe, port = 0, PORT
    if len(parts) >= 3:
        if not parts[2].isdigit() or not 0 <= int(parts[2]) <= 32767:
            raise ValueError(f"{spec!r}: the universe is a number from 0 to 32767")
        universe = int(parts[2])
    if len(parts) == 4:
        if not parts[3].isdigit() or not 1 <= int(parts[3]) <= 65535:
            raise ValueError(f"{spec!r}: the port is a number from 1 to 65535")
        port = int(parts[3])
    return parts[1], universe, port


def open_backend(spec: str, puppet: Puppet) -> ArtnetBackend:
    host, universe, port = parse_spec(spec)
    return ArtnetBackend(
        host,
        universe,
        port,
        [c.address for c in puppet.channels],
        slots.widths(puppet),
        puppet.minimum.tolist(),
        puppet.maximum.tolist(),
        spec=spec,
    )


DESCRIPTOR = slots.descriptor("artnet", USAGE, open_backend)
