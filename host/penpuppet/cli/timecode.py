"""``penpuppet timecode``: MIDI timecode without a show: list the ports, send timecode (a
source to rehearse a rig of hosts against), watch what a port carries (the chase's own view).

The handlers import what they use when they run, so that ``--help`` stays fast.
"""

from __future__ import annotations

# imports inside functions: each waits for the command that needs it, so --help stays fast
import argparse
import json
import sys
import time

from penpuppet.cli.args import UsageError, seconds

RATES = ("24", "25", "29.97", "30")
SPEC_HELP = "a MIDI port's name, virtual:NAME, or tcp:HOST:PORT (see `penpuppet timecode ports`)"


def add_offset(p: argparse.ArgumentParser) -> None:
    """--offset and --rate, as send and watch both take them."""
    p.add_argument(
        "--rate",
        choices=RATES,
        default="25",
        help="frames a second (default 25; 29.97 is drop-frame): what send sends, and how "
        "--offset is read",
    )
    p.add_argument(
        "--offset",
        default="00:00:00:00",
        metavar="HH:MM:SS:FF",
        help="the timecode at the show's zero (send starts there; default 00:00:00:00)",
    )


def _offset(text: str, rate: str) -> float:
    from penpuppet.control.mtc import RATE_CODES, parse_position

    try:
        return parse_position(text, RATE_CODES[rate]).time
    except ValueError as e:
        raise UsageError(f"--offset {e}") from None


def setup_timecode_ports(p: argparse.ArgumentParser) -> None:
    p.description = (
        "List the MIDI system's inputs and outputs (ALSA's sequencer), one a line with its "
        "kind; exit 1 where there is no MIDI system (tcp:HOST:PORT ports need none)."
    )
    p.epilog = "example: penpuppet timecode ports"
    p.set_defaults(func=cmd_timecode_ports)


def cmd_timecode_ports(args: argparse.Namespace) -> int:
    from penpuppet.control.midi import port_names

    inputs, outputs = port_names()
    for kind, names in (("input", inputs), ("output", outputs)):
        for name in names:
            print(f"{kind}\t{name}")
    if not inputs and not outputs:
        print("no MIDI ports (tcp:HOST:PORT works without any)", file=sys.stderr)
    return 0


def setup_timecode_send(p: argparse.ArgumentParser) -> None:
    p.description = (
        "Send MIDI timecode in real time: a full frame where it starts, then quarter frames, "
        "until --for has passed or Ctrl-C. A tcp: port listens and sends to every client."
    )
    p.epilog = "example: penpuppet timecode send tcp:127.0.0.1:9800 --offset 01:00:00:00"
    p.add_argument("port", help=SPEC_HELP)
    add_offset(p)
    p.add_argument("--for", dest="duration", type=seconds, help="stop after this many seconds")
    p.set_defaults(func=cmd_timecode_send)


def cmd_timecode_send(args: argparse.Namespace) -> int:
    import mido

    from penpuppet.control.midi import Output
    from penpuppet.control.mtc import RATE_CODES, Sender
    from penpuppet.stage.status import StatusLine

    start = _offset(args.offset, args.rate)
    sender = Sender(RATE_CODES[args.rate], start=start)
    t0 = time.monotonic()

    def where() -> list[mido.Message]:  # a client connecting is told where the timecode is
        return [mido.Message("sysex", data=sender.position_now(time.monotonic() - t0))]

    out = Output(args.port, greeting=where)
    status = StatusLine()
    sent = 0
    try:
        out.send(mido.Message("sysex", data=sender.locate(0.0)))
        while args.duration is None or time.monotonic() - t0 < args.duration:
            for _, data in sender.messages(time.monotonic() - t0):
                out.send(mido.Message.from_bytes([0xF1, data]))
                sent += 1
            if status.due():
                status.update(f"timecode {args.port}: {sent} quarter frames, {out.clients} clients")
            time.sleep(0.002)
    except KeyboardInterrupt:
        pass
    finally:
        out.close()
    status.done([f"timecode {args.port}: sent {sent} quarter frames"])
    return 0


def setup_timecode_watch(p: argparse.ArgumentParser) -> None:
    p.description = (
        "Chase the MIDI timecode on a port and print, each --every seconds, a JSON line: the "
        "chase's state (waiting, locked, freewheel, stopped, located), the last timecode read, "
        "the show time it gives (seconds from --offset), the jumps it followed and the messages "
        "it ignored (host/docs/timecode.md says each). Exit 1 when quarter frames never locked "
        "before --for ended (full frames alone only locate)."
    )
    p.epilog = "example: penpuppet timecode watch tcp:127.0.0.1:9800 --for 5"
    p.add_argument("port", help=SPEC_HELP)
    add_offset(p)
    p.add_argument("--every", type=seconds, default=0.5, help="seconds between lines")
    p.add_argument("--for", dest="duration", type=seconds, help="stop after this many seconds")
    p.set_defaults(func=cmd_timecode_watch)


def cmd_timecode_watch(args: argparse.Namespace) -> int:
    import threading

    from penpuppet.control.midi import Input
    from penpuppet.control.mtc import Chase

    chase = Chase(start=_offset(args.offset, args.rate))
    lock = threading.Lock()

    def take(message: object, at: float) -> None:
        with lock:
            chase.feed(message, at)

    def say(line: str) -> None:
        print(f"penpuppet: {line}", file=sys.stderr)

    port = Input(args.port, take, say=say, kinds=("quarter_frame", "sysex"))
    t0 = time.monotonic()
    end = None if args.duration is None else t0 + args.duration
    try:
        while end is None or time.monotonic() < end:
            wait = max(0.01, args.every)
            if end is not None:
                wait = min(wait, end - time.monotonic())
            time.sleep(max(0.0, wait))
            now = time.monotonic()
            with lock:
                shown = chase.time(now)
                line = {
                    "state": chase.state,
                    "timecode": None if chase.position is None else str(chase.position),
                    "show_time": None if shown is None else round(shown, 3),
                    "jumps": chase.jumps,
                    "ignored": chase.ignored + port.skipped,
                }
            print(json.dumps(line), flush=True)
    except KeyboardInterrupt:
        pass
    finally:
        port.close()
    if chase.locks == 0:
        print(f"penpuppet: {args.port}: no timecode locked", file=sys.stderr)
        return 1
    return 0
