"""OSC in and replies out (``host/docs/osc.md`` is the address space), over UDP.

``OscServer`` binds where it is told (loopback unless told otherwise), reads datagrams on its own
thread, decodes them with python-osc and checks each message against the address space: a
packet that is not OSC, a bundle too deep, a type the space does not use, arguments of the wrong
kind: each is counted and dropped, never raised. An address the space does not name is counted
and ignored. What is good goes into a bounded queue that ``serve``'s loop takes from at its own
pace; a full queue drops the newest and counts it, so a flood costs the loop nothing but the
packets it could not keep. Replies go back to the sender's address, QLab's way: to
``/reply`` + the address asked, one string of JSON ``{"address", "status", "data"}``; queries
(``status``, ``cues``) and ``replies`` itself always reply, commands when the sender asked for
replies (``/penpuppet/replies 1``).
"""

from __future__ import annotations

import contextlib
import json
import math
import queue
import socket
import threading
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

PREFIX = "/penpuppet"
QUEUE = 256  # commands waiting for the loop; one more is dropped (and counted)
REPLY_CLIENTS = 16  # senders that asked for replies, remembered at once
MAX_DEPTH = 8  # bundles inside bundles
TYPES = frozenset("ifdhsTFN")  # the argument types the address space uses
DEFAULT_PORT = 53100  # QLab's own is 53000: both on one machine

Address = tuple[str, int]


def _text(v: Any) -> bool:
    return isinstance(v, str) and 0 < len(v) <= 1024


def _number(v: Any) -> bool:
    return isinstance(v, int | float) and not isinstance(v, bool) and math.isfinite(v)


# each command: the checks of its arguments, one list per form it may take; and whether it is
# a query (always answered)
SPACE: dict[str, tuple[tuple[tuple[Callable[[Any], bool], ...], ...], bool]] = {
    "go": (((_text,),), False),
    "stop": (((), (_text,)), False),
    "play": (((),), False),
    "pause": (((),), False),
    "seek": (((_number,),), False),
    "load": (((_text,),), False),
    "channel": (((_text, _number),), False),
    "release": (((), (_text,)), False),
    "replies": (((_number,), (lambda v: isinstance(v, bool),)), False),
    "status": (((),), True),
    "cues": (((),), True),
}


# the commands a character of the show may be named in: /penpuppet/CHARACTER/go wave
FOR_CHARACTER = frozenset({"go", "stop", "channel", "release", "cues"})


@dataclass(frozen=True)
class Command:
    name: str  # the address after /penpuppet/ (and after the character's name)
    args: tuple[Any, ...]
    sender: Address
    query: bool
    character: str | None = None  # None: the show's first character (its only one, often)

    @property
    def address(self) -> str:
        at = "" if self.character is None else f"/{self.character}"
        return f"{PREFIX}{at}/{self.name}"


@dataclass
class Counts:
    received: int = 0  # datagrams
    accepted: int = 0  # commands queued for the loop
    malformed: int = 0  # not OSC, too deep, an unknown type
    ignored: int = 0  # an address the space does not name
    refused: int = 0  # a known address with arguments it does not take
    dropped: int = 0  # the queue was full

    def as_dict(self) -> dict[str, int]:
        return dict(vars(self))


def parse_listen(text: str, port: int | None = None) -> Address:
    """``ADDR[:PORT]`` (``[v6]:PORT`` for IPv6) with ``port`` where it gives none; ValueError
    saying what is wrong."""
    host, given = text, None
    if text.startswith("["):
        host, _, rest = text[1:].partition("]")
        if rest:
            if not rest.startswith(":"):
                raise ValueError(f"expected [ADDR]:PORT, got {text!r}")
            given = rest[1:]
    elif text.count(":") == 1:
        host, given = text.split(":")
    if given is not None:
        if not given.isdigit() or not 0 <= int(given) <= 65535:
            raise ValueError(f"expected a port from 0 to 65535, got {given!r}")
        if port is not None and int(given) != port:
            raise ValueError(f"--listen {text} and --osc {port} name two ports")
        port = int(given)
    if not host:
        raise ValueError(f"expected an address to listen on, got {text!r}")
    return host, DEFAULT_PORT if port is None else port


