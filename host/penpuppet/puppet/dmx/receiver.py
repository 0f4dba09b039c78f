"""The loopback receiver the network DMX outputs' simulated twins are built on.

It binds where it is told (127.0.0.1 and a free port by default; a multicast group joined on
the loopback interface only), decodes each datagram with its protocol's decoder (the twin's
``decode``), and keeps per universe the values it holds, the frames taken, the sequence gaps
(frames lost between two taken), the frames out of order (dropped, as receivers drop them) and
whether its sources ended their streams. Each source (sACN's CID; Art-Net has one) has its own
sequence; the values held are the highest priority source's, the latest's of equals, as a node
takes them; sACN's preview data is counted and not taken. What it cannot decode it counts and
ignores. ``Faults`` makes the
network lose and reorder datagrams before they are decoded, with a seeded generator.
"""

from __future__ import annotations

import contextlib
import random
import socket
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass, field

LOOPBACK = "127.0.0.1"
OUT_OF_ORDER = 20  # a sequence number this far behind the last (or the same): late, dropped
LOSS_S = 2.5  # a source silent this long is gone (E1.31's network data loss timeout)
RECEIVE_BUFFER = 4 << 20  # bytes: some thousands of full frames


@dataclass(frozen=True)
class Frame:
    """One decoded DMX frame."""

    universe: int
    sequence: int  # 0..255; 0 means "no sequence" for Art-Net
    slots: bytes  # slot 1 first
    terminated: bool = False  # sACN: the source ends its stream
    priority: int = 100
    source: str = ""
    cid: bytes = b""  # sACN: the source's component identifier (16 bytes), who sent it
    preview: bool = False  # sACN: Preview_Data, for a visualiser, not for live output


@dataclass(frozen=True)
class Faults:
    drop: float = 0.0  # the share of datagrams lost
    reorder: float = 0.0  # the share held back and delivered after the next one
    seed: int = 0


@dataclass
class SourceState:
    """One source of a universe (sACN: by its CID; Art-Net has one)."""

    sequence: int
    priority: int
    slots: bytes
    heard: float


@dataclass
class UniverseState:
    slots: bytes = (
        b""  # the values it holds: the highest priority source's (the latest's of equals)
    )
    frames: int = 0  # taken (in order)
    gaps: int = 0  # frames missing between two taken (each source's sequence its own)
    out_of_order: int = 0
    previews: int = 0  # sACN preview data: for a visualiser, not taken as values
    terminated: bool = False  # every source ended its stream
    sequence: int | None = None  # the last taken frame's
    arrivals: list[float] = field(default_factory=list)  # perf_counter of each taken frame
    sources: dict[bytes, SourceState] = field(default_factory=dict)


