"""The serial-port outputs' ports: specs of the form ``KIND:PORT[@BAUD]``, and a port held by
one program at a time."""

from __future__ import annotations

import errno
import fcntl
from typing import Any

from penpuppet.fileio.devices import busy


def parse_serial_spec(spec: str, kind: str, default_baud: int) -> tuple[str, int]:
    """``KIND:PORT[@BAUD]`` -> (port, baud), with a message naming the spec when it is wrong."""
    given, _, rest = spec.partition(":")
    if given != kind or not rest:
        raise ValueError(f"{spec!r}: expected {kind}:PORT[@BAUD]")
    port, _, baud = rest.partition("@")
    try:
        return port, int(baud) if baud else default_baud
    except ValueError:
        raise ValueError(f"{spec!r}: the baud rate is a number") from None


def exclusive(serial: Any, path: str) -> str | None:
    """Lock an open pyserial port for this program alone (as pyserial's ``exclusive`` does, and
    so with the programs that use it): two programs writing one bus would each be sending
    half the frames. None when it is ours; else the line that says who holds it."""
    try:
        fcntl.flock(serial.fileno(), fcntl.LOCK_EX | fcntl.LOCK_NB)
    except OSError as e:
        if e.errno in (errno.EWOULDBLOCK, errno.EAGAIN):
            return busy(path)
        return None  # a port that cannot be locked at all (not every driver can): as it is
    return None
