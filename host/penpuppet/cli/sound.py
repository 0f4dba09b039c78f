"""``penpuppet lipsync``: a voice made into a take of the mouth (lip sync's shapes) or of the jaw
(its loudness), each parser's options beside what the command does."""

from __future__ import annotations

# imports inside functions: each waits for the command that needs it, so --help stays fast
import argparse
import json
import math
import sys
from typing import TYPE_CHECKING, Any

from penpuppet.cli.args import (
    ParserError,
    add_layer,
    add_record,
    add_show,
    add_written,
    layer_arg,
    positive,
    record_arg,
    say,
    show_arg,
    take_start,
)
from penpuppet.cli.completion import completes, rigs

if TYPE_CHECKING:
    from penpuppet.perform.takes import ChannelTake
    from penpuppet.rig import Rig
    from penpuppet.show.journal import Lock
    from penpuppet.show.model import Show
    from penpuppet.sound.lipsync import Cue


def setup_lipsync(p: argparse.ArgumentParser) -> None:
    p.description = (
        "Makes a voice (WAV, FLAC, OGG or MP3) into a take of the rig's mouth. By default lip "
        "sync: pocketsphinx finds the phones (offline, English), aligned to --text when given "
        "(closer than recognising them), and each becomes one of Rhubarb Lip Sync's nine mouth "
        "shapes, A-H and X (X in silences), each opening the jaw by its share. With --jaw, the "
        "voice's loudness opens the jaw, gated so that only a voice does (not music or noise). "
        "The take file holds an ordinary channel take (host/docs/formats.md, Take file); with "
        "-o - JSON lines go to standard output instead: {t, shape} for each change of shape, "
        "or {t, value} (the jaw in degrees) every 10 ms with --jaw. With --show and --record "
        "the take goes into a show as a recorded take does (its journal, its layer by the "
        "rule capture follows), where it layers, masks and mutes like any other."
    )
    p.epilog = (
        'example: penpuppet lipsync hello.wav --text "Hello there. Welcome to my haunted house." '
        "-o mouth.json"
    )
    p.add_argument("audio", help="the voice: a sound file (mixed to mono, any rate)")
    p.add_argument("--text", help="the words spoken, to align to rather than recognise")
    p.add_argument(
        "--jaw", action="store_true", help="the jaw from the voice's loudness, not mouth shapes"
    )
    add_written(
        p, "the take file to write, or - for JSON lines on standard output", "TAKE", default=""
    )
    rig = p.add_argument(
        "--rig",
        help="the rig the take drives: a rig file or a bundled rig (default: the show's rig "
        "with --show, else skull)",
    )
    completes(rig, rigs)
    add_show(p, "--show")
    add_record(p)
    add_layer(p, "record into", "mouth, or jaw with --jaw")
    p.add_argument(
        "--at",
        type=take_start,
        metavar="S",
        default=0.0,
        help="where the voice starts on the show's timeline, and so the take (default 0)",
    )
    p.add_argument("--channel", default="jaw", help="the rig's joint that is the jaw (default jaw)")
    p.add_argument(
        "--closed", type=float, metavar="DEG", help="the jaw's angle shut (default: as drawn)"
    )
    p.add_argument(
        "--open",
        type=float,
        metavar="DEG",
        help="the jaw's angle fully open (default: the end of its limits furthest from shut)",
    )
    p.add_argument(
        "--attack", type=positive, default=0.015, metavar="S", help="opening time (default 0.015)"
    )
    p.add_argument(
        "--release", type=positive, default=0.06, metavar="S", help="closing time (default 0.06)"
    )
    p.set_defaults(func=cmd_lipsync)


def cmd_lipsync(args: argparse.Namespace) -> int:
    if args.jaw and args.text is not None:
        raise ParserError("--text: the loudness jaw (--jaw) does not use the words")
    if not args.output and args.record is None:
        raise ParserError("-o/--output or --record: say where the take goes")
    if args.record is not None and args.show is None:
        raise ParserError("--record: give --show, the show the take is added to")
    if args.show is not None and args.rig is not None:
        raise ParserError("--rig: the take drives the show's rig (--show)")
    from penpuppet.sound.voice import read_voice

    voice = read_voice(args.audio)  # bad audio is said before anything is locked or written
    lock = record_arg(args, args.show) if args.record is not None else None
    try:
        show = show_arg(args.show, quiet=lock is not None) if args.show is not None else None
        take, cues = _make(args, voice, show.rig if show is not None else None)
        if args.output == "-":
            _print_lines(args, take, cues)
        elif args.output:
            _save(args, take, cues, show.rig.name if show is not None else args.rig or "skull")
        if show is not None and lock is not None:
            _record(args, show, take, lock)
    finally:
        if lock is not None:
            lock.drop()
    return 0


def _make(args: argparse.Namespace, voice: Any, rig: Rig | None) -> tuple[ChannelTake, list[Cue]]:
    from penpuppet.rig import load_rig
    from penpuppet.sound.jaw import jaw_settings, jaw_take
    from penpuppet.sound.lipsync import lip_sync, mouth_take
    from penpuppet.sound.voice import RATE

    rig = rig or load_rig(args.rig or "skull")
    settings = jaw_settings(
        rig, args.channel, args.closed, args.open, attack=args.attack, release=args.release
    )
    start = args.at
    if args.jaw:
        return jaw_take(voice, settings, args.channel, start), []
    cues = lip_sync(voice, args.text)
    return mouth_take(cues, voice.size / RATE, rig, settings, args.channel, start), cues


def _print_lines(args: argparse.Namespace, take: ChannelTake, cues: list[Cue]) -> None:
    if args.jaw:
        for t, (value,) in zip(take.samples.t, take.samples.values, strict=True):
            value = round(math.degrees(float(value)), 4)
            print(json.dumps({"t": round(float(t), 6), "value": value}))
    else:
        for cue in cues:
            print(json.dumps({"t": cue.t, "shape": cue.shape}))
    sys.stdout.flush()


def _save(args: argparse.Namespace, take: ChannelTake, cues: list[Cue], rig: str) -> None:
    from penpuppet.show.takefile import TakeFile, save_take_file

    method = "loudness" if args.jaw else "shapes"
    shapes = tuple((c.t, c.shape) for c in cues)
    save_take_file(TakeFile(take, rig, args.audio, method, args.text, shapes), args.output)
    print(
        f"{args.output}: {len(take.samples)} samples of {', '.join(take.channels)} over "
        f"{take.samples.duration:.2f} s" + (f", {len(cues)} mouth shapes" if cues else ""),
        file=sys.stderr,
    )


def _record(args: argparse.Namespace, show: Show, take: ChannelTake, lock: Lock) -> None:
    """The take recorded into ``--record`` as capture records one: journaled, then saved."""
    from penpuppet.show.recording import Recorder

    if args.layer is None:
        args.layer = "jaw" if args.jaw else "mouth"
    placed = layer_arg(args, show, captured=take.channels)
    rec = Recorder(
        show, args.record, placed.layer, start=take.start, channels=take.channels, lock=lock
    )
    for t, values in zip(take.samples.t, take.samples.values, strict=True):
        rec.add_values(float(t), [float(v) for v in values])
    rec.finish()
    if rec.warning:
        say(rec.warning)
    print(
        f"recorded {len(take.samples)} samples ({take.samples.duration:.2f} s) of "
        f"{', '.join(take.channels)} into layer {placed.layer.name!r} of {args.record}",
        file=sys.stderr,
    )