class LoopbackReceiver:
    """Receives on a thread until ``close``; ``wait`` blocks (bounded) until a condition holds."""

    name = "dmx"
    sequence_wraps_to = 0  # the number after 255 (Art-Net skips 0: it means "no sequence")

    def __init__(
        self,
        port: int = 0,
        *,
        host: str = LOOPBACK,
        group: str | None = None,
        faults: Faults = Faults(),
        keep_arrivals: int = 100_000,
    ) -> None:
        self.faults = faults
        self._rng = random.Random(faults.seed)
        self._held: bytes | None = None
        self.keep_arrivals = keep_arrivals
        self.universes: dict[int, UniverseState] = {}
        self.datagrams = 0
        self.ignored = 0  # datagrams that were not frames of its protocol
        self.dropped = 0  # lost by the injected faults
        self.taken: Callable[[Frame, float], None] | None = None  # told each frame taken
        self._cond = threading.Condition()
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        # room for a burst (a test's frames sent back to back, a busy machine's late reads):
        # a node on loopback loses nothing the network did not (the system caps it at its max)
        with contextlib.suppress(OSError):
            self.sock.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, RECEIVE_BUFFER)
        if group is not None:
            self.sock.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
            self.sock.bind((group, port))
            self.sock.setsockopt(
                socket.IPPROTO_IP,
                socket.IP_ADD_MEMBERSHIP,
                socket.inet_aton(group) + socket.inet_aton(LOOPBACK),
            )
        else:
            self.sock.bind((host, port))
        self.sock.settimeout(0.05)
        self.port = int(self.sock.getsockname()[1])
        self._halt = threading.Event()
        self._thread = threading.Thread(target=self._run, name=f"{self.name}-sim", daemon=True)
        self._thread.start()

    # -- the protocol's part -----------------------------------------------------------------

    def decode(self, data: bytes) -> Frame | None:  # pragma: no cover - each twin has its own
        raise NotImplementedError

    # -- receiving ---------------------------------------------------------------------------

    def _run(self) -> None:
        while not self._halt.is_set():
            try:
                data = self.sock.recv(2048)
            except TimeoutError:
                continue
            except OSError:  # closed
                return
            self.feed(data, time.perf_counter())

    def feed(self, data: bytes, at: float) -> None:
        """One datagram as the network delivers it (after the injected faults)."""
        self.datagrams += 1
        f = self.faults
        if f.drop and self._rng.random() < f.drop:
            self.dropped += 1
            return
        if self._held is None and f.reorder and self._rng.random() < f.reorder:
            self._held = data
            return
        self._take(data, at)
        if self._held is not None:
            held, self._held = self._held, None
            self._take(held, at)

    def _take(self, data: bytes, at: float) -> None:
        frame = self.decode(data)
        with self._cond:
            if frame is None:
                self.ignored += 1
                self._cond.notify_all()
                return
            u = self.universes.setdefault(frame.universe, UniverseState())
            if frame.preview:
                u.previews += 1
                self._cond.notify_all()
                return
            source = u.sources.get(frame.cid)
            if source is not None and at - source.heard > LOSS_S:
                source = None  # silent past the loss timeout: a new stream, any sequence
            if source is not None and frame.sequence:
                behind = (source.sequence - frame.sequence) % 256
                if behind < OUT_OF_ORDER:  # the same or a little behind: late
                    u.out_of_order += 1
                    self._cond.notify_all()
                    return
                ahead = (frame.sequence - source.sequence) % 256
                if self.sequence_wraps_to and frame.sequence < source.sequence:
                    ahead -= 1  # Art-Net's 255 -> 1
                u.gaps += max(0, ahead - 1)
            if frame.terminated:
                u.sources.pop(frame.cid, None)
            else:
                u.sources[frame.cid] = SourceState(frame.sequence, frame.priority, frame.slots, at)
            heard = [x for x in u.sources.values() if at - x.heard <= LOSS_S]
            if heard:  # the highest priority holds, the latest of equals
                top = max(x.priority for x in heard)
                u.slots = max((x for x in heard if x.priority == top), key=lambda x: x.heard).slots
            else:
                u.slots = frame.slots  # (the last values stay held, as a node holds them)
            u.sequence = frame.sequence
            u.frames += 1
            u.terminated = frame.terminated and not heard
            if len(u.arrivals) < self.keep_arrivals:
                u.arrivals.append(at)
            self._cond.notify_all()
        if self.taken is not None:
            self.taken(frame, at)

    def wait(self, condition: Callable[[LoopbackReceiver], bool], timeout: float = 10.0) -> bool:
        """Block until ``condition(self)`` holds or ``timeout`` passes; whether it holds."""
        with self._cond:
            return self._cond.wait_for(lambda: condition(self), timeout)

    def state(self, universe: int) -> UniverseState:
        with self._cond:
            return self.universes.get(universe) or UniverseState()

    def close(self) -> None:
        self._halt.set()
        self._thread.join(timeout=2.0)
        self.sock.close()

    def __enter__(self) -> LoopbackReceiver:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()
