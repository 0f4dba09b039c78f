"""``serve``: the headless show controller (its loop is ``control/serve.py``)."""

from __future__ import annotations

# imports inside functions: each waits for the command that needs it, so --help stays fast
import argparse
import contextlib
import sys
from typing import TYPE_CHECKING

from penpuppet.cli.args import OUTPUT_SPECS, UsageError, add_seconds, add_show, ensemble_arg, say
from penpuppet.cli.completion import completes, outputs
from penpuppet.cli.timecode import add_timecode, open_timecode

if TYPE_CHECKING:
    from penpuppet.control.midi_cues import Fader
    from penpuppet.puppet.backend import Output
    from penpuppet.show.model import Ensemble, Show


def setup_serve(p: argparse.ArgumentParser) -> None:
    p.description = (
        "The headless show controller: plays the show's idle cue on every output (through "
        "each puppet's calibration and the safety layer) and takes cues, the transport and "
        "live channels over OSC (the address space: host/docs/osc.md), with one status line. "
        "With --chase the cue clock follows a MIDI timecode (nothing is sent until it locks), "
        "so hosts chasing one timecode play their cues alike; --mtc-out sends the cue clock. "
        "It listens on 127.0.0.1 unless --listen says otherwise, and says where on its first "
        "line. Ctrl-C or SIGTERM stops it with every output in its safe state (exit 0); exit "
        "1 if an output was lost and never came back. A show of several characters plays each "
        "one's idle cue on its own outputs, all on one clock, and takes cues for each by name "
        "(/penpuppet/CHARACTER/go CUE)."
    )
    p.epilog = "example: penpuppet serve shadow-play --output feetech:/dev/ttyUSB0 --osc 53100"
    add_show(p)
    specs = ", ".join(OUTPUT_SPECS.values())
    action = p.add_argument(
        "--output",
        action="append",
        metavar="SPEC",
        help=f"the puppet's output: {specs}; once for each output (default: sim); for a "
        "show of several characters, CHARACTER=SPEC for each of a character's outputs (one "
        "not given plays to sim)",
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
    p.add_argument(
        "--midi-cc",
        action="append",
        metavar="CC=CHANNEL:LOW:HIGH",
        help="with --midi: controller CC (0 to 119) holds CHANNEL live over the cues, its 0..127 "
        "spread from LOW to HIGH (a joint in degrees, root_x/root_y in rig units), e.g. "
        "7=jaw:0:35; once for each controller",
    )
    p.add_argument(
        "--osc-out",
        metavar="HOST:PORT",
        help="also send each frame's pose there over OSC, for other tools (/penpuppet/pose: "
        "root x, y, then every joint in degrees; /penpuppet/channels: their names)",
    )
    add_timecode(p)
    add_seconds(p)
    p.set_defaults(func=cmd_serve)


def _port(text: str) -> int:
    if not text.isdigit() or not 0 <= int(text) <= 65535:
        raise argparse.ArgumentTypeError(f"expected a port from 0 to 65535, got {text!r}")
    return int(text)


def cmd_serve(args: argparse.Namespace) -> int:
    from penpuppet.control.midi import MidiError
    from penpuppet.control.osc import OscServer, PoseOut, parse_listen
    from penpuppet.control.serve import serve
    from penpuppet.perform.layers import channels
    from penpuppet.stage.status import StatusLine

    try:
        listen = parse_listen(args.listen, args.osc)
        out_to = _host_port(args.osc_out) if args.osc_out is not None else None
    except ValueError as e:
        raise UsageError(str(e)) from None
    show = ensemble_arg(args.show)
    first = show.characters[0].show  # MIDI faders and --osc-out are the first character's
    faders = _faders(args.midi_cc or [], args.midi is not None, channels(first.rig), first.rig.name)
    with contextlib.ExitStack() as opened:  # what is open so far, closed if the next fails
        cast = _cast(args.output or [], show, args.show)  # (none: sim)
        for o in (o for each in cast.values() for o in each):
            opened.callback(o.stop)
        try:
            server = OscServer(listen)
            opened.callback(server.close)
            pose_out = None if out_to is None else PoseOut(out_to, channels(first.rig))
            if pose_out is not None:
                opened.callback(pose_out.close)
            midi = None
            if args.midi is not None:
                from penpuppet.control.midi_cues import MidiCues

                midi = MidiCues(args.midi, server.submit, faders, say=say)
                opened.callback(midi.close)
        except (OSError, MidiError) as e:
            raise UsageError(str(e)) from None
        chase, mtc = open_timecode(args)
        opened.pop_all()  # serve closes them all from here on
    host, port = server.address
    cues = [
        (f"{c.name}: " if len(show.characters) > 1 else "")
        + (", ".join(cue.name for cue in c.show.cues) or "none")
        for c in show.characters
    ]
    say(f"serve {show.name}: OSC on {host}:{port}, cues: {'; '.join(cues)}")
    result = serve(
        show,
        cast,
        server,
        status=StatusLine(),
        max_seconds=args.seconds,
        midi=midi,
        pose_out=pose_out,
        chase=chase,
        mtc_out=mtc,
    )
    if result.lost:
        print(
            f"penpuppet: an output was lost and did not come back: {result.lost}", file=sys.stderr
        )
        return 1
    return 0


def _faders(texts: list[str], midi: bool, names: tuple[str, ...], rig: str) -> dict[int, Fader]:
    """``--midi-cc``'s controllers and their faders, each on a channel of the rig."""
    from penpuppet.control.midi_cues import parse_fader

    if texts and not midi:
        raise UsageError("--midi-cc needs --midi (the input its controllers come from)")
    faders: dict[int, Fader] = {}
    for text in texts:
        try:
            cc, fader = parse_fader(text)
        except ValueError as e:
            raise UsageError(f"--midi-cc {e}") from None
        if fader.channel not in names:
            raise UsageError(
                f"--midi-cc {text}: no channel {fader.channel!r} in rig {rig!r} "
                f"(there are {', '.join(names)})"
            )
        if cc in faders:
            raise UsageError(f"--midi-cc: controller {cc} given twice")
        faders[cc] = fader
    return faders


def _host_port(text: str) -> tuple[str, int]:
    host, _, port = text.rpartition(":")
    if not (host and port.isdigit() and 0 < int(port) <= 65535):
        raise ValueError(f"--osc-out: expected HOST:PORT, got {text!r}")
    return host.strip("[]"), int(port)


def _cast(specs: list[str], show: Ensemble, given: str) -> dict[str, list[Output]]:
    """Each character's outputs: ``--output SPEC`` for a show of one, CHARACTER=SPEC for
    any; a character of several given none plays to sim (said). One that cannot be opened
    stops those opened before it."""
    solo = show.solo()
    wanted: dict[str, list[str]] = {c.name: [] for c in show.characters}
    for value in specs:
        name, sep, spec = value.partition("=")
        if not sep and solo is not None:
            name, spec = solo.name, value
        elif not sep or name not in wanted:
            said = f"has no character {name!r}" if sep else f"has {len(wanted)} characters"
            raise UsageError(
                f"--output {value}: show {given} {said} ({', '.join(wanted)}): give each "
                "character's outputs as --output CHARACTER=SPEC"
            )
        wanted[name].append(spec)
    if rest := [n for n, each in wanted.items() if not each]:
        if solo is None:
            say(f"{', '.join(rest)} {'plays' if len(rest) == 1 else 'play'} to sim (no "
                f"--output {rest[0]}=SPEC)")  # fmt: skip
        for name in rest:
            wanted[name] = ["sim"]
    cast: dict[str, list[Output]] = {}
    try:
        for c in show.characters:
            cast[c.name] = _outputs(wanted[c.name], c.show)
    except BaseException:
        for o in (o for each in cast.values() for o in each):
            o.stop()
        raise
    return cast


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
