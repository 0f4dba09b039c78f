"""``penpuppet gui``: the desktop app on a show, a screenshot of it, or (with no display) the
headless demo.

The handler imports the app (Qt) when it runs, so that ``--help`` stays fast.
"""

from __future__ import annotations

# imports inside functions: each waits for the command that needs it, so --help stays fast
import argparse
import sys

from penpuppet.cli.args import UsageError, add_output, add_show, size
from penpuppet.cli.show import cmd_demo  # with no display, the app is the demo


def setup_gui(p: argparse.ArgumentParser) -> None:
    p.description = (
        "Opens the app on a show (a file or a bundled name; none: a new character), with the "
        "puppet on --output. With no display it says so and runs the headless demo (pictures "
        "in --demo-folder) instead."
    )
    p.epilog = "example: penpuppet gui dog --output feetech:/dev/ttyUSB0"
    add_show(p, nargs="?")
    add_output(p)
    p.add_argument("--screenshot", metavar="PNG", help="render the window offscreen and exit")
    p.add_argument("--window", type=size, default=(1280, 800), metavar="WxH", help="window size")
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
    from penpuppet.gui.app import has_display, run

    if args.screenshot is None and not has_display():
        print("penpuppet: no display: running the headless demo instead", file=sys.stderr)
        args.size, args.no_play = (640, 360), False
        args.output = args.demo_folder
        if not os.path.isdir(args.output):
            os.makedirs(args.output, exist_ok=True)
        return cmd_demo(args)
    if args.screenshot is not None:
        folder = os.path.dirname(args.screenshot) or "."
        if not os.path.isdir(folder):
            raise UsageError(f"{args.screenshot}: no folder {folder}")
    return run(args.show, args.output, args.screenshot, args.window, started)
