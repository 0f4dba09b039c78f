"""The ``penpuppet`` command line, laid out as pip's commands.

``COMMANDS`` names every command's module (under ``penpuppet.cli``) and summary. A command's
module is imported only when that command runs or its help is asked, so that ``penpuppet
--help`` lists them all without loading any. A module holds, for each of its commands,
``setup_NAME(parser)`` (the options; a space in the name is an underscore: ``setup_pen_decode``)
beside ``cmd_NAME(args)`` (what it does); options several commands share are in ``args``.

Here too: the errors every command may raise, each mapped to its exit code and one line on
standard error, and SIGTERM and SIGHUP made to stop as Ctrl-C does.
"""

from __future__ import annotations

# imports inside functions: each waits for the command that needs it, so --help stays fast
import argparse
import importlib
import os
import sys
from collections.abc import Collection, Sequence
from dataclasses import dataclass

from penpuppet import __version__
from penpuppet.cli.args import HelpFormatter, ParserError, UsageError


@dataclass(frozen=True)
class Command:
    module: str | None  # None: a group, of the commands named "GROUP NAME" below it
    summary: str
    metavar: str = "ACTION"  # a group's usage: what it calls the command under it
    # a group's --help (a command's own are set beside its options, by its setup_NAME)
    description: str | None = None
    example: str | None = None


COMMANDS: dict[str, Command] = {  # in the order ``penpuppet --help`` lists them
    "demo": Command(
        "show",
        "the main job: play the bundled walk to the simulated puppet, and write pictures of it",
    ),
    "gui": Command("gui", "the desktop app: draw, pose, bind, perform and layer with a pen"),
    "ik": Command("ik", "solve inverse kinematics on a rig and print the pose as JSON"),
    "check": Command("show", "validate a show or rig: exit 0, or print every problem"),
    "recover": Command("show", "add a take cut off by a crash (its journal) to its show"),
    "play": Command("show", "play a show in real time to an output"),
    "export": Command("show", "export a show: joint angles as CSV, or the animation"),
    "devices": Command("pen", "list pen tablets and serial ports"),
    "pen": Command(
        None,
        "pen data: decode recordings, record a tablet",
        description="Pen data without the app: decode a hid-recorder file into pen samples, "
        "or record a tablet into one.",
        example="example: penpuppet pen decode tablet.hid",
    ),
    "pen decode": Command("pen", "print the samples of a hid-recorder file as JSON lines"),
    "pen record": Command("pen", "record a tablet to a hid-recorder file"),
    "live": Command("live", "perform a show from a pen source, optionally recording"),
    "serve": Command("serve", "the headless show controller: cues over OSC to the outputs"),
    "rigs": Command("show", "list the bundled characters"),
    "calibrate": Command("puppet", "calibrate a puppet channel by channel, guided"),
    "capture": Command("puppet", "record the puppet moved by hand as a take"),
    "lipsync": Command("sound", "make a voice into a take: mouth shapes, or the jaw from loudness"),
    "sim": Command(
        None,
        "emulate a device: on a pseudo-terminal (prints pty: PATH) or the network",
        "DEVICE",
        description="Rehearse without hardware: each emulates a device, behind a "
        "pseudo-terminal (prints pty: PATH) or on the network (prints listening: HOST:PORT), "
        "and runs until Ctrl-C; point --output at it.",
        example="example: penpuppet sim feetech --ids 1-12",
    ),
    "sim feetech": Command("puppet", "a bus of Feetech servos"),
    "sim link": Command("firmware", "penpuppet's firmware, run behind a pty"),
    "sim sacn": Command("dmx", "an sACN (E1.31) node: prints the DMX frames it receives"),
    "sim artnet": Command("dmx", "an Art-Net node: prints the DMX frames it receives"),
    "flash": Command("firmware", "build the firmware and flash an Arduino Uno or Nano"),
    "image": Command("firmware", "make a show into a show image the controller plays alone"),
    "upload": Command("firmware", "upload a short show image into the firmware's EEPROM"),
    "scan": Command("puppet", "list the servos on a bus: feetech:PORT[@BAUD]"),
    "timecode": Command(
        None,
        "MIDI timecode: list ports, send it, watch it",
        description="MIDI timecode without a show: list the MIDI ports, send timecode from "
        "a time (a source to rehearse against), or watch a port as a chase sees it.",
        example="example: penpuppet timecode send tcp:127.0.0.1:9800 --offset 01:00:00:00",
    ),
    "timecode ports": Command("timecode", "list the MIDI inputs and outputs"),
    "timecode send": Command("timecode", "send MIDI timecode in real time"),
    "timecode watch": Command("timecode", "chase a port's MIDI timecode and print what it reads"),
    "timecode ltc": Command("ltc", "write an LTC (SMPTE linear timecode) track as a WAV file"),
    "doctor": Command("doctor", "check the set-up (devices, groups, tools) and say what to fix"),
    "bench": Command("bench", "measure speed; prints one JSON object of figures"),
    "completion": Command("completion", "print the shell completion script: bash or zsh"),
}


