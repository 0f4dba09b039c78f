"""The commands on shows: ``demo``, ``check``, ``recover``, ``play``, ``export`` and ``rigs``,
each parser's options beside what the command does (``live`` is ``cli/live.py``).

Handlers import what they use when they run: ``--help`` imports this module, and numpy,
Pillow and the rest come only with a run.
"""

from __future__ import annotations

# imports inside functions: each waits for the command that needs it, so --help stays fast
import argparse
import sys
import time
from typing import TYPE_CHECKING

from penpuppet.cli.args import (
    UsageError,
    add_audio_device,
    add_output,
    add_puppet,
    add_show,
    add_size,
    add_written,
    audio_arg,
    ensemble_arg,
    list_audio_devices,
    outputs_arg,
    positive,
    seconds,
    show_arg,
)
from penpuppet.cli.completion import completes, shows_and_rigs
from penpuppet.cli.timecode import add_timecode, open_timecode

if TYPE_CHECKING:
    from penpuppet.show.model import Show
    from penpuppet.stage.live import LiveResult
    from penpuppet.stage.play import PlayResult


def setup_demo(p: argparse.ArgumentParser) -> None:
    p.description = (
        "The headless demo: poses the bundled child by IK and draws it to child-ik.png, "
        "renders the walk show to walk.gif (both in -o FOLDER), then plays the walk in real "
        "time to the simulated puppet with a status line of what it receives (Ctrl-C stops)."
    )
    p.epilog = "example: penpuppet demo -o out --no-play"
    add_written(
        p,
        "where child-ik.png and walk.gif go, made if missing (default: here)",
        metavar="FOLDER",
        default=".",
    )
    add_size(p)
    p.add_argument("--no-play", action="store_true", help="only write the pictures")
    p.set_defaults(func=cmd_demo)


def cmd_demo(args: argparse.Namespace) -> int:
    import os

    from penpuppet.cli.demo import run_demo
    from penpuppet.export import export_gif, progress_bar
    from penpuppet.puppet import open_output
    from penpuppet.show.files import load_show
    from penpuppet.stage.play import play
    from penpuppet.stage.status import StatusLine

    if os.path.exists(args.output) and not os.path.isdir(args.output):
        raise UsageError(f"{args.output}: not a folder")
    try:
        os.makedirs(args.output, exist_ok=True)
    except OSError as e:
        raise UsageError(f"{args.output}: cannot make the folder: {e.strerror}") from None
    picture = run_demo(os.path.join(args.output, "child-ik.png"), args.size)
    print(
        f"wrote {picture.path} (child posed by IK: residual {picture.residual:.2g}, "
        f"{picture.iterations} iterations)",
        flush=True,
    )
    show = load_show("walk")
    gif = os.path.join(args.output, "walk.gif")
    export_gif(show, gif, 25.0, args.size, progress_bar("walk.gif"))
    print(f"wrote {gif} (the walk show: {show.duration:g} s)", flush=True)
    if not args.no_play:
        play(show, open_output("sim", show.rig), status=StatusLine())
    return 0


def setup_check(p: argparse.ArgumentParser) -> None:
    p.description = (
        "Reads a show or rig and prints what it holds, or every problem with its place (exit "
        "1). Only reads: a journal beside a show is described, not recovered."
    )
    p.epilog = "example: penpuppet check my-show.json"
    completes(
        p.add_argument("file", help="a show or rig file, or a bundled one by name"), shows_and_rigs
    )
    p.set_defaults(func=cmd_check)


