"""``serve``: the headless show controller (its loop is ``control/serve.py``)."""

from __future__ import annotations

# imports inside functions: each waits for the command that needs it, so --help stays fast
import argparse
import sys
from typing import TYPE_CHECKING

from penpuppet.cli.args import OUTPUT_SPECS, UsageError, add_seconds, add_show, say, show_arg
from penpuppet.cli.completion import completes, outputs

if TYPE_CHECKING:
    from penpuppet.puppet.backend import Output
    from penpuppet.show.model import Show


def setup_serve(p: argparse.ArgumentParser) -> None:
    p.description = (
        "The headless show controller: plays the show's idle cue on every output (through "
        "each puppet's calibration and the safety layer) and takes cues, the transport and "
        "live channels over OSC (the address space: host/docs/osc.md), with one status line. "
        "It listens on 127.0.0.1 unless --listen says otherwise, and says where on its first "
        "line. Ctrl-C or SIGTERM stops it with every output in its safe state (exit 0); exit "
        "1 if an output was lost and never came back."
    )
    p.epilog = "example: penpuppet serve shadow-play --output feetech:/dev/ttyUSB0 --osc 53100"
    add_show(p)
    specs = ", ".join(OUTPUT_SPECS.values())
    action = p.add_argument(
        "--output",
        action="append",
        metavar="SPEC",
        help=f"the puppet's output: {specs}; once for each output (default: sim)",
    )
    completes(action, outputs)
    p.add_argument(
        "--osc",
        type=_port,
        metavar="PORT",
        help="the UDP port for OSC (default: 53100; 0: any free one, said on the first line)",
    )
    p.add_argument(
        "--listen",
        default="127.0.0.1",
        metavar="ADDR[:PORT]",
        help="the address to take OSC on (default: 127.0.0.1, this machine only; 0.0.0.0 or "
        "a LAN address lets others cue the puppet: anyone who can reach it can)",
    )
    p.add_argument(
        "--midi",
        metavar="PORT",
        help="a MIDI input whose notes fire the cues that name them (a cue's note): a port's "
        "name (penpuppet timecode ports lists them), virtual:NAME, or tcp:HOST:PORT",
    )
    add_seconds(p)
    p.set_defaults(func=cmd_serve)


def _port(text: str) -> int:
    if not text.isdigit() or not 0 <= int(text) <= 65535:
        raise argparse.ArgumentTypeError(f"expected a port from 0 to 65535, got {text!r}")
    return int(text)


def cmd_serve(args: argparse.Namespace) -> int:
    from penpuppet.control.osc import OscServer, parse_listen
    from penpuppet.control.serve import serve
    from penpuppet.stage.status import StatusLine

    try:
        listen = parse_listen(args.listen, args.osc)
    except ValueError as e:
        raise UsageError(f"--listen: {e}") from None
    show = show_arg(args.show)
    opened = _outputs(args.output or ["sim"], show)
    try:
        server = OscServer(listen)
    except BaseException as e:
        for o in opened:
            o.stop()
        if isinstance(e, OSError):
            raise UsageError(str(e)) from None
        raise
    midi = None
    if args.midi is not None:
        from penpuppet.control.midi import MidiError
        from penpuppet.control.midi_cues import MidiCues

        try:
            midi = MidiCues(args.midi, server.submit)
        except MidiError as e:
            server.close()
            for o in opened:
                o.stop()
            raise UsageError(str(e)) from None
    host, port = server.address
    say(f"serve {show.name}: OSC on {host}:{port}, cues: {', '.join(c.name for c in show.cues)}")
    result = serve(show, opened, server, status=StatusLine(), max_seconds=args.seconds, midi=midi)
    if result.lost:
        print(
            f"penpuppet: an output was lost and did not come back: {result.lost}", file=sys.stderr
        )
        return 1
    return 0


def _outputs(specs: list[str], show: Show) -> list[Output]:
    """Every output of ``specs`` with the show's puppet for it; one that cannot be opened
    stops those opened before it."""
    from penpuppet.puppet import open_output
    from penpuppet.puppet.errors import DeviceError, OutputError

    if len(set(specs)) != len(specs):
        raise UsageError("--output: an output named twice")
    opened: list[Output] = []
    try:
        for spec in specs:
            try:
                opened.append(open_output(spec, show.rig, show.puppet))
            except DeviceError:
                raise
            except OutputError as e:
                raise OutputError(f"--output {spec} with the show's puppet: {e}") from None
    except BaseException:
        for o in opened:
            o.stop()
        raise
    return opened
