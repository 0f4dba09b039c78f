"""What the commands share: the refusal of an argument, argument types, the options several
commands take (each defined once, here), and what those options resolve to (a show, a start,
a record target, an output).

Every import of ours waits for the function that needs it: a command's ``--help`` imports this
module, and nothing heavy (numpy, Pillow) may come with it.
"""

from __future__ import annotations

# imports inside functions: each waits for the command that needs it, so --help stays fast
import argparse
import math
import sys
from typing import TYPE_CHECKING, Any

from penpuppet.cli.completion import completes, outputs, shows
from penpuppet.puppet.names import OUTPUTS  # the table alone: light, for --help

if TYPE_CHECKING:
    from penpuppet.control.sacn_in import SacnInput
    from penpuppet.perform.placement import Placement
    from penpuppet.puppet.backend import Output
    from penpuppet.puppet.model import Puppet
    from penpuppet.rig import Rig
    from penpuppet.show.journal import Lock
    from penpuppet.show.model import Ensemble, Show
    from penpuppet.stage.play import Audio


class UsageError(Exception):
    """A command-line argument that cannot be used; the message says which and why."""


class ParserError(UsageError):
    """A refusal said as argparse says its own: after the usage, with exit code 2."""


class HelpFormatter(argparse.HelpFormatter):
    """argparse's, but the example line (an epilog ``example: ...``) is never wrapped: it is
    for copying into a shell."""

    def _fill_text(self, text: str, width: int, indent: str) -> str:
        if text.startswith("example: "):
            return indent + text
        return super()._fill_text(text, width, indent)


# -- argument types ------------------------------------------------------------------------------


def point(text: str) -> tuple[float, float]:
    try:
        x, y = (float(v) for v in text.split(","))
    except ValueError:
        raise ValueError(f"expected X,Y, got {text!r}") from None
    if not (math.isfinite(x) and math.isfinite(y)):
        raise ValueError(f"expected finite numbers, got {text!r}")
    return x, y


def joint_target(text: str) -> tuple[str, tuple[float, float]]:
    name, sep, rest = text.partition("=")
    if not sep or not name:
        raise argparse.ArgumentTypeError(f"expected JOINT=X,Y, got {text!r}")
    try:
        return name, point(rest)
    except ValueError as e:
        raise argparse.ArgumentTypeError(f"{name}: {e}") from None


def seconds(text: str) -> float:
    try:
        v = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected seconds, got {text!r}") from None
    if not (math.isfinite(v) and v >= 0):
        raise argparse.ArgumentTypeError(f"expected a time of 0 s or later, got {text!r}")
    return v


def take_start(text: str) -> float:
    """A take's place on the timeline: what the show format can hold."""
    v = seconds(text)
    if v > 1e7:
        raise argparse.ArgumentTypeError(f"a take starts at 10000000 s at the latest, got {text!r}")
    return v


def iteration_count(text: str) -> int:
    try:
        v = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a whole number, got {text!r}") from None
    if not 0 <= v <= 1_000_000:
        raise argparse.ArgumentTypeError(f"expected 0 to 1000000 iterations, got {text!r}")
    return v


def positive(text: str) -> float:
    try:
        v = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a number, got {text!r}") from None
    if not (math.isfinite(v) and v > 0):
        raise argparse.ArgumentTypeError(f"expected a positive number, got {text!r}")
    return v


def size(text: str) -> tuple[int, int]:
    try:
        w, h = (int(v) for v in text.lower().split("x"))
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected WIDTHxHEIGHT, got {text!r}") from None
    if not (16 <= w <= 8192 and 16 <= h <= 8192):
        raise argparse.ArgumentTypeError(f"sizes run from 16 to 8192 pixels, got {text!r}")
    return w, h


# -- shared options ------------------------------------------------------------------------------

SHOW_HELP = (
    "a show file, a bundled show (walk, long-jump, trot, slither, shadow-play, hello; duet, "
    "of two characters) or a character, for its show (child, dog, snake, shadow, skull)"
)
OUTPUT_SPECS = {name: entry.usage for name, entry in OUTPUTS.items()}  # the help's list


def add_show(p: argparse.ArgumentParser, name: str = "show", **kwargs: Any) -> None:
    """The show a command performs or reads: the positional SHOW, or ``name="--show"``."""
    completes(p.add_argument(name, help=SHOW_HELP, **kwargs), shows)