def cmd_check(args: argparse.Namespace) -> int:
    from penpuppet.show.model import Ensemble
    from penpuppet.show.recovery import load_any

    item, pending = load_any(args.file)  # only reads: a journal is reported, not recovered
    if isinstance(item, Ensemble):
        solo = item.solo()
        sound = f", {len(item.audio)} audio tracks" if item.audio else ""
        if solo is not None:
            print(f"{args.file}: show {solo.name!r}, {_told(solo)}{sound}")
        else:
            print(f"{args.file}: show {item.name!r}, {len(item.characters)} characters{sound}")
            for c in item.characters:
                place = f"at ({c.place.offset[0]:g}, {c.place.offset[1]:g}) x{c.place.scale:g}"
                print(f"  {c.name!r} {place}: {_told(c.show)}")
        if pending is not None:
            print(f"journal: {pending.describe()}")
        from penpuppet.render import skin_report  # the exports' own image loader
        from penpuppet.show.audio import audio_report

        errors, warnings = [], []
        for i, c in enumerate(item.characters):
            at = "$." if solo is not None else f"$.characters[{i}]."
            bad, odd = skin_report(c.show)
            errors += [at + line.removeprefix("$.") for line in bad]
            warnings += [at + line.removeprefix("$.") for line in odd]
        errors += audio_report(item)
        for line in warnings:
            print(f"penpuppet: warning: {args.file}: {line}", file=sys.stderr)
        for line in errors:
            print(f"penpuppet: {args.file}: {line}", file=sys.stderr)
        return 1 if errors else 0
    rig = item
    print(
        f"{args.file}: rig {rig.name!r}, {len(rig.joints)} joints, {len(rig.links)} links, "
        f"root {rig.root}, effectors {', '.join(rig.effector_names) or 'none'}"
    )
    return 0


def _told(show: Show) -> str:
    """What ``check`` says of one character's part."""
    takes = sum(len(layer.takes) for layer in show.layers)
    return (
        f"rig {show.rig.name!r}, {len(show.key_sets)} key sets, {len(show.layers)} layers, "
        f"{takes} takes, {show.duration:.2f} s"
    )


def setup_recover(p: argparse.ArgumentParser) -> None:
    p.description = (
        "A recording keeps its samples in SHOW.journal as it goes. If it was cut off (a "
        "crash, kill -9, a full disk), this adds the take to the show: the result is checked, "
        "saved and read back before the journal is removed. Nothing else reads a journal into "
        "a show; `check` says what this would do."
    )
    p.epilog = "example: penpuppet recover my-show.json --to my-show-recovered.json"
    p.add_argument("show", help="the show file the journal belongs to")
    p.add_argument(
        "--to",
        metavar="FILE",
        help="save the recovered show here instead (the show and its journal stay as they are)",
    )
    p.set_defaults(func=cmd_recover)


def cmd_recover(args: argparse.Namespace) -> int:
    import os

    from penpuppet.fileio import check_writable
    from penpuppet.show.files import library_names, load_show_file
    from penpuppet.show.journal import journal_path
    from penpuppet.show.recovery import inspect, recover

    if not args.show:
        raise UsageError("recover '': an empty name names no show file")
    if not os.path.lexists(args.show) and args.show in library_names():
        raise UsageError(f"{args.show} is a bundled show: recover takes a show file")
    jpath = journal_path(args.show)
    if not os.path.lexists(jpath):
        load_show_file(args.show)  # says what is wrong with the show, if anything
        print(f"{args.show}: no journal: nothing to recover")
        return 0
    if not os.path.exists(args.show):
        pending = inspect(args.show)
        what = pending.describe() if pending is not None else str(jpath)
        raise UsageError(
            f"{args.show}: no such file, and its journal needs it ({what}): put the show back "
            "where it was, then recover"
        )
    if args.to is not None:
        check_writable(args.to)
        same = os.path.exists(args.to) and os.path.samefile(args.to, args.show)
        if os.path.lexists(args.to) and not same:
            raise UsageError(
                f"--to {args.to}: the file exists: recover writes a new file (or the show "
                "itself), never over another"
            )
    done = recover(args.show, args.to)
    assert done is not None
    print(done.describe(args.show))
    return 0


