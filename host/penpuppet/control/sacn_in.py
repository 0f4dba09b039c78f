"""sACN input: a lighting desk puppeteers channels while ``live`` performs.

``--sacn-in UNIVERSE:ADDRESS[/16]=JOINT`` maps a DMX slot (8-bit; ``/16``: the coarse byte at
ADDRESS, the fine byte at the next) of a universe onto a joint: the desk's 0..full spans the
joint's limits (the rig's, or its rest angle +-90 degrees where it has none), and the value
replaces the joint's angle in every pose ``live`` sends, before the puppet's calibration and
safety layer (which still bound and slew it). The desk's channels are live only: a take records
the pen.

The receiver binds where it is told (``--sacn-listen ADDRESS[:PORT]``, 127.0.0.1:5568 by
default; 0.0.0.0 listens on the LAN and joins the mapped universes' multicast groups) and
validates every datagram by E1.31's layout (``puppet/sacn/wire.py``): what is not a data
packet, a universe not mapped, a late or repeated sequence number is counted and ignored; a
stream the desk ends (Stream_Terminated) or that falls silent for 2.5 s (E1.31's loss
timeout) gives its channels back to the performance.

Several desks may send one universe (a main desk and its backup, a desk and a media server):
each source (its CID) is followed on its own, by its own sequence numbers, and the highest
priority among the sources heard wins; sources at the same priority merge highest takes
precedence, slot by slot (as most receivers do: a backup at the same level changes nothing).
A source that ends its stream or falls silent leaves the others. Preview data (E1.31's
Preview_Data, for visualisers) is not live output: ignored. At most ``SOURCES`` sources a
universe are followed; more are counted and ignored until one goes.

Its thread only keeps the newest values, yields the interpreter after every datagram and reads
at most 2000 a second (the system drops the rest), so a flood costs the output loop little but a
bounded share of a core.
"""

from __future__ import annotations

import dataclasses
import math
import re
import socket
import threading
import time
from collections.abc import Sequence
from dataclasses import dataclass

from penpuppet.puppet.backend import Output
from penpuppet.puppet.figures import Figures
from penpuppet.puppet.sacn.wire import decode
from penpuppet.rig import Pose, Rig
from penpuppet.rig.pose import ANGLES

PORT = 5568
LOSS_S = 2.5  # E1.31's network data loss timeout
READ_RATE = 2000.0  # datagrams a second the input reads at most (a desk sends 44 a universe):
#                     beyond, it sleeps and the system drops the rest, so a flood costs a bounded
#                     share of a core
READ_BURST = 200.0
LATE = 20  # a sequence number this far behind the last (or the same): dropped (E1.31 6.7.2)
SOURCES = 8  # sources followed on one universe (a flood of made-up CIDs is bounded)
_MAPPING = re.compile(r"^(\d+):(\d+)(/16)?=(.+)$")


@dataclass(frozen=True)
class DeskChannel:
    universe: int
    address: int
    bits: int
    joint: str
    low: float  # degrees at 0
    high: float  # degrees at full


def parse_mapping(text: str, rig: Rig) -> DeskChannel:
    """``UNIVERSE:ADDRESS[/16]=JOINT`` for ``rig``; ValueError saying what is wrong."""
    found = _MAPPING.match(text)
    if found is None:
        raise ValueError(f"--sacn-in {text!r}: expected UNIVERSE:ADDRESS[/16]=JOINT")
    universe, address, wide, joint = int(found[1]), int(found[2]), bool(found[3]), found[4]
    if not 1 <= universe <= 63999:
        raise ValueError(f"--sacn-in {text!r}: the universe is 1 to 63999")
    top = 511 if wide else 512
    if not 1 <= address <= top:
        raise ValueError(f"--sacn-in {text!r}: the address is 1 to {top}")
    if joint not in rig.index:
        raise ValueError(f"--sacn-in {text!r}: {joint!r} is not a joint of rig {rig.name!r}")
    j = rig.joints[rig.index[joint]]
    if j.limits_deg is not None:
        low, high = j.limits_deg
    else:
        rest = math.degrees(rig.rest_angles[rig.index[joint]])
        low, high = rest - 90.0, rest + 90.0
    return DeskChannel(universe, address, 16 if wide else 8, joint, float(low), float(high))