def build_parser(load: Collection[str] = COMMANDS) -> argparse.ArgumentParser:
    """The parser, with the options of the commands named in ``load`` (all by default; ``main``
    loads the one it runs); the others are there with their summaries only."""
    parser = argparse.ArgumentParser(
        prog="penpuppet",
        description="Perform a 2D character with a pen and mirror it onto a real puppet. "
        "`penpuppet COMMAND --help` says what a command does, its options and an example.",
        epilog="example: penpuppet play walk --output sim",
        formatter_class=HelpFormatter,
    )
    parser.add_argument("--version", action="version", version=f"penpuppet {__version__}")
    groups = {"": parser.add_subparsers(dest="command", metavar="COMMAND")}
    for name, command in COMMANDS.items():
        group, _, word = name.rpartition(" ")
        p = groups[group].add_parser(word, help=command.summary, formatter_class=HelpFormatter)
        if command.module is None:
            p.description, p.epilog = command.description, command.example
            groups[name] = p.add_subparsers(
                dest=f"{name}_command", metavar=command.metavar, required=True
            )
        elif name in load:
            module = importlib.import_module(f"penpuppet.cli.{command.module}")
            getattr(module, "setup_" + name.replace(" ", "_"))(p)
    return parser


def named(argv: Sequence[str]) -> list[str]:
    """The command ``argv`` runs or asks the help of, as ``COMMANDS`` names it (none, for
    ``penpuppet --help`` or a name it does not know): no option of ``penpuppet`` or of a
    group takes a value, so its first words that are not options name it."""
    words = [a for a in argv if not a.startswith("-")][:2]
    for n in (2, 1):
        if (name := " ".join(words[:n])) in COMMANDS:
            return [name]
    return []


def _stop_on_signals() -> None:
    """SIGTERM and SIGHUP stop like Ctrl-C, so every output reaches its safe state on the way."""
    import signal

    def interrupt(signum: int, frame: object) -> None:
        raise KeyboardInterrupt

    for sig in (signal.SIGTERM, signal.SIGHUP):
        signal.signal(sig, interrupt)


def main(argv: Sequence[str] | None = None) -> int:
    argv = sys.argv[1:] if argv is None else list(argv)
    if "_ARGCOMPLETE" in os.environ:  # a TAB, in a shell that sourced `penpuppet completion`
        from penpuppet.cli.completion import complete

        complete(lambda words: build_parser(named(words)))  # prints the completions, exits
    parser = build_parser(named(argv))
    args = parser.parse_args(argv)
    if args.command is None:
        parser.print_help()
        return 2
    from penpuppet.fileio import FileProblem, FormatError
    from penpuppet.puppet.errors import OutputError

    _stop_on_signals()

    try:
        return args.func(args)
    except ParserError as e:
        parser.error(str(e))
    except FormatError as e:
        where = f"{e.source}: " if e.source else ""
        for problem in e.problems:
            print(f"penpuppet: {where}{problem}", file=sys.stderr)
        return 1
    except (FileProblem, UsageError, OutputError, ValueError, KeyError) as e:
        if isinstance(e, KeyError):
            e = e.args[0] if e.args else e
        print(f"penpuppet: {e}", file=sys.stderr)
        return 1
    except KeyboardInterrupt:
        return 130
    except BrokenPipeError:
        return 0
    except OSError as e:  # what no reader or writer turned into a FileProblem: stdout full, ...
        where = f" ({e.filename})" if e.filename else ""
        print(f"penpuppet: cannot go on: {e.strerror or e}{where}", file=sys.stderr)
        return 1