def check(name: str, args: tuple[Any, ...]) -> bool:
    forms, _ = SPACE[name]
    return any(
        len(f) == len(args) and all(ok(a) for ok, a in zip(f, args, strict=True)) for f in forms
    )


class OscServer:
    """The OSC socket and its reading thread; ``take`` gives the loop what came."""

    def __init__(self, listen: Address, queue_size: int = QUEUE) -> None:
        # the control extra: loaded with a server only, so the rest runs without it
        from pythonosc import osc_bundle, osc_message
        from pythonosc.osc_message_builder import OscMessageBuilder

        self._bundle, self._message, self._builder = osc_bundle, osc_message, OscMessageBuilder
        host, port = listen
        try:
            info = socket.getaddrinfo(host, port, type=socket.SOCK_DGRAM)[0]
        except socket.gaierror as e:
            raise OSError(f"--listen {host}: not an address here ({e.strerror})") from None
        self.sock = socket.socket(info[0], socket.SOCK_DGRAM)
        try:
            self.sock.bind(info[4])
        except OSError as e:
            self.sock.close()
            raise OSError(f"cannot listen on {host}:{port}: {e.strerror or e}") from None
        self.sock.settimeout(0.2)  # so that close() is seen
        self.address: Address = self.sock.getsockname()[:2]
        self.counts = Counts()
        self.queue: queue.Queue[Command] = queue.Queue(queue_size)
        self.arrived = threading.Event()  # something was queued since the loop last looked
        self._replying: dict[Address, None] = {}  # senders that asked, oldest first
        self._lock = threading.Lock()  # the senders, asked by both threads
        self._closed = threading.Event()
        self._thread = threading.Thread(target=self._run, name="penpuppet-osc", daemon=True)
        self._thread.start()

    # -- the loop's side ---------------------------------------------------------------------------

    def take(self, limit: int) -> list[Command]:
        """At most ``limit`` commands, oldest first."""
        self.arrived.clear()
        out: list[Command] = []
        while len(out) < limit:
            try:
                out.append(self.queue.get_nowait())
            except queue.Empty:
                break
        if not self.queue.empty():
            self.arrived.set()
        return out

    def reply(self, command: Command, status: str, data: Any = None) -> None:
        """Answer ``command`` where it came from, if it is a query or its sender asked."""
        with self._lock:
            if command.name == "replies":
                self._replying.pop(command.sender, None)
                if command.args[0]:
                    self._replying[command.sender] = None
                    while len(self._replying) > REPLY_CLIENTS:
                        del self._replying[next(iter(self._replying))]
            asked = command.query or command.name == "replies"  # always answered
            if not (asked or command.sender in self._replying):
                return
        self.send(command.sender, f"/reply{command.address}", reply_text(command, status, data))

    def send(self, to: Address, address: str, *args: Any) -> None:
        b = self._builder(address)
        for a in args:
            b.add_arg(a)
        with contextlib.suppress(OSError):  # a sender gone: its reply is lost, nothing else
            self.sock.sendto(b.build().dgram, to)

    def close(self) -> None:
        self._closed.set()
        self._thread.join(timeout=2.0)
        self.sock.close()

    # -- the reading thread ---------------------------------------------------------------------

    def _run(self) -> None:
        while not self._closed.is_set():
            try:
                data, sender = self.sock.recvfrom(65536)
            except TimeoutError:
                continue
            except OSError:
                if self._closed.is_set():
                    return
                continue
            self.counts.received += 1
            self.handle(data, sender[:2])

    def handle(self, data: bytes, sender: Address) -> None:
        """One datagram: each message in it checked, and queued or counted."""
        try:
            messages = self._messages(data, 0)
        except Exception:  # whatever the datagram: python-osc's errors, or worse
            self.counts.malformed += 1
            return
        for address, args in messages:
            name = address[len(PREFIX) + 1 :] if address.startswith(PREFIX + "/") else ""
            character, _, own = name.rpartition("/")
            if character and not ("/" not in character and own in FOR_CHARACTER):
                own = ""  # a deeper address, or a command for the whole show
            if own not in SPACE:
                self.counts.ignored += 1
                continue
            command = Command(own, args, sender, SPACE[own][1], character or None)
            if not check(own, args):
                self.counts.refused += 1
                self.reply(command, "error", f"{command.address}: {usage(own)}")
                continue
            self.submit(command)

    def submit(self, command: Command) -> bool:
        """Queue ``command`` for the loop (from any thread: MIDI's too); False, counted, when
        the queue is full."""
        try:
            self.queue.put_nowait(command)
        except queue.Full:
            self.counts.dropped += 1
            return False
        self.counts.accepted += 1
        self.arrived.set()
        return True

    def _messages(self, data: bytes, depth: int) -> list[tuple[str, tuple[Any, ...]]]:
        if depth > MAX_DEPTH:
            raise ValueError("bundles too deep")
        if self._bundle.OscBundle.dgram_is_bundle(data):
            bundle = self._bundle.OscBundle(data)
            out: list[tuple[str, tuple[Any, ...]]] = []
            for i in range(bundle.num_contents):
                content = bundle.content(i)
                out += self._messages(content.dgram, depth + 1)
            return out
        if not self._message.OscMessage.dgram_is_message(data):
            raise ValueError("not an OSC message")
        _type_tags(data)  # before python-osc reads them: it only warns of unknown ones
        message = self._message.OscMessage(data)
        return [(message.address, tuple(message.params))]


