"""``sim sacn`` and ``sim artnet``: a DMX node on this machine, to rehearse a network output
without one. It receives where it is told, decodes every datagram by its protocol's own layout
(the outputs' simulated twins, ``puppet/sacn/sim.py`` and ``puppet/artnet/sim.py``), and once a
second prints a line per universe: frames a second, frames lost and late, and the values (each
channel of a puppet, in its units and degrees, or the slots in use). ``--log`` keeps every
frame as a JSON line.
"""

from __future__ import annotations

# imports inside functions: each waits for the command that needs it, so --help stays fast
import argparse
import contextlib
import json
import signal
import sys
import time
from typing import IO, TYPE_CHECKING, Any

from penpuppet.cli.args import SHOW_HELP, UsageError, add_seconds
from penpuppet.cli.completion import completes, shows

if TYPE_CHECKING:
    from penpuppet.puppet.dmx.receiver import Frame, LoopbackReceiver, UniverseState
    from penpuppet.puppet.model import Puppet
    from penpuppet.rig import Rig

SHOWN_SLOTS = 12  # slots a line shows without a puppet (the rest counted)


def setup_sim_sacn(p: argparse.ArgumentParser) -> None:
    _setup(p, "sacn", "sACN (E1.31)", 5568, "play walk --output sacn:1@127.0.0.1:PORT")


def setup_sim_artnet(p: argparse.ArgumentParser) -> None:
    _setup(p, "artnet", "Art-Net", 6454, "play walk --output artnet:127.0.0.1:0:PORT")


def _setup(p: argparse.ArgumentParser, kind: str, protocol: str, port: int, use: str) -> None:
    p.description = (
        f"An {protocol} node on this machine: it receives DMX frames, decodes them by the "
        "protocol's layout, and prints listening: HOST:PORT, then a line a second for each "
        "universe (frames a second, frames lost and late, each source by its own sequence, "
        "the values: each channel of the puppet given, or the slots in use; several sources "
        "on a universe: the highest priority's values, as a node holds them; sACN's preview "
        "data is not held). Ctrl-C or SIGTERM stops it with a summary."
    )
    p.description += f" Then drive it: penpuppet {use} (PORT: the one it listens on)."
    p.epilog = f"example: penpuppet sim {kind} --show walk"
    p.add_argument(
        "--listen",
        default=f"127.0.0.1:{port}",
        metavar="ADDR[:PORT]",
        help=f"where to receive (default: 127.0.0.1:{port}; port 0: any free one, said on the "
        "first line; 0.0.0.0 takes unicast from the LAN)",
    )
    source = p.add_mutually_exclusive_group()
    source.add_argument(
        "--puppet",
        metavar="FILE",
        help=f"read the frames as this {kind} puppet file's channels; --show SHOW reads them "
        f"as the show's {kind} puppet's (its default puppet where it has none)",
    )
    completes(source.add_argument("--show", metavar="SHOW", help=SHOW_HELP), shows)
    p.add_argument(
        "--log",
        metavar="FILE",
        help="write every frame taken to FILE, a new file (one there already is not touched), "
        "a JSON line each: t (seconds from the start), universe, sequence, and the puppet's "
        "channels (address, drive, value) or the slots",
    )
    p.add_argument(
        "--faults",
        metavar="SPEC",
        help="the network's faults before decoding: drop=P,reorder=P,seed=N",
    )
    add_seconds(p)
    p.set_defaults(func=cmd_sim_sacn if kind == "sacn" else cmd_sim_artnet, kind=kind)


def _listen(text: str) -> tuple[str, int]:
    import ipaddress

    host, colon, port = text.rpartition(":") if ":" in text else (text, "", "")
    try:
        ipaddress.IPv4Address(host)
    except ValueError:
        raise UsageError(f"--listen {text!r}: expected an IPv4 address[:PORT]") from None
    if colon and not (port.isdigit() and 0 <= int(port) <= 65535):
        raise UsageError(f"--listen {text!r}: the port is 0 to 65535")
    return host, int(port) if colon else -1


def _faults(text: str | None) -> Any:
    from penpuppet.puppet.dmx.receiver import Faults

    if text is None:
        return Faults()
    fields: dict[str, float] = {}
    for part in text.split(","):
        key, eq, value = part.partition("=")
        try:
            number = float(value)
        except ValueError:
            number = float("nan")
        if not eq or key not in ("drop", "reorder", "seed"):
            raise UsageError(f"--faults: expected drop=P,reorder=P,seed=N, got {part!r}")
        if key in fields:
            raise UsageError(f"--faults: {key} is given twice")
        if key == "seed" and (not value.isdigit()):
            raise UsageError(f"--faults: seed is a whole number, got {value!r}")
        if key != "seed" and not 0.0 <= number <= 1.0:
            raise UsageError(f"--faults: {key} is a share from 0 to 1, got {value!r}")
        fields[key] = number
    seed = int(fields.pop("seed", 0))
    return Faults(**fields, seed=seed)


def _puppet(args: argparse.Namespace) -> tuple[Puppet, Rig] | None:
    from penpuppet.puppet.files import load_puppet, puppet_for

    if args.puppet:
        puppet, rig = load_puppet(args.puppet)
        if puppet.backend != args.kind:
            raise UsageError(
                f"--puppet {args.puppet} is a puppet for {puppet.backend}, not for {args.kind}"
            )
        return puppet, rig
    if args.show:
        from penpuppet.cli.args import show_arg

        show = show_arg(args.show)
        return puppet_for(show.rig, args.kind, show.puppet), show.rig
    return None