def add_output(
    p: argparse.ArgumentParser,
    kinds: tuple[str, ...] = tuple(OUTPUT_SPECS),
    required: bool = False,
    characters: bool = False,
) -> None:
    """``--output SPEC``: the puppet's output, for every command that drives one. ``kinds``:
    the back-ends it takes (not every one reads back or calibrates); without ``required``,
    the simulated puppet by default. ``characters``: a show of several may give each its
    own, ``--output CHARACTER=SPEC`` again and again (``outputs_arg``)."""
    specs = [OUTPUT_SPECS[k] for k in kinds]
    listed = specs[0] if len(specs) == 1 else ", ".join(specs[:-1]) + " or " + specs[-1]
    if characters:
        action = p.add_argument(
            "--output",
            action="append",
            metavar="SPEC",
            help=f"the puppet's output: {listed} (default: sim); for a show of several "
            "characters, CHARACTER=SPEC for each, again and again (one not given plays to sim)",
        )
    elif required:
        action = p.add_argument(
            "--output", required=True, metavar="SPEC", help=f"the puppet's output: {listed}"
        )
    else:
        action = p.add_argument(
            "--output",
            default="sim",
            metavar="SPEC",
            help=f"the puppet's output: {listed} (default: sim)",
        )
    completes(action, outputs)


def add_sacn_in(p: argparse.ArgumentParser) -> None:
    """``--sacn-in`` and ``--sacn-listen``: a lighting desk's slots on joints (``live``)."""
    p.add_argument(
        "--sacn-in",
        action="append",
        default=[],
        metavar="UNIVERSE:ADDRESS[/16]=JOINT",
        help="a lighting desk's DMX slot drives a joint over sACN (repeatable): 0..full spans "
        "the joint's limits (else its rest angle +-90 degrees); /16: coarse at ADDRESS, fine "
        "at the next. Live only: the take records the pen",
    )
    p.add_argument(
        "--sacn-listen",
        default="127.0.0.1",
        metavar="ADDRESS[:PORT]",
        help="where --sacn-in listens (default: 127.0.0.1:5568; 0.0.0.0: the LAN, joining the "
        "universes' multicast groups)",
    )


def sacn_in_arg(args: argparse.Namespace, show: Show) -> SacnInput | None:
    """``--sacn-in``'s receiver, bound but not started (None without the option)."""
    if not args.sacn_in:
        return None
    from penpuppet.control.sacn_in import SacnInput, mapping_problem, parse_listen, parse_mapping

    channels = [parse_mapping(text, show.rig) for text in args.sacn_in]
    output = getattr(args, "output", None)
    outputs = [output] if isinstance(output, str) else list(output or [])
    if (problem := mapping_problem(channels, outputs)) is not None:
        raise UsageError(problem)
    return SacnInput(channels, *parse_listen(args.sacn_listen))


def add_written(
    p: argparse.ArgumentParser, help: str, metavar: str = "FILE", default: str | None = None
) -> None:
    """``-o/--output``: what a command writes (``help`` says what: a file, a folder, standard
    output); required unless it has a ``default``."""
    p.add_argument(
        "-o", "--output", required=default is None, default=default, metavar=metavar, help=help
    )


def add_puppet(
    p: argparse.ArgumentParser, use: str = "for the output (default: the show's puppet)"
) -> None:
    """``--puppet FILE``: a calibrated puppet file; ``use`` says what the command does with it."""
    p.add_argument("--puppet", metavar="FILE", help=f"a calibrated puppet file {use}")


def add_size(p: argparse.ArgumentParser) -> None:
    p.add_argument(
        "--size",
        type=size,
        default=(640, 360),
        metavar="WxH",
        help="picture size in pixels (default: 640x360; MP4 rounds down to even numbers)",
    )


def add_record(p: argparse.ArgumentParser, required: bool = False) -> None:
    """``--record OUT``: the show file a take is recorded into (see ``record_arg``)."""
    p.add_argument(
        "--record",
        required=required,
        metavar="OUT",
        help="record the take and save the show here (a new file, or the show file itself)",
    )


def add_start(p: argparse.ArgumentParser) -> None:
    p.add_argument(
        "--start",
        type=take_start,
        metavar="S",
        help="where the take starts on the timeline (default: the end, to append)",
    )