def setup_play(p: argparse.ArgumentParser) -> None:
    p.description = (
        "Plays a show in real time to the puppet's output, through the puppet's calibration "
        "and the safety layer, with a status line of what the output receives. The end, "
        "Ctrl-C or SIGTERM stops it in the safe state (exit 130 for either); exit 1 if the "
        "output was lost and never came back. A show with audio plays it, and the poses "
        "follow the audio device's playback position. With --chase the show follows a MIDI "
        "timecode instead (its audio too, moved to it when 40 ms off) until Ctrl-C; "
        "--mtc-out sends the show's time as timecode. A show of several characters plays "
        "each on its own output (--output CHARACTER=SPEC), every frame all of them at the same "
        "show time."
    )
    p.epilog = "example: penpuppet play trot --output pca9685:1 --loop"
    add_show(p)
    p.add_argument(
        "--from",
        dest="t_from",
        type=seconds,
        default=0.0,
        metavar="S",
        help="start here, seconds into the show (default: 0)",
    )
    p.add_argument(
        "--to", dest="t_to", type=seconds, metavar="S", help="stop here (default: the end)"
    )
    p.add_argument("--loop", action="store_true", help="loop the range until Ctrl-C")
    p.add_argument(
        "--speed",
        type=positive,
        default=1.0,
        metavar="X",
        help="how fast: 1 is real time, 0.5 half speed (default: 1); a show's audio plays at "
        "this speed too, its pitch changed with it (not kept)",
    )
    add_output(p, characters=True)
    add_puppet(p)
    add_audio_device(p)
    add_timecode(p)
    p.set_defaults(func=cmd_play)


def cmd_play(args: argparse.Namespace) -> int:
    from penpuppet.stage.play import play_troupe
    from penpuppet.stage.status import StatusLine
    from penpuppet.stage.troupe import Troupe

    if args.audio_device == "list":
        return list_audio_devices()
    ranged = [o for o, v in (("--from", args.t_from), ("--to", args.t_to), ("--loop", args.loop),
              ("--speed", args.speed != 1.0)) if v]  # fmt: skip
    if args.chase is not None and ranged:
        raise UsageError(f"--chase: the timecode says where and how fast, not {ranged[0]}")
    show = ensemble_arg(args.show)
    chase, mtc = open_timecode(args)
    try:
        audio = audio_arg(args, show)  # its files and device first: the puppet waits for them
        outputs = outputs_arg(args, show, audio)
        result = play_troupe(
            Troupe.of(show, outputs),
            show.duration,
            t_from=args.t_from,
            t_to=args.t_to,
            loop=args.loop,
            speed=args.speed,
            status=StatusLine(),
            audio=audio,
            timecode=chase,
            on_frame=None if mtc is None else lambda t, _: mtc.frame(t, time.monotonic()),
        )
    finally:
        for port in (chase, mtc):
            if port is not None:
                port.close()
    return exit_code(result)


def exit_code(result: PlayResult | LiveResult) -> int:
    """130 for Ctrl-C or SIGTERM; 1 (and one line) if the output was lost and never came back."""
    if result.interrupted:
        return 130
    if result.lost:
        print(
            f"penpuppet: the output was lost and did not come back: {result.lost}",
            file=sys.stderr,
        )
        return 1
    return 0


def setup_export(p: argparse.ArgumentParser) -> None:
    p.description = (
        "Writes a show's joint angles a frame as CSV (identical on every run), or its "
        "animation as a GIF, an MP4 (through ffmpeg, with the show's audio mixed in) or a "
        "folder of PNG frames. The show is only read; what is written is written whole or not "
        "at all."
    )
    p.epilog = "example: penpuppet export long-jump --format gif -o jump.gif --fps 30"
    add_show(p)
    p.add_argument(
        "--format",
        required=True,
        choices=("csv", "gif", "mp4", "png"),
        help="csv: joint angles a row a frame; gif, mp4: the animation; png: a folder of frames",
    )
    add_written(
        p,
        "the file to write (a folder of frames for png; - for CSV on standard output)",
        metavar="PATH",
    )
    p.add_argument(
        "--fps",
        type=positive,
        metavar="N",
        help="frames per second (default: 50 for csv, 25 for pictures)",
    )
    add_size(p)
    p.add_argument(
        "--no-skeleton",
        dest="skeleton",
        action="store_false",
        help="gif, mp4, png: draw the skins alone, without the bones and joints over them",
    )
    p.set_defaults(func=cmd_export)


