"""``penpuppet gui``: the desktop app on a show, a screenshot of it, or (with no display) the
headless demo.

The handler imports the app (Qt) when it runs, so that ``--help`` stays fast.
"""

from __future__ import annotations

# imports inside functions: each waits for the command that needs it, so --help stays fast
import argparse
import sys

from penpuppet.cli.args import UsageError, add_audio_device, add_output, add_show, size


def setup_gui(p: argparse.ArgumentParser) -> None:
    p.description = (
        "Opens the app on a show (a file or a bundled name; none: a new character), with the "
        "puppet on --output. With no display (none named, or the one named does not answer) "
        "it says so and runs the headless demo instead: the IK picture and the show's GIF in "
        "--demo-folder, then the show (the walk if none is given) played to --output."
    )
    p.epilog = "example: penpuppet gui dog --output feetech:/dev/ttyUSB0"
    add_show(p, nargs="?")
    add_output(p)
    add_audio_device(p)
    p.add_argument("--screenshot", metavar="PNG", help="render the window offscreen and exit")
    p.add_argument(
        "--window",
        type=size,
        default=(1280, 800),
        metavar="WxH",
        help="window size, at least 1024x640 (default: 1280x800)",
    )
    p.add_argument(
        "--demo-folder",
        default="out",
        metavar="FOLDER",
        help="with no display: where the demo's pictures go, made if missing (default: out)",
    )
    p.set_defaults(func=cmd_gui)


def cmd_gui(args: argparse.Namespace) -> int:
    import os
    import time

    started = time.perf_counter()
    from penpuppet.gui.app import display_problem, run
    from penpuppet.gui.palette import WINDOW_MIN as smallest

    if args.window[0] < smallest[0] or args.window[1] < smallest[1]:
        raise UsageError(
            f"--window {args.window[0]}x{args.window[1]}: the window is at least "
            f"{smallest[0]}x{smallest[1]} (nothing fits in less)"
        )
    if args.audio_device == "list":
        from penpuppet.cli.args import list_audio_devices

        return list_audio_devices()
    if args.screenshot is None and (problem := display_problem()) is not None:
        return headless(args, problem)
    if args.screenshot is not None:
        folder = os.path.dirname(args.screenshot) or "."
        if not os.path.isdir(folder):
            raise UsageError(f"{args.screenshot}: no folder {folder}")
    return run(args.show, args.output, args.screenshot, args.window, started, args.audio_device)


def headless(args: argparse.Namespace, problem: str) -> int:
    """The app's stand-in with no display: the IK picture and the show's GIF, then the show
    played to ``--output``. The show and the output are opened before anything is written, so
    a bad name or output is one line and an empty folder."""
    import os

    from penpuppet.cli.args import output_arg, show_arg
    from penpuppet.cli.demo import run_demo
    from penpuppet.cli.show import exit_code
    from penpuppet.export import export_gif, progress_bar
    from penpuppet.stage.play import play
    from penpuppet.stage.status import StatusLine

    show = show_arg(args.show if args.show is not None else "walk")
    folder = args.demo_folder
    if os.path.exists(folder) and not os.path.isdir(folder):
        raise UsageError(f"{folder}: not a folder")
    output = output_arg(args, show)
    print(f"penpuppet: {problem}: running the headless demo instead", file=sys.stderr)
    try:
        try:
            os.makedirs(folder, exist_ok=True)
        except OSError as e:
            raise UsageError(f"{folder}: cannot make the folder: {e.strerror}") from None
        size = (640, 360)
        picture = run_demo(os.path.join(folder, "child-ik.png"), size)
        print(
            f"wrote {picture.path} (child posed by IK: residual {picture.residual:.2g}, "
            f"{picture.iterations} iterations)",
            flush=True,
        )
        gif = os.path.join(folder, f"{show.name}.gif")
        export_gif(show, gif, 25.0, size, progress_bar(os.path.basename(gif)))
        print(f"wrote {gif} (the {show.name} show: {show.duration:g} s)", flush=True)
    except BaseException:
        output.stop()  # the puppet safe before the error is said
        raise
    return exit_code(play(show, output, status=StatusLine()))
