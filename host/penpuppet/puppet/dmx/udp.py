"""The socket a network DMX output sends on: one destination (a host, or a multicast group),
connected, so that the system's word on a frame that did not arrive (no route, the host
unreachable, nothing receiving on its port) comes back to the next send and is said in one line.
A destination that cannot be found or reached at the start is a ``DeviceError``: the network's
problem, naming the host, the puppet no part of it.
"""

from __future__ import annotations

import errno
import ipaddress
import socket

from penpuppet.puppet.errors import DeviceError, OutputLost

WHY = {
    errno.ECONNREFUSED: "nothing receives on that port",
    errno.ENETUNREACH: "no route to that network (is the network up?)",
    errno.EHOSTUNREACH: "the host does not answer",
    errno.EHOSTDOWN: "the host is down",
    errno.EADDRNOTAVAIL: "no interface has that address",
    errno.EPERM: "a firewall refuses it",
    errno.EACCES: "a broadcast address needs permission",
}
MULTICAST_WHY = (
    "no route for multicast: give the output a HOST, or add one "
    "(ip route add 239.255.0.0/16 dev IFACE)"
)


def is_multicast(address: str) -> bool:
    try:
        return ipaddress.IPv4Address(address).is_multicast
    except ValueError:
        return False


def resolve(host: str, port: int, spec: str) -> str:
    """The IPv4 address of ``host`` (a name or an address)."""
    try:
        found = socket.getaddrinfo(host, port, socket.AF_INET, socket.SOCK_DGRAM)
    except (socket.gaierror, UnicodeError) as e:
        why = e.strerror if isinstance(e, socket.gaierror) else "not a host name"
        raise DeviceError(f"{spec}: cannot find host {host!r} ({why})") from None
    return str(found[0][4][0])


class UdpSender:
    """One destination. ``interface``: the address of the interface multicast leaves by (the
    system's route for the group by default)."""

    def __init__(
        self,
        spec: str,
        host: str,
        port: int,
        *,
        interface: str | None = None,
        ttl: int = 8,
        broadcast: bool = False,
    ) -> None:
        self.spec, self.host, self.port = spec, host, port
        self.interface, self.ttl, self.broadcast = interface, ttl, broadcast
        self.address: str | None = None
        self.sock: socket.socket | None = None
        self.sent = 0

    @property
    def where(self) -> str:
        return f"{self.address or self.host}:{self.port}"

    def open(self, probe: bytes | None = None) -> None:
        """Open and connect; with ``probe`` (a frame already sent, so safe to send again), send
        it and refuse to open when the system says at once that it cannot arrive."""
        self.close()
        self.address = resolve(self.host, self.port, self.spec)
        multicast = is_multicast(self.address)
        sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        try:
            if multicast:
                sock.setsockopt(socket.IPPROTO_IP, socket.IP_MULTICAST_TTL, self.ttl)
                sock.setsockopt(socket.IPPROTO_IP, socket.IP_MULTICAST_LOOP, 1)
                if self.interface:
                    sock.setsockopt(
                        socket.IPPROTO_IP, socket.IP_MULTICAST_IF, socket.inet_aton(self.interface)
                    )
            if self.broadcast:
                sock.setsockopt(socket.SOL_SOCKET, socket.SO_BROADCAST, 1)
            sock.connect((self.address, self.port))
            if probe is not None:
                sock.send(probe)
                self.sent += 1
                pending = sock.getsockopt(socket.SOL_SOCKET, socket.SO_ERROR)
                if pending:
                    raise OSError(pending, "")
        except OSError as e:
            sock.close()
            raise DeviceError(f"{self.spec}: {self.problem(e, multicast)}") from None
        self.sock = sock

    def problem(self, e: OSError, multicast: bool = False) -> str:
        if multicast and e.errno == errno.ENETUNREACH:
            why = MULTICAST_WHY
        else:
            why = WHY.get(e.errno or 0) or e.strerror or str(e)
        return f"cannot send to {self.where}: {why}"

    def send(self, data: bytes | bytearray) -> None:
        """Send one datagram; one the system refuses loses the output (the loop reconnects)."""
        if self.sock is None:
            raise OutputLost(f"{self.spec}: the socket is closed")
        try:
            self.sock.send(data)
        except OSError as e:
            raise OutputLost(self.problem(e, is_multicast(self.address or ""))) from None
        self.sent += 1

    def close(self) -> None:
        if self.sock is not None:
            self.sock.close()
            self.sock = None