def _type_tags(data: bytes) -> None:
    """Raise ValueError unless every argument type of the message is one the space uses."""
    end = data.index(b"\0")
    start = (end + 4) & ~3  # the address, padded to four bytes
    if start >= len(data):
        return  # no arguments at all
    if data[start : start + 1] != b",":
        raise ValueError("no type tags")
    tags = data[start + 1 : data.index(b"\0", start)].decode("ascii")
    if not set(tags) <= TYPES:
        raise ValueError(f"argument types {tags!r}")


def usage(name: str) -> str:
    return {
        "go": "expected the name of a cue",
        "stop": "expected no argument or the name of a cue",
        "seek": "expected seconds (a finite number)",
        "load": "expected a show (a file or a bundled name)",
        "channel": "expected a channel's name and a finite value",
        "release": "expected no argument or a channel's name",
        "replies": "expected 1 or 0",
    }.get(name, "expected no argument")


def reply_text(command: Command, status: str, data: Any) -> str:
    return json.dumps({"address": command.address, "status": status, "data": data})


FLOAT32 = 3.4028234663852886e38  # the largest 32-bit float


class PoseOut:
    """Each frame's pose sent to another tool: ``/penpuppet/pose`` with one float per channel
    (``root_x``, ``root_y`` in rig units, then each joint's angle in degrees, in the rig's
    order), and ``/penpuppet/channels`` with their names at the start and once a second, so that
    a listener that comes late learns the order. Sent and forgotten: a listener that is not
    there costs nothing."""

    def __init__(self, to: Address, names: tuple[str, ...]) -> None:
        from pythonosc.osc_message_builder import OscMessageBuilder  # the control extra

        self._builder = OscMessageBuilder
        host, port = to
        try:
            info = socket.getaddrinfo(host, port, type=socket.SOCK_DGRAM)[0]
        except socket.gaierror as e:
            raise OSError(f"--osc-out {host}: not an address here ({e.strerror})") from None
        self.to = info[4]
        self.sock = socket.socket(info[0], socket.SOCK_DGRAM)
        self.names = names
        self.sent = 0
        self._named_at: float | None = None

    def send(self, values: Any, now: float) -> None:
        """``values``: the pose's channels as the cue engine gives them (radians for joints)."""
        if self._named_at is None or now - self._named_at >= 1.0:
            self._send("/penpuppet/channels", self.names)
            self._named_at = now
        shown = [float(v) for v in values[:2]] + [math.degrees(float(v)) for v in values[2:]]
        # an OSC float is 32 bits: a value past its range goes as its end, never a traceback
        self._send("/penpuppet/pose", [max(-FLOAT32, min(FLOAT32, v)) for v in shown])
        self.sent += 1

    def _send(self, address: str, args: Any) -> None:
        b = self._builder(address)
        for a in args:
            b.add_arg(a, "f" if isinstance(a, float) else "s")
        with contextlib.suppress(OSError):  # nobody listening, or the network down: not ours
            self.sock.sendto(b.build().dgram, self.to)

    def close(self) -> None:
        self.sock.close()