def cmd_sim_sacn(args: argparse.Namespace) -> int:
    return _node(args)


def cmd_sim_artnet(args: argparse.Namespace) -> int:
    return _node(args)


def _node(args: argparse.Namespace) -> int:
    host, port = _listen(args.listen)
    faults = _faults(args.faults)
    read = _puppet(args)
    with contextlib.ExitStack() as opened:
        receiver = _receiver(args.kind, host, port, faults)
        opened.callback(receiver.close)
        log: IO[str] | None = None
        if args.log is not None:
            try:
                log = opened.enter_context(open(args.log, "x", encoding="utf-8"))
            except OSError as e:
                raise UsageError(f"--log {args.log}: {e.strerror or e}") from None
        return _run(args, receiver, read, log)
    raise AssertionError("unreachable")  # (mypy: the with block returns)


def _receiver(kind: str, host: str, port: int, faults: Any) -> LoopbackReceiver:
    from penpuppet.puppet.artnet.sim import ArtnetReceiver
    from penpuppet.puppet.sacn.sim import SacnReceiver

    receiver: type[LoopbackReceiver] = SacnReceiver if kind == "sacn" else ArtnetReceiver
    default = 5568 if kind == "sacn" else 6454
    try:
        return receiver(default if port < 0 else port, host=host, faults=faults)
    except OSError as e:
        shown = f"{host}:{default if port < 0 else port}"
        raise UsageError(f"--listen {shown}: {e.strerror or e}") from None


def _run(
    args: argparse.Namespace,
    receiver: LoopbackReceiver,
    read: tuple[Puppet, Rig] | None,
    log: IO[str] | None,
) -> int:
    start = time.monotonic()
    host = receiver.sock.getsockname()[0]
    print(f"listening: {host}:{receiver.port}", flush=True)
    print(
        f"{args.kind} node: a line a second for each universe heard; Ctrl-C stops",
        file=sys.stderr,
        flush=True,
    )
    if log is not None:
        zero = time.perf_counter()  # the receiver stamps arrivals by perf_counter
        receiver.taken = lambda frame, at: _log(log, frame, at - zero, read)
    signal.signal(signal.SIGTERM, lambda *_: (_ for _ in ()).throw(KeyboardInterrupt()))
    counted: dict[int, int] = {}

    def lines(only_new: bool = False) -> None:
        for universe, state in sorted(dict(receiver.universes).items()):
            frames = state.frames - counted.get(universe, 0)
            if only_new and not frames:
                continue
            counted[universe] = state.frames
            rate = f"{frames} frames since the last line" if only_new else f"{frames} frames/s"
            print(_line(args.kind, universe, state, rate, read), flush=True)

    try:
        while args.seconds is None or time.monotonic() - start < args.seconds:
            time.sleep(min(1.0, max(0.0, (args.seconds or 1e9) - (time.monotonic() - start))))
            lines()
    except KeyboardInterrupt:
        lines(only_new=True)  # what came since the last line: the values it stopped at
    print(
        f"{args.kind} node: {receiver.datagrams} datagrams, "
        f"{sum(u.frames for u in receiver.universes.values())} frames taken, "
        f"{receiver.ignored} not {args.kind} frames, {receiver.dropped} dropped by --faults",
        file=sys.stderr,
        flush=True,
    )
    return 0


def channel_values(frame_slots: bytes, puppet: Puppet) -> list[int] | None:
    """The puppet's channels in a frame's slots (None: the frame is too short for them)."""
    from penpuppet.puppet.dmx.slots import read_values, widths

    try:
        return read_values(frame_slots, [c.address for c in puppet.channels], widths(puppet))
    except IndexError:
        return None


def _line(
    kind: str, universe: int, state: UniverseState, rate: str, read: tuple[Puppet, Rig] | None
) -> str:
    ended = ", ended" if state.terminated else ""
    head = f"{kind} {universe}: {rate}, {state.gaps} lost, {state.out_of_order} late{ended}"
    if read is not None:
        puppet, _ = read
        values = channel_values(state.slots, puppet)
        if values is None:
            return f"{head}; {len(state.slots)} slots, too few for the puppet's channels"
        channels = [
            f"{c.drive} {v} ({c.to_drive(v):+.1f}°)"
            for c, v in zip(puppet.channels, values, strict=True)
        ]
        return f"{head}; " + ", ".join(channels)
    used = [(i + 1, v) for i, v in enumerate(state.slots) if v]
    shown = " ".join(f"{a}={v}" for a, v in used[:SHOWN_SLOTS])
    more = f" (+{len(used) - SHOWN_SLOTS} more)" if len(used) > SHOWN_SLOTS else ""
    return f"{head}; {len(state.slots)} slots, {len(used)} not 0: {shown}{more}".rstrip(": ")


def _log(log: IO[str], frame: Frame, t: float, read: tuple[Puppet, Rig] | None) -> None:
    row: dict[str, Any] = {
        "t": round(t, 6),
        "universe": frame.universe,
        "sequence": frame.sequence,
    }
    if frame.terminated:
        row["terminated"] = True
    values = channel_values(frame.slots, read[0]) if read is not None else None
    if values is not None and read is not None:
        row["channels"] = [  # a list: two channels may drive one joint
            {"address": c.address, "drive": c.drive, "value": v}
            for c, v in zip(read[0].channels, values, strict=True)
        ]
    else:
        row["slots"] = list(frame.slots)
    log.write(json.dumps(row) + "\n")
    log.flush()