def parse_listen(text: str) -> tuple[str, int]:
    """``ADDRESS[:PORT]`` -> (address, port)."""
    host, colon, port = text.partition(":")
    try:
        socket.inet_aton(host)
    except OSError:
        raise ValueError(f"--sacn-listen {text!r}: expected an IPv4 address[:PORT]") from None
    if colon and not (port.isdigit() and 1 <= int(port) <= 65535):
        raise ValueError(f"--sacn-listen {text!r}: the port is 1 to 65535")
    return host, int(port) if colon else PORT


@dataclass
class _Source:
    slots: bytes
    sequence: int
    heard: float  # monotonic time of its last packet
    priority: int


@dataclass
class _Universe:
    sources: dict[bytes, _Source] = dataclasses.field(default_factory=dict)  # by CID

    def forget_silent(self, now: float) -> None:
        for cid in [c for c, s in self.sources.items() if now - s.heard > LOSS_S]:
            del self.sources[cid]

    def winners(self, now: float) -> list[bytes]:
        """The slots of the highest priority's sources heard now (none: no source is)."""
        heard = [s for s in self.sources.values() if now - s.heard <= LOSS_S]
        if not heard:
            return []
        top = max(s.priority for s in heard)
        return [s.slots for s in heard if s.priority == top]


def _value(slots: bytes, c: DeskChannel) -> float | None:
    """The channel's share of its full value in ``slots`` (None: the frame is too short)."""
    if len(slots) < c.address + (1 if c.bits == 16 else 0):
        return None
    if c.bits == 16:
        return (slots[c.address - 1] << 8 | slots[c.address]) / 65535.0
    return slots[c.address - 1] / 255.0


def mapping_problem(channels: Sequence[DeskChannel], outputs: Sequence[str]) -> str | None:
    """Why the mappings cannot all be: a joint or a slot given twice, or a universe the sACN
    output sends (the puppet would drive itself); None when they can."""
    joints: dict[str, int] = {}
    slots: dict[tuple[int, int], int] = {}
    for k, c in enumerate(channels):
        if c.joint in joints:
            return (
                f"--sacn-in: {c.joint} is given twice (mappings {joints[c.joint] + 1} and {k + 1})"
            )
        joints[c.joint] = k
        for slot in range(c.address, c.address + (2 if c.bits == 16 else 1)):
            if (c.universe, slot) in slots:
                return (
                    f"--sacn-in: universe {c.universe}'s slot {slot} is in mappings "
                    f"{slots[(c.universe, slot)] + 1} and {k + 1}"
                )
            slots[(c.universe, slot)] = k
    mapped = {c.universe for c in channels}
    for spec in outputs:
        spec = spec.split("=", 1)[1] if "=" in spec.split(":", 1)[0] else spec  # NAME=SPEC
        if spec.startswith("sacn:"):
            universe = spec[5:].split("@", 1)[0]
            if universe.isdigit() and int(universe) in mapped:
                return (
                    f"--sacn-in: universe {universe} is also --output {spec}'s: the puppet "
                    "would drive itself"
                )
    return None


