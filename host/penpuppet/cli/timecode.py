"""``penpuppet timecode``: MIDI timecode without a show: list the ports, send timecode (a
source to rehearse a rig of hosts against), watch what a port carries (the chase's own view).
And the timecode options ``play`` and ``serve`` take (``--chase``, ``--mtc-out``), made here once.

The handlers import what they use when they run, so that ``--help`` stays fast.
"""

from __future__ import annotations

# imports inside functions: each waits for the command that needs it, so --help stays fast
import argparse
import json
import sys
import time
from typing import TYPE_CHECKING

from penpuppet.cli.args import UsageError, positive, seconds

if TYPE_CHECKING:
    from penpuppet.control.timecode import MtcOut, TimecodeInput

RATES = ("24", "25", "29.97", "30")
SPEC_HELP = "a MIDI port's name, virtual:NAME, or tcp:HOST:PORT (see `penpuppet timecode ports`)"


def add_offset(p: argparse.ArgumentParser) -> None:
    """--offset and --rate, as every command with timecode takes them."""
    p.add_argument(
        "--rate",
        choices=RATES,
        default="25",
        help="the timecode's frames a second (default 25; 29.97 is drop-frame): what is sent, "
        "and how --offset is read (a chase reads the rate from the timecode it gets)",
    )
    p.add_argument(
        "--offset",
        default="00:00:00:00",
        metavar="HH:MM:SS:FF",
        help="the timecode at the show's zero (default 00:00:00:00)",
    )


def add_chase(p: argparse.ArgumentParser) -> None:
    """--max-drift and --freewheel, as every command that chases timecode takes them."""
    p.add_argument(
        "--max-drift",
        type=positive,
        default=0.1,
        metavar="S",
        help="how far the timecode may be from the chased time before the chase jumps to it "
        "(default 0.1 s; less is eased in)",
    )
    p.add_argument(
        "--freewheel",
        type=seconds,
        default=0.5,
        metavar="S",
        help="how long the chased time runs on when the timecode stops, before it holds "
        "(default 0.5 s)",
    )


def add_timecode(p: argparse.ArgumentParser) -> None:
    """``play``'s and ``serve``'s timecode: --chase, --mtc-out and their settings."""
    p.add_argument(
        "--chase",
        metavar="PORT",
        help="follow the MIDI timecode on PORT (a port's name, virtual:NAME or tcp:HOST:PORT), "
        "or LTC from sound (ltc:DEVICE, a capture device or default; ltc:FILE.wav, a track "
        "played as if captured): nothing moves until it locks; a jump in it is a seek; when "
        "it stops the show runs on for --freewheel, then holds (host/docs/timecode.md)",
    )
    p.add_argument(
        "--mtc-out",
        metavar="PORT",
        help="send MIDI timecode for the show's time on PORT (a port's name, virtual:NAME or "
        "tcp:HOST:PORT, which listens), at --rate from --offset, so other tools follow",
    )
    add_offset(p)
    add_chase(p)


def open_timecode(args: argparse.Namespace) -> tuple[TimecodeInput | None, MtcOut | None]:
    """The ports of ``add_timecode``'s options, open (the chase told where it stands in one
    line each); a port that cannot be opened is a UsageError, nothing left open."""
    from penpuppet.cli.args import say
    from penpuppet.control.midi import MidiError
    from penpuppet.control.mtc import RATE_CODES
    from penpuppet.control.timecode import ChaseInput, MtcOut

    start = _offset(args.offset, args.rate)
    chase: TimecodeInput | None = None
    mtc = None
    try:
        if args.chase is not None and args.chase.startswith("ltc:"):
            from penpuppet.control.ltc import LtcError
            from penpuppet.control.ltc_in import LtcInput

            try:
                chase = LtcInput(args.chase[4:], start, args.max_drift, args.freewheel, say=say)
            except LtcError as e:
                raise UsageError(str(e)) from None
        elif args.chase is not None:
            chase = ChaseInput(args.chase, start, args.max_drift, args.freewheel, say=say)
        if args.mtc_out is not None:
            speed = getattr(args, "speed", 1.0)
            mtc = MtcOut(args.mtc_out, RATE_CODES[args.rate], start, speed).start()
    except (MidiError, ValueError) as e:
        if chase is not None:
            chase.close()
        raise UsageError(str(e)) from None
    return chase, mtc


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
    add_chase(p)
    p.add_argument("--every", type=seconds, default=0.5, help="seconds between lines")
    p.add_argument("--for", dest="duration", type=seconds, help="stop after this many seconds")
    p.set_defaults(func=cmd_timecode_watch)


def cmd_timecode_watch(args: argparse.Namespace) -> int:
    import threading

    from penpuppet.control.midi import Input
    from penpuppet.control.mtc import Chase

    try:
        chase = Chase(_offset(args.offset, args.rate), args.max_drift, args.freewheel)
    except ValueError as e:
        raise UsageError(str(e)) from None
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
