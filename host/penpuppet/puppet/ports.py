"""Output specs of the form ``KIND:PORT[@BAUD]`` for the serial-port outputs."""

from __future__ import annotations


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