class SacnInput:
    """Receives on its own thread from ``start`` to ``close``."""

    def __init__(self, channels: Sequence[DeskChannel], host: str = "127.0.0.1",
                 port: int = PORT) -> None:  # fmt: skip
        self.channels = list(channels)
        self.universes = {c.universe: _Universe() for c in self.channels}
        self.taken = 0  # data packets of a mapped universe, in order
        self.ignored = 0  # everything else
        self._lock = threading.Lock()
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.sock.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
        try:
            self.sock.bind((host, port))
            if host == "0.0.0.0":
                for u in self.universes:
                    group = f"239.255.{u >> 8}.{u & 0xFF}"
                    self.sock.setsockopt(
                        socket.IPPROTO_IP,
                        socket.IP_ADD_MEMBERSHIP,
                        socket.inet_aton(group) + socket.inet_aton("0.0.0.0"),
                    )
        except OSError as e:
            self.sock.close()
            raise ValueError(f"--sacn-listen {host}:{port}: {e.strerror or e}") from None
        self.port = int(self.sock.getsockname()[1])
        self.sock.settimeout(0.1)
        self._halt = threading.Event()
        self._thread = threading.Thread(target=self._run, name="sacn-in", daemon=True)

    def start(self) -> SacnInput:
        self._thread.start()
        return self

    def _run(self) -> None:
        budget, last = READ_BURST, time.monotonic()
        while not self._halt.is_set():
            try:
                data = self.sock.recv(1024)  # (the longest data packet is 638 bytes)
            except TimeoutError:
                continue
            except OSError:
                return
            now = time.monotonic()
            budget = min(READ_BURST, budget + (now - last) * READ_RATE) - 1.0
            last = now
            self.take(data, now)
            # the interpreter to the output loop between datagrams; past the rate, a rest
            time.sleep(0.0 if budget >= 0 else -budget / READ_RATE)

    def take(self, data: bytes, now: float) -> bool:
        """One datagram; whether it was taken."""
        frame = decode(data)
        u = self.universes.get(frame.universe) if frame is not None else None
        if frame is None or u is None or frame.preview:
            self.ignored += 1
            return False
        with self._lock:
            known = u.sources.get(frame.cid)
            if known is not None and now - known.heard > LOSS_S:
                known = None  # silent past the loss timeout: a new stream, any sequence
            if frame.terminated:  # the source ends its stream: its channels leave it
                u.sources.pop(frame.cid, None)
                self.taken += 1
                return True
            if known is not None and (known.sequence - frame.sequence) % 256 < LATE:
                self.ignored += 1
                return False
            if known is None and frame.cid not in u.sources:
                u.forget_silent(now)
                if len(u.sources) >= SOURCES:
                    self.ignored += 1
                    return False
            u.sources[frame.cid] = _Source(frame.slots, frame.sequence, now, frame.priority)
            self.taken += 1
        return True

    def values(self, now: float | None = None) -> dict[str, float]:
        """Each joint the desk drives now, in degrees."""
        now = time.monotonic() if now is None else now
        out: dict[str, float] = {}
        with self._lock:
            winners = {n: u.winners(now) for n, u in self.universes.items()}
        for c in self.channels:
            # the highest value of the channel, not of each slot: a 16-bit channel's coarse
            # and fine bytes come from one source
            values = [v for slots in winners[c.universe] if (v := _value(slots, c)) is not None]
            if values:
                out[c.joint] = c.low + max(values) * (c.high - c.low)
        return out

    def heard(self, now: float | None = None) -> tuple[int, int]:
        """The universes heard now, and their sources."""
        now = time.monotonic() if now is None else now
        with self._lock:
            counts = [
                sum(now - s.heard <= LOSS_S for s in u.sources.values())
                for u in self.universes.values()
            ]
        return sum(c > 0 for c in counts), sum(counts)

    def close(self) -> None:
        self._halt.set()
        if self._thread.is_alive():
            self._thread.join(timeout=2.0)
        self.sock.close()


class DeskOutput:
    """An output whose poses take the desk's joints first (``Output``, around another)."""

    def __init__(self, output: Output, desk: SacnInput, rig: Rig) -> None:
        self.output, self.desk, self.rig = output, desk, rig
        self.lost: str | None = None  # set at stop, from the output's

    def send(self, pose: Pose, now: float | None = None) -> None:
        desk = self.desk.values()
        if desk:
            values = pose.values.copy()
            for joint, degrees in desk.items():
                values[ANGLES + self.rig.index[joint]] = math.radians(degrees)
            pose = Pose(values)
        self.output.send(pose, now)

    def figures(self) -> Figures:
        f = self.output.figures()
        live, sources = self.desk.heard()
        said = f"desk {self.desk.taken} in, {self.desk.ignored} ignored, {live} live"
        if sources > live:  # several desks on a universe
            said += f" ({sources} sources)"
        return dataclasses.replace(f, readings=(*f.readings, said))

    def latency_p99_ms(self) -> float | None:
        return self.output.latency_p99_ms()

    def stop(self) -> None:
        try:
            self.output.stop()
            self.lost = self.output.lost
        finally:
            self.desk.close()

    def close(self) -> None:
        self.stop()