def add_layer(p: argparse.ArgumentParser, what: str, default: str) -> None:
    """``--layer NAME``: the layer a take is chosen for (see ``layer_arg``)."""
    p.add_argument(
        "--layer",
        help=f"the layer to {what} (made if no layer has that name; one holding other takes "
        f"gets a new layer on top; default: {default})",
    )


def add_seconds(p: argparse.ArgumentParser) -> None:
    p.add_argument(
        "--seconds",
        type=positive,
        metavar="S",
        help="stop after this long (default: at Ctrl-C)",
    )


# -- what the shared options resolve to ----------------------------------------------------------


def say(text: str) -> None:
    """One line on standard error, as every message of the command starts."""
    print(f"penpuppet: {text}", file=sys.stderr, flush=True)


def layer_arg(
    args: argparse.Namespace,
    show: Show,
    *,
    key_set: str | None = None,
    captured: tuple[str, ...] | None = None,
) -> Placement:
    """Where the take goes, by the rule of ``perform.placement``, ``--layer`` the layer chosen: a
    pen take through ``key_set`` (None: the rule's), or the channels ``captured``. A layer named
    that holds takes of another kind is said, as the take goes to a new one."""
    from penpuppet.perform.placement import place

    placed = place(
        show.rig, show.key_sets, show.layers, args.layer, key_set=key_set, captured=captured
    )
    if args.layer is not None and placed.layer.name != args.layer:
        say(
            f"layer {args.layer!r} holds takes of another kind: the take goes to a new layer "
            f"{placed.layer.name!r}"
        )
    return placed


def show_arg(spec: str, quiet: bool = False) -> Show:
    """A show for a command that reads it: as it is on disk; a journal beside it is said in
    one line (``penpuppet recover`` folds it in) and left alone. ``quiet``: this command
    holds the journal itself (it records into the show)."""
    from penpuppet.show.recovery import open_show

    opened = open_show(spec)
    if (notice := opened.notice(recording=quiet)) is not None:
        print(f"penpuppet: {notice}", file=sys.stderr)
    return opened.show


def ensemble_arg(spec: str, quiet: bool = False) -> Ensemble:
    """A show of any number of characters, for a command that plays several; a journal
    beside a show of one is said as ``show_arg`` says it (``quiet`` as there)."""
    from penpuppet.show.recovery import open_ensemble

    ensemble, pending = open_ensemble(spec)
    if pending is not None and not (quiet and pending.holder is not None):
        print(f"penpuppet: {pending.describe()}", file=sys.stderr)
    return ensemble


def append_at(show: Show) -> float:
    """Where a new take goes without ``--start``: at the show's end (see ``append_time``)."""
    from penpuppet.show.recording import append_time

    try:
        return append_time(show)
    except ValueError as e:
        raise UsageError(f"{e}: give --start") from None


def record_arg(args: argparse.Namespace, show_spec: str) -> Lock | None:
    """The lock on ``--record OUT``'s journal, OUT made safe to record into before anything
    is loaded (see ``claim_target``); None without --record."""
    from penpuppet.show.recording import TargetRefused, claim_target

    if args.record is None:
        return None
    try:
        return claim_target(args.record, show_spec, say)
    except TargetRefused as e:
        raise UsageError(f"--record {e}") from None


def output_arg(args: argparse.Namespace, show: Show, audio: Audio | None = None) -> Output:
    """The output of ``--output``, with the puppet of ``--puppet`` or the show's; a puppet that
    does not fit it is said with the file (or show) it came from. ``audio``, opened already,
    is closed if the output cannot be."""
    from penpuppet.puppet import open_output
    from penpuppet.puppet.errors import DeviceError, OutputError

    try:
        puppet = puppet_arg(args, show.rig)
        try:
            return open_output(args.output, show.rig, show.puppet, puppet)
        except DeviceError:
            raise  # the device's own problem, naming it: the puppet has no part in it
        except OutputError as e:
            source = (
                f"the puppet {args.puppet}" if puppet is not None else f"show {args.show}'s puppet"
            )
            raise OutputError(f"--output {args.output} with {source}: {e}") from None
    except BaseException:
        if audio is not None:
            audio.device.close()
        raise


