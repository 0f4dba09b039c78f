"""``penpuppet live``: a show performed from a pen source, headless, optionally recorded.

Handlers import what they use when they run: ``--help`` imports this module, and numpy and the
rest come only with a run.
"""

from __future__ import annotations

# imports inside functions: each waits for the command that needs it, so --help stays fast
import argparse
import sys
from typing import TYPE_CHECKING

from penpuppet.cli.args import (
    UsageError,
    add_audio_device,
    add_layer,
    add_output,
    add_record,
    add_sacn_in,
    add_show,
    add_start,
    append_at,
    audio_arg,
    ensemble_arg,
    layer_arg,
    list_audio_devices,
    outputs_arg,
    record_arg,
    sacn_in_arg,
    say,
)
from penpuppet.cli.completion import completes, pens
from penpuppet.cli.show import exit_code

if TYPE_CHECKING:
    from collections.abc import Iterable

    from penpuppet.pen.source import PenSettings
    from penpuppet.pen.trace import PanelSample
    from penpuppet.show.journal import Lock
    from penpuppet.show.model import Ensemble, Show


def setup_live(p: argparse.ArgumentParser) -> None:
    p.description = (
        "Performs a show from a pen source, headless: each pen sample, mapped onto the "
        "control panel, poses the character through a key set and drives the output in real "
        "time. With --record the take is journaled as it comes (nothing is lost to a crash) "
        "and saved into the show when the pen source ends or Ctrl-C stops it. In a show of several "
        "characters the pen performs the --character named and the others play along, each "
        "on its own output (--output CHARACTER=SPEC)."
    )
    p.epilog = "example: penpuppet live --pen hid --show walk --output pca9685:1 --record mine.json"
    pen = p.add_argument(
        "--pen",
        required=True,
        metavar="SOURCE",
        help="trace:FILE (JSON lines), hidrec:FILE (a recording), hid or hid:PATH",
    )
    completes(pen, pens)
    add_show(p, "--show", required=True)
    add_record(p)
    add_layer(p, "perform into", "the first layer of pen takes only, else a new one, swing")
    p.add_argument(
        "--key-set",
        help="the key set to map the pen through (default: the one the layer's last pen take "
        "used, else the first)",
    )
    add_start(p)
    add_output(p, characters=True)
    p.add_argument(
        "--character",
        metavar="NAME",
        help="in a show of several characters, the one the pen performs (the others play "
        "along, each on its own --output)",
    )
    p.add_argument(
        "--fast",
        action="store_true",
        help="do not wait for the samples' times (for tests and batch work; no audio plays)",
    )
    add_audio_device(p)
    add_sacn_in(p)
    p.set_defaults(func=cmd_live)


def cmd_live(args: argparse.Namespace) -> int:
    if args.audio_device == "list":
        return list_audio_devices()
    lock = record_arg(args, args.show)
    try:
        return _live(args, lock)
    finally:
        if lock is not None:
            lock.drop()  # (the recorder let it go already, unless it never started)


def _live(args: argparse.Namespace, lock: Lock | None) -> int:
    from pathlib import Path

    from penpuppet.stage.live import live
    from penpuppet.stage.status import StatusLine
    from penpuppet.stage.troupe import Troupe

    ensemble = ensemble_arg(args.show, quiet=lock is not None)
    show = _performed(args, ensemble)
    if not show.key_sets:
        raise UsageError(f"show {show.name!r} has no key set to perform through")
    placed = layer_arg(args, show, key_set=args.key_set)
    layer, key_set = placed.layer, placed.key_set
    assert key_set is not None  # a pen take's placement names its key set
    start = append_at(show) if args.start is None else args.start
    show = show.with_layer(layer)  # a layer made, or given its mask, for the take
    ks = show.key_set(key_set)
    samples, realtime = _pen_source(args, show.pen, ks.cols / ks.rows)
    desk = sacn_in_arg(args, show)
    try:
        audio = audio_arg(args, ensemble) if realtime else None  # the sound plays as performed
        outputs = outputs_arg(args, ensemble, audio)
    except BaseException:
        if desk is not None:
            desk.close()
        raise
    output = outputs.pop(show.name)
    along = Troupe.of(ensemble, outputs) if outputs else None
    if desk is not None:
        from penpuppet.control.sacn_in import DeskOutput

        output = DeskOutput(output, desk.start(), show.rig)
    result = live(
        show,
        samples,
        output,
        layer=layer,
        key_set=key_set,
        start=start,
        record_to=Path(args.record) if args.record else None,
        realtime=realtime,
        stamped=args.pen.split(":", 1)[0] == "hid",
        status=StatusLine(),
        lock=lock,
        audio=audio,
        along=along,
    )
    if result.error is not None:
        print(f"penpuppet: {result.error}; they are saved in {args.record}", file=sys.stderr)
        return 1
    if not result.samples and not result.interrupted:
        print(f"penpuppet: --pen {args.pen}: gave no pen sample: nothing was performed",
              file=sys.stderr)  # fmt: skip
        return 1
    return exit_code(result)


def _performed(args: argparse.Namespace, ensemble: Ensemble) -> Show:
    """The character ``--character`` names (the show itself, for a show of one)."""
    solo = ensemble.solo()
    if solo is not None and args.character in (None, solo.name):
        return solo
    if args.character is None or args.character not in ensemble.names:
        said = "has no character {args.character!r}" if args.character else "has"
        raise UsageError(
            f"show {args.show} {said.format(args=args)} {len(ensemble.characters)} characters "
            f"({', '.join(ensemble.names)}): say which the pen performs with --character NAME"
        )
    if args.record:
        raise UsageError(
            f"--record: show {args.show} has several characters, and a take is recorded into "
            "a show of one (record into the character's own show)"
        )
    return ensemble.character(args.character).show


def _pen_source(
    args: argparse.Namespace, settings: PenSettings | None, panel_aspect: float
) -> tuple[Iterable[PanelSample], bool]:
    """``--pen``'s samples (see ``pen.source.pen_source``), its refusals said as the CLI's."""
    from penpuppet.pen.hid.device import TabletError
    from penpuppet.pen.source import UnknownSource, pen_source

    try:
        return pen_source(args.pen, settings, panel_aspect, args.fast, say)
    except UnknownSource as e:
        raise UsageError(f"--pen {e}") from None
    except TabletError as e:
        raise UsageError(str(e)) from None
