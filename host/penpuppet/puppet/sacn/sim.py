"""The sACN output's simulated twin: a receiver on loopback that decodes E1.31 data packets by
the standard's layout (ANSI E1.31-2018 section 4, independently of the ``sacn`` package that
makes them) and keeps what a DMX node would (``puppet/dmx/receiver.py``).

Taken: data packets of level data (start code 0) whose every field is as E1.31 has it: the
root layer's preamble, identifier and vector, the framing layer's vector and lengths, a
universe 1..63999, the DMP layer's address type 0xA1, first address 0, increment 1 and a value
count that fits the packet. Anything else (discovery and sync packets, other start codes,
malformed or truncated ones) is counted and ignored.

``library_receiver`` is the ``sacn`` package's own receiver on loopback, for tests and the bench
to decode what was sent with the library too.
"""

from __future__ import annotations

import contextlib
import socket
import struct
import threading
import time
from typing import Any

from penpuppet.puppet.dmx.receiver import LOOPBACK, Frame, LoopbackReceiver

ACN_ID = b"ASC-E1.17\x00\x00\x00"
VECTOR_ROOT_DATA = 0x00000004
VECTOR_FRAMING_DATA = 0x00000002
VECTOR_DMP_SET_PROPERTY = 0x02
HEADER = 126  # bytes before slot 1


def _length(data: bytes, at: int) -> int:
    """A PDU's length from its flags-and-length field (the flags must be 0x7)."""
    (value,) = struct.unpack_from("!H", data, at)
    return value & 0x0FFF if value >> 12 == 0x7 else -1


def decode(data: bytes) -> Frame | None:
    """One E1.31 data packet, or None for anything else."""
    n = len(data)
    if n < HEADER or n > HEADER + 512:
        return None
    preamble, postamble = struct.unpack_from("!HH", data, 0)
    if preamble != 0x0010 or postamble != 0 or data[4:16] != ACN_ID:
        return None
    if _length(data, 16) != n - 16 or struct.unpack_from("!I", data, 18)[0] != VECTOR_ROOT_DATA:
        return None
    if _length(data, 38) != n - 38 or struct.unpack_from("!I", data, 40)[0] != VECTOR_FRAMING_DATA:
        return None
    priority, sequence, options, universe = (
        data[108],
        data[111],
        data[112],
        data[113] << 8 | data[114],
    )
    if priority > 200 or not 1 <= universe <= 63999:
        return None
    if _length(data, 115) != n - 115 or data[117] != VECTOR_DMP_SET_PROPERTY or data[118] != 0xA1:
        return None
    first, increment, count = struct.unpack_from("!HHH", data, 119)
    if first != 0 or increment != 1 or count != n - 125 or data[125] != 0:
        return None
    name = data[44:108].split(b"\x00", 1)[0].decode("utf-8", "replace")
    return Frame(
        universe=universe,
        sequence=sequence,
        slots=bytes(data[HEADER:]),
        terminated=bool(options & 0x40),
        priority=priority,
        source=name,
    )


class SacnReceiver(LoopbackReceiver):
    """``port`` 0 picks a free one; ``group`` (with ``port``) receives a multicast group on the
    loopback interface instead."""

    name = "sacn"

    def decode(self, data: bytes) -> Frame | None:
        return decode(data)


# -- the sacn package's own receiver, on loopback -------------------------------------------------


def library_receiver(port: int = 0, group: str | None = None) -> tuple[Any, LibrarySocket]:
    """The ``sacn`` package's ``sACNreceiver`` (its decoding, sequence and priority rules, its
    callbacks) on a socket of ours that binds loopback only (its own binds every interface),
    and stamps each datagram's arrival (``perf_counter``). Not yet started."""
    from sacn import sACNreceiver  # the control extra: tests and bench only

    sock = LibrarySocket(port, group)
    receiver = sACNreceiver(socket=sock)
    sock.listener = receiver._handler  # the receiver's handler, as the package wires its own
    return receiver, sock


class LibrarySocket:
    """The socket ``sACNreceiver`` reads (``sacn.receiving.receiver_socket_base``'s interface:
    start, stop, join and leave a multicast group; data and a periodic call to its listener)."""

    def __init__(self, port: int = 0, group: str | None = None) -> None:
        self.listener: Any = None
        self.arrivals: list[float] = []
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        if group is not None:
            self.sock.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
        self.sock.bind((group or LOOPBACK, port))
        self.sock.settimeout(0.05)
        self.port = int(self.sock.getsockname()[1])
        self._halt = threading.Event()
        self._thread: threading.Thread | None = None

    def start(self) -> None:
        self._halt.clear()
        self._thread = threading.Thread(target=self._run, name="sacn-receiver", daemon=True)
        self._thread.start()

    def _run(self) -> None:
        while not self._halt.is_set():
            self.listener.on_periodic_callback(time.time())
            try:
                data = self.sock.recv(2048)
            except TimeoutError:
                continue
            except OSError:
                return
            self.arrivals.append(time.perf_counter())
            self.listener.on_data(list(data), time.time())

    def stop(self) -> None:
        """Ends a started receiver and closes the socket (one never started: nothing, as the
        package's own socket does, since ``sACNreceiver.start`` stops first)."""
        if self._thread is None:
            return
        self._halt.set()
        self._thread.join(timeout=2.0)
        self._thread = None
        self.sock.close()

    def join_multicast(self, group: str) -> None:
        self.sock.setsockopt(
            socket.IPPROTO_IP,
            socket.IP_ADD_MEMBERSHIP,
            socket.inet_aton(group) + socket.inet_aton(LOOPBACK),
        )

    def leave_multicast(self, group: str) -> None:
        with contextlib.suppress(OSError):
            self.sock.setsockopt(
                socket.IPPROTO_IP,
                socket.IP_DROP_MEMBERSHIP,
                socket.inet_aton(group) + socket.inet_aton(LOOPBACK),
            )