def outputs_arg(
    args: argparse.Namespace, ensemble: Ensemble, audio: Audio | None = None
) -> dict[str, Output]:
    """Each character's output, by name, from ``--output`` given as ``add_output(characters=
    True)`` makes it: a bare SPEC for a show of one character (with ``--puppet`` as
    ``output_arg``), CHARACTER=SPEC for any; a character not given plays to the simulated
    puppet, said in one line. ``audio``, and the outputs opened, are closed if one cannot be."""
    from penpuppet.puppet import open_output
    from penpuppet.puppet.errors import DeviceError, OutputError

    given: dict[str, str] = {}
    solo = ensemble.solo()
    for value in args.output or (["sim"] if solo is not None else []):  # (none: all to sim)
        name, sep, spec = value.partition("=")
        if not sep and solo is not None:
            name, spec = solo.name, value
        elif not sep:
            raise UsageError(
                f"--output {value}: show {args.show} has {len(ensemble.characters)} characters "
                f"({', '.join(ensemble.names)}): give each its output as --output CHARACTER=SPEC"
            )
        elif name not in ensemble.names:
            raise UsageError(
                f"--output {value}: show {args.show} has no character {name!r} "
                f"(its characters: {', '.join(ensemble.names)})"
            )
        if name in given:
            raise UsageError(f"--output {value}: {name} has its output already ({given[name]})")
        given[name] = spec
    if solo is not None:
        args.output = given[solo.name]
        return {solo.name: output_arg(args, solo, audio)}
    if getattr(args, "puppet", None):
        raise UsageError("--puppet is for a show of one character: a show of several has each's")
    if rest := [n for n in ensemble.names if n not in given]:
        say(f"{', '.join(rest)} {'plays' if len(rest) == 1 else 'play'} to sim (no --output "
            f"{rest[0]}=SPEC)")  # fmt: skip
    opened: dict[str, Output] = {}
    try:
        for c in ensemble.characters:
            spec = given.get(c.name, "sim")
            try:
                opened[c.name] = open_output(spec, c.show.rig, c.show.puppet)
            except DeviceError:
                raise
            except OutputError as e:
                raise OutputError(f"--output {c.name}={spec} with its puppet: {e}") from None
    except BaseException:
        for output in opened.values():
            output.close()
        if audio is not None:
            audio.device.close()
        raise
    return opened


def puppet_arg(args: argparse.Namespace, rig: Rig) -> Puppet | None:
    """The puppet of ``--puppet`` (None without it), which must fit ``rig``."""
    if not getattr(args, "puppet", None):
        return None
    from penpuppet.puppet.files import load_puppet

    return load_puppet(args.puppet, rig)[0]


def add_audio_device(p: argparse.ArgumentParser) -> None:
    """``--audio-device``: where a show's audio goes, for the commands that play it."""
    p.add_argument(
        "--audio-device",
        default="default",
        metavar="NAME",
        help="where the show's audio plays, and the show's time follows it: default (the "
        "system's), null (no sound: the null device keeps the audio clock), a playback device "
        "by (part of) its name, or list to print them (--speed changes the pitch with it, as "
        "a tape does; a show without audio keeps its own clock)",
    )


def audio_arg(args: argparse.Namespace, show: Show | Ensemble) -> Audio | None:
    """The show's audio on ``--audio-device``, or None for a show without (or only muted)
    audio. Its files are read, and the device opened, before any output is: a bad file is one
    line naming its track, and the puppet never moves."""
    from penpuppet.show.audio import program
    from penpuppet.sound.device import DEFAULT, AudioDevice, AudioDeviceError
    from penpuppet.sound.read import AudioError
    from penpuppet.stage.play import Audio

    try:
        mix = program(show)
    except AudioError as e:
        raise UsageError(f"{args.show}: {e}") from None  # the show, then its track
    if mix is None:
        return None
    try:
        device = AudioDevice(args.audio_device, mix.rate)
    except AudioDeviceError as e:
        raise UsageError(str(e)) from None
    if device.is_null and args.audio_device == DEFAULT:
        say("audio: the system has no playback device: playing to the null device (silent)")
    return Audio(mix, device)


def list_audio_devices() -> int:
    """``--audio-device list``: the playback devices, one a line (and null, always there)."""
    from penpuppet.sound.device import AudioDeviceError, playback_devices

    try:
        names = playback_devices()
    except AudioDeviceError as e:
        raise UsageError(str(e)) from None
    for name in names:
        print(name)
    print("null  (no sound: the show's time still follows the audio)")
    return 0
