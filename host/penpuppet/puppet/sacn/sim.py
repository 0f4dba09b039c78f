"""The sACN output's simulated twin: a receiver on loopback that decodes E1.31 data packets by
the standard's layout (``wire.py``, independently of the ``sacn`` package that makes them) and
keeps what a DMX node would (``puppet/dmx/receiver.py``); what is not a data packet it counts
and ignores.

``library_receiver`` is the ``sacn`` package's own receiver on loopback, for tests and the bench
to decode what was sent with the library too.
"""

from __future__ import annotations

import contextlib
import socket
import threading
import time
from typing import Any

from penpuppet.puppet.dmx.receiver import LOOPBACK, Frame, LoopbackReceiver
from penpuppet.puppet.sacn.wire import decode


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