def cmd_export(args: argparse.Namespace) -> int:
    import os

    from penpuppet import export
    from penpuppet.fileio import check_writable

    target = args.output
    if target == "-" and args.format != "csv":
        raise UsageError(f"-o -: only CSV goes to standard output, not {args.format}")
    named = os.path.splitext(target)[1].lower().lstrip(".")
    if named in export.FORMATS and named != args.format:
        raise UsageError(f"-o {target}: the name says {named} and --format is {args.format}")
    if args.format == "mp4" and (args.size[0] % 2 or args.size[1] % 2):
        even = (args.size[0] // 2 * 2, args.size[1] // 2 * 2)
        print(
            f"penpuppet: --size {args.size[0]}x{args.size[1]}: MP4 (H.264) needs even sizes: "
            f"writing {even[0]}x{even[1]}",
            file=sys.stderr,
        )
    if args.format == "png":
        if not target:
            raise UsageError("-o '': an empty path names no folder")
        if target.rstrip("/").endswith(".journal"):
            raise UsageError(f"{target}: a name ending .journal is a recording's: not a folder")
        if os.path.exists(target) and not os.path.isdir(target):
            raise UsageError(f"{target}: PNG frames go into a folder, and this is a file")
        parent = os.path.dirname(os.path.abspath(target))
        if not os.path.isdir(parent):
            raise UsageError(f"{target}: the folder {parent} does not exist")
    elif target != "-":
        check_writable(target)
    show = show_arg(args.show)
    fps = args.fps or (50.0 if args.format == "csv" else 25.0)
    limit = export.MAX_ROWS if args.format == "csv" else export.MAX_FRAMES
    if (count := export.frame_count(show, fps)) > limit:
        raise UsageError(
            f"{args.show}: {show.duration:.0f} s at {fps:g} fps is {count} frames, and an "
            f"export makes at most {limit}: lower --fps"
        )
    bar = export.progress_bar(f"{args.format} {os.path.basename(target)}")
    if args.format == "csv":
        count = export.export_csv(show, target, fps)
    elif args.format == "gif":
        count = export.export_gif(show, target, fps, args.size, bar, args.skeleton)
    elif args.format == "mp4":
        from penpuppet.sound.read import AudioError

        try:
            count = export.export_mp4(show, target, fps, args.size, bar, args.skeleton)
        except AudioError as e:
            raise UsageError(f"{args.show}: {e}") from None  # the show, then its track
        except RuntimeError as e:
            raise UsageError(str(e)) from None
    else:
        count = export.export_png(show, target, fps, args.size, bar, args.skeleton)
    unit = "rows" if args.format == "csv" else "frames"
    where = "standard output" if target == "-" else target
    print(
        f"wrote {where} ({count} {unit} at {fps:g} fps)",
        file=sys.stderr if target == "-" else sys.stdout,
    )
    return 0


def setup_rigs(p: argparse.ArgumentParser) -> None:
    p.description = (
        "Lists the bundled characters: the joints of each, its root, the show its name opens "
        "and its end effectors (the joints IK moves)."
    )
    p.epilog = "example: penpuppet rigs"
    p.set_defaults(func=cmd_rigs)


def cmd_rigs(args: argparse.Namespace) -> int:
    from penpuppet.rig import load_rig
    from penpuppet.rig.files import library_names
    from penpuppet.show.files import CHARACTER_SHOWS

    for name in library_names():
        rig = load_rig(name)
        show = CHARACTER_SHOWS.get(name)
        print(
            f"{name:8} {len(rig.joints):3} joints  root {rig.root:10} "
            f"show {show or '-':12} effectors {', '.join(rig.effector_names)}"
        )
    return 0
