"""``penpuppet lipsync``: a voice made into a take of the mouth (lip sync's shapes) or of the jaw
(its loudness), each parser's options beside what the command does."""

from __future__ import annotations

# imports inside functions: each waits for the command that needs it, so --help stays fast
import argparse
import json
import math
import sys

from penpuppet.cli.args import ParserError, add_written, positive
from penpuppet.cli.completion import completes, rigs


def setup_lipsync(p: argparse.ArgumentParser) -> None:
    p.description = (
        "Makes a voice (WAV, FLAC, OGG or MP3) into a take of the rig's mouth. By default lip "
        "sync: pocketsphinx finds the phones (offline, English), aligned to --text when given "
        "(closer than recognising them), and each becomes one of Rhubarb Lip Sync's nine mouth "
        "shapes, A-H and X (X in silences), each opening the jaw by its share. With --jaw, the "
        "voice's loudness opens the jaw, gated so that only a voice does (not music or noise). "
        "The take file holds an ordinary channel take (host/docs/formats.md, Take file); with "
        "-o - JSON lines go to standard output instead: {t, shape} for each change of shape, "
        "or {t, value} (the jaw in degrees) every 10 ms with --jaw."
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
    add_written(p, "the take file to write, or - for JSON lines on standard output", "TAKE")
    rig = p.add_argument(
        "--rig",
        default="skull",
        help="the rig the take drives: a rig file or a bundled rig (default skull)",
    )
    completes(rig, rigs)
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
    from penpuppet.rig import load_rig
    from penpuppet.show.takefile import TakeFile, save_take_file
    from penpuppet.sound.jaw import jaw_settings, jaw_take
    from penpuppet.sound.lipsync import lip_sync, mouth_take
    from penpuppet.sound.voice import RATE, read_voice

    rig = load_rig(args.rig)
    settings = jaw_settings(
        rig, args.channel, args.closed, args.open, attack=args.attack, release=args.release
    )
    voice = read_voice(args.audio)
    if args.jaw:
        take = jaw_take(voice, settings, args.channel)
        cues = []
    else:
        cues = lip_sync(voice, args.text)
        take = mouth_take(cues, voice.size / RATE, rig, settings, args.channel)
    if args.output == "-":
        if args.jaw:
            for t, (value,) in zip(take.samples.t, take.samples.values, strict=True):
                value = round(math.degrees(float(value)), 4)
                print(json.dumps({"t": round(float(t), 6), "value": value}))
        else:
            for cue in cues:
                print(json.dumps({"t": cue.t, "shape": cue.shape}))
        sys.stdout.flush()
        return 0
    method = "loudness" if args.jaw else "shapes"
    shapes = tuple((c.t, c.shape) for c in cues)
    save_take_file(TakeFile(take, rig.name, args.audio, method, args.text, shapes), args.output)
    print(
        f"{args.output}: {len(take.samples)} samples of {', '.join(take.channels)} over "
        f"{take.samples.duration:.2f} s" + (f", {len(cues)} mouth shapes" if cues else ""),
        file=sys.stderr,
    )
    return 0
