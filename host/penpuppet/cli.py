"""The ``penpuppet`` command line. Imports stay inside the commands so that start-up is fast."""

from __future__ import annotations

import argparse
import json
import sys
from collections.abc import Sequence
from typing import Any

from penpuppet import __version__
from penpuppet.fileio import check_writable


class UsageError(Exception):
    """A command-line argument that cannot be used; the message says which and why."""


def _point(text: str) -> tuple[float, float]:
    import math

    try:
        x, y = (float(v) for v in text.split(","))
    except ValueError:
        raise ValueError(f"expected X,Y, got {text!r}") from None
    if not (math.isfinite(x) and math.isfinite(y)):
        raise ValueError(f"expected finite numbers, got {text!r}")
    return x, y


def _target(text: str) -> tuple[str, tuple[float, float]]:
    name, sep, rest = text.partition("=")
    if not sep or not name:
        raise argparse.ArgumentTypeError(f"expected JOINT=X,Y, got {text!r}")
    try:
        return name, _point(rest)
    except ValueError as e:
        raise argparse.ArgumentTypeError(f"{name}: {e}") from None


def _seconds(text: str) -> float:
    import math

    try:
        v = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected seconds, got {text!r}") from None
    if not (math.isfinite(v) and v >= 0):
        raise argparse.ArgumentTypeError(f"expected a time of 0 s or later, got {text!r}")
    return v


def _start(text: str) -> float:
    """A take's place on the timeline: what the show format can hold."""
    v = _seconds(text)
    if v > 1e7:
        raise argparse.ArgumentTypeError(f"a take starts at 10000000 s at the latest, got {text!r}")
    return v


def _iterations(text: str) -> int:
    try:
        v = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a whole number, got {text!r}") from None
    if not 0 <= v <= 1_000_000:
        raise argparse.ArgumentTypeError(f"expected 0 to 1000000 iterations, got {text!r}")
    return v


def _positive(text: str) -> float:
    import math

    try:
        v = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a number, got {text!r}") from None
    if not (math.isfinite(v) and v > 0):
        raise argparse.ArgumentTypeError(f"expected a positive number, got {text!r}")
    return v


def _size(text: str) -> tuple[int, int]:
    try:
        w, h = (int(v) for v in text.lower().split("x"))
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected WIDTHxHEIGHT, got {text!r}") from None
    if not (16 <= w <= 8192 and 16 <= h <= 8192):
        raise argparse.ArgumentTypeError(f"sizes run from 16 to 8192 pixels, got {text!r}")
    return w, h


# -- commands ------------------------------------------------------------------------------------


def cmd_demo(args: argparse.Namespace) -> int:
    import os

    from penpuppet.demo import run_demo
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


def cmd_gui(args: argparse.Namespace) -> int:
    import time

    started = time.perf_counter()
    from penpuppet.gui.app import has_display, run

    if args.screenshot is None and not has_display():
        print("penpuppet: no display: running the headless demo instead", file=sys.stderr)
        args.size, args.no_play = (640, 360), False
        args.output = args.demo_folder
        if not __import__("os").path.isdir(args.output):
            __import__("os").makedirs(args.output, exist_ok=True)
        return cmd_demo(args)
    if args.screenshot is not None:
        folder = __import__("os").path.dirname(args.screenshot) or "."
        if not __import__("os").path.isdir(folder):
            raise UsageError(f"{args.screenshot}: no folder {folder}")
    return run(args.show, args.output, args.screenshot, args.window, started)


IK_NOT_REACHED = 3  # the exit code of an ik whose goal is out of reach (the pose is still printed)


def cmd_ik(args: argparse.Namespace) -> int:
    import math

    from penpuppet.rig import joint_positions, load_rig, solve_ik
    from penpuppet.rig.files import load_pose, pose_to_dict

    rig = load_rig(args.rig)
    if args.puppet:  # the puppet's calibrated ranges become the joints' limits
        from penpuppet.puppet.files import load_puppet
        from penpuppet.puppet.model import attach

        rig = attach(rig, load_puppet(args.puppet, rig)[0])
    pose = load_pose(rig, args.pose) if args.pose else rig.rest
    targets: dict[str, tuple[float, float]] = {}
    for name, point in args.target:
        if name in targets:
            raise UsageError(f"--target {name}: given twice")
        targets[name] = point
    for name in [*targets, *args.pin, *args.free]:
        if name not in rig.index:
            raise UsageError(
                f"{name!r} is not a joint of rig {rig.name!r} "
                f"(joints: {', '.join(rig.joint_names)})"
            )
    if rig.root in targets:
        raise UsageError(f"--target {rig.root}: the root translates, it is not an IK target")
    pins = list(args.pin) if args.pin else [e for e in rig.effector_names if e not in targets]
    pins = [p for p in pins if p not in args.free and p not in targets]
    out: dict[str, Any] = {"rig": rig.name}
    if targets:
        kwargs = {} if args.tolerance is None else {"tolerance": args.tolerance}
        result = solve_ik(
            rig, pose, targets, pinned=pins, max_iterations=args.max_iterations, **kwargs
        )
        pose, residual, iterations, converged = (
            result.pose,
            result.residual,
            result.iterations,
            result.converged,
        )
    else:
        residual, iterations, converged = 0.0, 0, True
    out["pose"] = pose_to_dict(rig, pose)
    out["joints"] = {n: list(p) for n, p in joint_positions(rig, pose).items()}
    out["targets"] = {n: list(p) for n, p in targets.items()}
    out["pinned"] = pins if targets else []
    out["residual"] = residual
    out["iterations"] = iterations
    out["converged"] = converged
    print(json.dumps(out, indent=2))
    if args.png:
        from penpuppet.render import render_pose, save_png

        check_writable(args.png)
        save_png(render_pose(rig, pose, targets=targets, pinned=pins if targets else ()), args.png)
        print(f"wrote {args.png}", file=sys.stderr)
    if not converged:
        far = ", ".join(
            f"{n} {math.dist(out['joints'][n], g):.3g} from its goal" for n, g in targets.items()
        )
        print(
            f"penpuppet: ik: the goal is not reached: {far} (residual {residual:.3g} over "
            f"{iterations} iterations; the pose printed is the nearest found)",
            file=sys.stderr,
        )
        return IK_NOT_REACHED
    return 0


def cmd_check(args: argparse.Namespace) -> int:
    from penpuppet.show.model import Show
    from penpuppet.show.recovery import load_any

    item, pending = load_any(args.file)  # only reads: a journal is reported, not recovered
    if isinstance(item, Show):
        takes = sum(len(layer.takes) for layer in item.layers)
        print(
            f"{args.file}: show {item.name!r}, rig {item.rig.name!r}, "
            f"{len(item.key_sets)} key sets, {len(item.layers)} layers, {takes} takes, "
            f"{item.duration:.2f} s"
        )
        if pending is not None:
            print(f"journal: {pending.describe()}")
        from penpuppet.render import skin_report  # the exports' own image loader

        errors, warnings = skin_report(item)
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


def cmd_recover(args: argparse.Namespace) -> int:
    import os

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


def _open_show(spec: str, quiet: bool = False):
    """A show for a command that reads it: as it is on disk; a journal beside it is said in
    one line (``penpuppet recover`` folds it in) and left alone. ``quiet``: this command
    holds the journal itself (it records into the show)."""
    from penpuppet.show.recovery import open_show

    opened = open_show(spec)
    if (notice := opened.notice(recording=quiet)) is not None:
        print(f"penpuppet: {notice}", file=sys.stderr)
    return opened.show


def _append_at(show) -> float:
    """Where a new take goes by default: at the show's end (see ``append_time``)."""
    from penpuppet.show.recording import append_time

    try:
        return append_time(show)
    except ValueError as e:
        raise UsageError(f"{e}: give --start") from None


def _record_target(args: argparse.Namespace, show_spec: str):
    """The lock on ``--record OUT``'s journal, OUT made safe to record into (see
    ``claim_target``); None without --record."""
    from penpuppet.show.recording import TargetRefused, claim_target

    if args.record is None:
        return None
    try:
        return claim_target(
            args.record, show_spec, lambda text: print(f"penpuppet: {text}", file=sys.stderr)
        )
    except TargetRefused as e:
        raise UsageError(f"--record {e}") from None


def cmd_play(args: argparse.Namespace) -> int:
    from penpuppet.stage.play import play
    from penpuppet.stage.status import StatusLine

    show = _open_show(args.show)
    output = _open_output(args, show)
    result = play(
        show,
        output,
        t_from=args.t_from,
        t_to=args.t_to,
        loop=args.loop,
        speed=args.speed,
        status=StatusLine(),
    )
    return _exit_code(result)


def _exit_code(result) -> int:
    """130 for Ctrl-C; 1 (and one line) if the output was lost and never came back."""
    if result.interrupted:
        return 130
    if result.lost:
        print(
            f"penpuppet: the output was lost and did not come back: {result.lost}",
            file=sys.stderr,
        )
        return 1
    return 0


def cmd_export(args: argparse.Namespace) -> int:
    import os

    from penpuppet import export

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
    show = _open_show(args.show)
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
        count = export.export_gif(show, target, fps, args.size, bar)
    elif args.format == "mp4":
        try:
            count = export.export_mp4(show, target, fps, args.size, bar)
        except RuntimeError as e:
            raise UsageError(str(e)) from None
    else:
        count = export.export_png(show, target, fps, args.size, bar)
    unit = "rows" if args.format == "csv" else "frames"
    where = "standard output" if target == "-" else target
    print(
        f"wrote {where} ({count} {unit} at {fps:g} fps)",
        file=sys.stderr if target == "-" else sys.stdout,
    )
    return 0


def cmd_live(args: argparse.Namespace) -> int:
    lock = _record_target(args, args.show)
    try:
        return _live(args, lock)
    finally:
        if lock is not None:
            lock.drop()  # (the recorder let it go already, unless it never started)


def _live(args: argparse.Namespace, lock) -> int:
    from pathlib import Path

    from penpuppet.perform.layers import Layer
    from penpuppet.perform.takes import PenTake
    from penpuppet.stage.live import live
    from penpuppet.stage.status import StatusLine

    show = _open_show(args.show, quiet=lock is not None)
    if not show.key_sets:
        raise UsageError(f"show {show.name!r} has no key set to perform through")
    names = [layer.name for layer in show.layers]
    pen_layers = [
        layer for layer in show.layers if any(isinstance(t, PenTake) for t in layer.takes)
    ]
    layer_name = args.layer or (pen_layers[0].name if pen_layers else "live")
    if layer_name in names:
        layer = show.layer(layer_name)
    else:
        layer = Layer(layer_name, (), frozenset(show.rig.joint_names))
    key_set = args.key_set
    if key_set is None:
        used = [t.key_set for t in layer.takes if isinstance(t, PenTake)]
        key_set = used[-1] if used else show.key_sets[0].name
    show.key_set(key_set)  # raises for an unknown name
    start = _append_at(show) if args.start is None else args.start
    ks = show.key_set(key_set)
    samples, realtime = _pen_source(args, show.pen, ks.cols / ks.rows)
    output = _open_output(args, show)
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
    )
    if result.error is not None:
        print(f"penpuppet: {result.error}; they are saved in {args.record}", file=sys.stderr)
        return 1
    if not result.samples and not result.interrupted:
        print(f"penpuppet: --pen {args.pen}: gave no pen sample: nothing was performed",
              file=sys.stderr)  # fmt: skip
        return 1
    return _exit_code(result)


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


def _pen_source(args: argparse.Namespace, settings, panel_aspect: float):
    """``--pen``'s samples (see ``pen.source.pen_source``), its refusals said as the CLI's."""
    from penpuppet.pen.hid.device import TabletError
    from penpuppet.pen.source import UnknownSource, pen_source

    def say(text: str) -> None:
        print(f"penpuppet: {text}", file=sys.stderr, flush=True)

    try:
        return pen_source(args.pen, settings, panel_aspect, args.fast, say)
    except UnknownSource as e:
        raise UsageError(f"--pen {e}") from None
    except TabletError as e:
        raise UsageError(str(e)) from None


def cmd_devices(args: argparse.Namespace) -> int:
    import os

    from penpuppet.pen.hid.device import TabletError, digitizers, hid_module

    tablets: list[dict[str, Any]] = []
    tablet_error = None
    try:
        found = digitizers(hid_module())
    except TabletError as e:
        tablet_error, found = str(e), []
    for d in found:
        path = d["path"].decode() if isinstance(d["path"], bytes) else str(d["path"])
        usable = not path.startswith("/dev/") or os.access(path, os.R_OK | os.W_OK)
        tablets.append(
            {
                "id": f"{d['vendor_id']:04x}:{d['product_id']:04x}",
                "product": d.get("product_string") or "",
                "path": path,
                "usage": f"{d['usage_page']:04x}:{d['usage']:02x}",
                "access": usable,
            }
        )
    ports: list[dict[str, Any]] = []
    port_error = None
    try:
        from serial.tools import list_ports
    except ImportError:
        port_error = "pyserial is not installed"
    else:
        for p in sorted(list_ports.comports(), key=lambda p: p.device):
            ports.append({"device": p.device, "description": p.description, "hwid": p.hwid})
    if args.json:
        print(
            json.dumps(
                {
                    "tablets": tablets,
                    "tablets_error": tablet_error,
                    "serial_ports": ports,
                    "serial_ports_error": port_error,
                },
                indent=2,
            )
        )
        return 0
    if tablet_error:
        print(f"pen tablets: {tablet_error}")
    elif not tablets:
        print("pen tablets: none found")
    else:
        print(f"pen tablets ({len(tablets)}):")
        _table(
            ["id", "product", "path", "usage", "access"],
            [
                [t["id"], t["product"] or "?", t["path"], t["usage"],
                 "yes" if t["access"] else "no: install hardware/99-penpuppet.rules, replug"]
                for t in tablets
            ],
        )  # fmt: skip
    if port_error:
        print(f"serial ports: {port_error}")
    elif not ports:
        print("serial ports: none found")
    else:
        print(f"serial ports ({len(ports)}):")
        _table(["port", "description", "hardware id"], [list(p.values()) for p in ports])
    return 0


def _table(headings: list[str], rows: list[list[str]]) -> None:
    """Columns under their headings, two spaces apart, indented by two."""
    widths = [max(len(str(c)) for c in col) for col in zip(headings, *rows, strict=False)]
    for row in (headings, *rows):
        print("  " + "  ".join(str(c).ljust(w) for c, w in zip(row, widths, strict=True)).rstrip())


def cmd_pen_decode(args: argparse.Namespace) -> int:
    from penpuppet.pen.hid.decoder import Decoder, NoPen
    from penpuppet.pen.hid.recording import pen_device, read_recording

    devices = read_recording(args.file)
    if args.device is not None:
        if not 0 <= args.device < len(devices):
            raise UsageError(f"{args.file}: --device {args.device}: it holds {len(devices)}")
        device = devices[args.device]
    else:
        device = pen_device(devices, args.file)
    try:
        decoder = Decoder(device.descriptor, device.vendor_id, device.product_id)
    except NoPen as e:
        raise UsageError(f"{args.file}: {e}") from None
    count = 0
    for t, data in device.events:
        sample = decoder.decode(data, t)
        if sample is not None:
            print(json.dumps(sample.as_dict()))
            count += 1
    for problem, n in decoder.problems.items():
        print(f"penpuppet: {args.file}: {n} report(s) skipped: {problem}", file=sys.stderr)
    if device.events and not count:
        raise UsageError(f"{args.file}: none of its {len(device.events)} reports is a pen sample")
    return 0


def cmd_pen_record(args: argparse.Namespace) -> int:
    from penpuppet.pen.hid.device import Tablet, TabletError
    from penpuppet.pen.hid.recording import record_tablet, write_recording

    check_writable(args.output, probe=True)  # before the performance, not after it
    try:
        tablet = Tablet(args.device).open()
    except TabletError as e:
        raise UsageError(str(e)) from None
    name = tablet.info.get("product_string") or "the tablet"
    print(f"recording {name}; Ctrl-C stops", file=sys.stderr)
    device = record_tablet(tablet, args.seconds)
    write_recording(device, args.output)
    print(f"wrote {args.output} ({len(device.events)} reports)")
    return 0


def _open_output(args: argparse.Namespace, show):
    """The output of ``--output``, with the puppet of ``--puppet`` or the show's; a puppet that
    does not fit it is said with the file (or show) it came from."""
    from penpuppet.puppet import open_output
    from penpuppet.puppet.errors import OutputError

    puppet = _puppet_file(args, show.rig)
    try:
        return open_output(args.output, show.rig, show.puppet, puppet)
    except OutputError as e:
        source = f"the puppet {args.puppet}" if puppet is not None else f"show {args.show}'s puppet"
        raise OutputError(f"--output {args.output} with {source}: {e}") from None


def _puppet_file(args: argparse.Namespace, rig):
    if not getattr(args, "puppet", None):
        return None
    from penpuppet.puppet.files import load_puppet

    return load_puppet(args.puppet, rig)[0]


def _ask(prompt: str) -> str:
    sys.stderr.write(prompt + ("" if prompt.endswith(" ") else "\n> "))
    sys.stderr.flush()
    line = sys.stdin.readline()
    if not line:
        raise UsageError("calibration cut short: no more input")
    return line.rstrip("\n")


def cmd_calibrate(args: argparse.Namespace) -> int:
    from penpuppet.puppet import descriptor, descriptors
    from penpuppet.puppet.calibrate import CalibrationError
    from penpuppet.puppet.files import PUPPET_FORMAT, save_puppet
    from penpuppet.show.puppets import calibration_source

    backend = args.output.split(":", 1)[0]
    guided = [d.name for d in descriptors() if d.calibrate is not None]
    if backend not in guided:
        drives = " or ".join(f"{name}:" for name in guided)
        raise UsageError(f"--output {args.output}: calibrate drives {drives} outputs")
    source = args.puppet
    found = calibration_source(source, backend)
    puppet, rig_ref = found.puppet, found.rig_ref
    if puppet.backend != backend:
        raise UsageError(f"{source} is a {puppet.backend} puppet; --output is {args.output}")
    out = args.out or found.file
    check_writable(out, probe=True)  # before the guided session, not after it

    from penpuppet.fileio import check_replaceable, output_target

    check_replaceable(out, output_target(out), PUPPET_FORMAT)  # not over a show, say
    calibrate = descriptor(backend).calibrate
    assert calibrate is not None
    try:
        result = calibrate(args.output, puppet, _ask)
    except CalibrationError as e:
        raise UsageError(str(e)) from None
    save_puppet(result, rig_ref, out)
    for c in result.channels:
        print(
            f"{c.address:>4} {c.drive:12} centre {c.neutral:8.1f}  range {c.minimum:8.1f} .. "
            f"{c.maximum:8.1f}"
        )
    print(f"wrote {out}" + (" (and the limits into the servos)" if backend == "feetech" else ""))
    return 0


def cmd_capture(args: argparse.Namespace) -> int:
    from pathlib import Path

    from penpuppet.puppet import descriptor, descriptors
    from penpuppet.puppet.files import puppet_for
    from penpuppet.stage.capture import capture

    backend = args.output.split(":", 1)[0]
    readable = [d.name for d in descriptors() if d.readable is not None]
    if backend not in readable:
        needs = " or ".join(f"{name}:" for name in readable)
        raise UsageError(f"capture reads servos back: it needs a {needs} output")
    read_back = descriptor(backend).readable
    assert read_back is not None
    lock = _record_target(args, args.show)
    try:
        show = _open_show(args.show, quiet=True)
        puppet = _puppet_file(args, show.rig) or puppet_for(show.rig, backend, show.puppet)
        start = _append_at(show) if args.start is None else args.start
        print(
            "torque off: move the puppet by hand; Ctrl-C ends the take", file=sys.stderr, flush=True
        )
        result = capture(
            show,
            Path(args.record),
            puppet,
            read_back(args.output, puppet),
            layer=args.layer,
            start=start,
            seconds=args.seconds,
            lock=lock,
        )
    finally:
        if lock is not None:
            lock.drop()
    take = result.layer(args.layer).takes[-1]
    print(
        f"recorded {len(take.samples)} samples ({take.samples.duration:.2f} s) of "
        f"{len(take.channels)} channels into layer {args.layer!r} of {args.record}"
    )
    return 0


def firmware_folder():
    from penpuppet.puppet.link import firmware

    if not firmware.available():
        raise UsageError(
            "the firmware sources are not next to this penpuppet (they come with "
            "its repository: firmware/)"
        )
    return firmware.FOLDER


def cmd_sim_link(args: argparse.Namespace) -> int:
    import os

    from penpuppet.puppet.link import firmware

    firmware_folder()
    built = firmware.build(args.engine)
    if built.returncode != 0:
        hint = (
            " (the simavr engine needs gcc-avr, avr-libc and libsimavr-dev; --engine native "
            "needs only gcc)"
            if args.engine == "simavr"
            else ""
        )
        raise UsageError(
            f"building the firmware failed: {built.stderr.strip() or built.stdout}{hint}"
        )
    if args.hang_at is not None and (args.engine != "simavr" or args.hang_at <= 0):
        raise UsageError(
            "--hang-at needs the simavr engine (it hangs the simulated chip) and a time above 0"
        )
    argv = firmware.argv(args.engine, args.pulses, hang_at_ms=args.hang_at)
    sys.stdout.flush()
    os.execv(argv[0], argv)
    return 0  # not reached


def cmd_flash(args: argparse.Namespace) -> int:
    import shutil

    from penpuppet.puppet.link import firmware

    firmware_folder()
    built = firmware.build_avr()
    if built.returncode != 0:
        raise UsageError(
            "building the firmware failed (it needs gcc-avr and avr-libc): "
            f"{built.stderr.strip() or built.stdout}"
        )
    if args.dry_run:
        print(" ".join(firmware.avrdude_argv(args.port, args.board)))
        return 0
    if shutil.which("avrdude") is None:
        raise UsageError("flashing needs avrdude (Debian package avrdude)")
    if not firmware.flash(args.port, args.board):
        raise UsageError(
            f"avrdude failed on {args.port}: check the port and the board "
            f"(--board {args.board}; an older Nano wants --board nano-old)"
        )
    print(f"flashed {firmware.HEX.name} to the {args.board} on {args.port}")
    return 0


def cmd_sim(args: argparse.Namespace) -> int:
    import signal

    from penpuppet.puppet.feetech.sim import Faults, FeetechEmulator, parse_ids

    emulator = FeetechEmulator(parse_ids(args.ids), args.model, Faults.parse(args.faults))
    print(f"pty: {emulator.path}", flush=True)
    print(
        f"emulating {len(emulator.servos)} {args.model} servos (IDs {args.ids}) at "
        f"{args.baud} baud; Ctrl-C stops",
        file=sys.stderr,
        flush=True,
    )
    signal.signal(signal.SIGTERM, lambda *_: (_ for _ in ()).throw(KeyboardInterrupt()))
    try:
        emulator.run()
    except KeyboardInterrupt:
        pass
    finally:
        emulator.stop()
    return 0


def cmd_scan(args: argparse.Namespace) -> int:
    from penpuppet.puppet.errors import OutputError
    from penpuppet.puppet.feetech import parse_spec
    from penpuppet.puppet.feetech.protocol import error_names
    from penpuppet.puppet.feetech.scan import model_of, scan_bus

    port, baud = parse_spec(args.spec)
    bus = scan_bus(port, baud, args.model)
    bus.open()
    found = 0
    try:
        print(f"{'id':>3}  {'model':10} {'position':>8} {'voltage':>7} {'temp':>5}")
        for ident in args.ids:
            number = bus.ping(ident)
            if number is None:
                continue
            found += 1
            model = model_of(number)
            if model is None:
                print(f"{ident:>3}  {'unknown':10} (model number {number}: not a family we speak)")
                continue
            name = model.name
            if model is not bus.model:
                print(f"{ident:>3}  {name:10} (another family: scan with --model {name})")
                continue
            try:
                status = bus.status(ident)  # position, voltage, temperature: one READ
            except OutputError as e:
                print(f"{ident:>3}  {name:10} (answers pings, but {e.args[0].split(': ', 1)[1]})")
                continue
            pos, volts, temp = int(status["position"]), status["voltage"], status["temperature"]
            bits = error_names(bus.errors.get(ident, 0))
            errors = f"  reports {', '.join(bits)}" if bits else ""
            print(f"{ident:>3}  {name:10} {pos:>8} {volts:>6.1f}V {temp:>4.0f}C{errors}")
    finally:
        bus.close()
    print(f"{found} servo(s) on {port} at {baud} baud", file=sys.stderr)
    return 0 if found else 1


def cmd_bench(args: argparse.Namespace) -> int:
    from penpuppet.bench import run_bench

    print(json.dumps(run_bench(args.only, quick=args.quick), indent=2))
    return 0


# -- parser --------------------------------------------------------------------------------------


SHOW_HELP = (
    "a show file, a bundled show (walk, long-jump, trot, slither, shadow-play) or a character, "
    "for its show (child, dog, snake, shadow)"
)
OUTPUT = {
    "default": "sim",
    "metavar": "SPEC",
    "help": "where the poses go: sim, pca9685:BUS[:ADDR,...] (pca9685:sim simulated), "
    "feetech:PORT[@BAUD] or link:PORT[@BAUD] (default: sim)",
}
SIZE = {
    "type": _size,
    "default": (640, 360),
    "metavar": "WxH",
    "help": "picture size in pixels (default: 640x360; MP4 rounds down to even numbers)",
}


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="penpuppet",
        description="Perform a 2D character with a pen and mirror it onto a real puppet.",
    )
    parser.add_argument("--version", action="version", version=f"penpuppet {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")

    p = sub.add_parser(
        "demo",
        help="the main job: play the bundled walk to the simulated "
        "puppet, and write pictures of it",
        epilog="example: penpuppet demo -o out --no-play",
    )
    p.add_argument(
        "-o",
        "--output",
        default=".",
        metavar="FOLDER",
        help="where child-ik.png and walk.gif go, made if missing (default: here)",
    )
    p.add_argument("--size", **SIZE)
    p.add_argument("--no-play", action="store_true", help="only write the pictures")
    p.set_defaults(func=cmd_demo)

    p = sub.add_parser(
        "gui",
        help="the desktop app: draw, pose, bind, perform and layer with a pen",
        description="Opens the app on a show (a file or a bundled name; none: a new "
        "character), with the puppet on --output. With no display it says so and runs the "
        "headless demo (pictures in --demo-folder) instead.",
        epilog="example: penpuppet gui dog --output feetech:/dev/ttyUSB0",
    )
    p.add_argument("show", nargs="?", help=SHOW_HELP)
    p.add_argument("--output", **OUTPUT)
    p.add_argument("--screenshot", metavar="PNG", help="render the window offscreen and exit")
    p.add_argument("--window", type=_size, default=(1280, 800), metavar="WxH", help="window size")
    p.add_argument(
        "--demo-folder",
        default="out",
        metavar="FOLDER",
        help="with no display: where the demo's pictures go, made if missing (default: out)",
    )
    p.set_defaults(func=cmd_gui)

    p = sub.add_parser(
        "ik",
        help="solve inverse kinematics on a rig and print the pose as JSON",
        description="Move effectors to goals with the others pinned (multi-"
        "constraint CCD). With no target, prints the rest pose (or --pose). Exit 3 (with a "
        "line on standard error) when a goal is not reached: the pose printed is then the "
        "nearest the solver found.",
        epilog="example: penpuppet ik child --target hand_r=40,0 --png child.png",
    )
    p.add_argument("rig", help="a rig file, or a bundled rig by name (see `penpuppet rigs`)")
    p.add_argument(
        "--target",
        type=_target,
        action="append",
        default=[],
        metavar="JOINT=X,Y",
        help="goal for a joint (repeatable)",
    )
    p.add_argument(
        "--pin",
        action="append",
        default=[],
        metavar="EFFECTOR",
        help="pin only these effectors (default: every effector without a target)",
    )
    p.add_argument(
        "--free",
        action="append",
        default=[],
        metavar="EFFECTOR",
        help="release an effector that would otherwise be pinned",
    )
    p.add_argument("--pose", metavar="POSE.json", help="start from this pose (default: rest)")
    p.add_argument(
        "--tolerance",
        type=float,
        help="stop distance, rig units (default: 1e-3 of the mean link length)",
    )
    p.add_argument(
        "--max-iterations",
        type=_iterations,
        default=500,
        metavar="N",
        help="the CCD iterations at most, 0 to 1000000 (default: 500)",
    )
    p.add_argument("--png", metavar="FILE", help="also draw the result to a PNG")
    p.add_argument("--puppet", metavar="FILE", help="solve within this puppet's calibrated limits")
    p.set_defaults(func=cmd_ik)

    p = sub.add_parser(
        "check",
        help="validate a show or rig: exit 0, or print every problem",
        description="Reads a show or rig and prints what it holds, or every problem with its "
        "place (exit 1). Only reads: a journal beside a show is described, not recovered.",
        epilog="example: penpuppet check my-show.json",
    )
    p.add_argument("file", help="a show or rig file, or a bundled one by name")
    p.set_defaults(func=cmd_check)

    p = sub.add_parser(
        "recover",
        help="add a take cut off by a crash (its journal) to its show",
        description="A recording keeps its samples in SHOW.journal as it goes. If it was cut "
        "off (a crash, kill -9, a full disk), this adds the take to the show: the result is "
        "checked, saved and read back before the journal is removed. Nothing else reads a "
        "journal into a show; `check` says what this would do.",
        epilog="example: penpuppet recover my-show.json --to my-show-recovered.json",
    )
    p.add_argument("show", help="the show file the journal belongs to")
    p.add_argument(
        "--to",
        metavar="FILE",
        help="save the recovered show here instead (the show and its journal stay as they are)",
    )
    p.set_defaults(func=cmd_recover)

    p = sub.add_parser(
        "play",
        help="play a show in real time to an output",
        epilog="example: penpuppet play trot --output pca9685:1 --loop",
    )
    p.add_argument("show", help=SHOW_HELP)
    p.add_argument(
        "--from",
        dest="t_from",
        type=_seconds,
        default=0.0,
        metavar="S",
        help="start here, seconds into the show (default: 0)",
    )
    p.add_argument(
        "--to", dest="t_to", type=_seconds, metavar="S", help="stop here (default: the end)"
    )
    p.add_argument("--loop", action="store_true", help="loop the range until Ctrl-C")
    p.add_argument(
        "--speed",
        type=_positive,
        default=1.0,
        metavar="X",
        help="how fast: 1 is real time, 0.5 half speed (default: 1)",
    )
    p.add_argument("--output", **OUTPUT)
    p.add_argument("--puppet", metavar="FILE", help="a calibrated puppet file for the output")
    p.set_defaults(func=cmd_play)

    p = sub.add_parser(
        "export",
        help="export a show: joint angles as CSV, or the animation",
        epilog="example: penpuppet export long-jump --format gif -o jump.gif --fps 30",
    )
    p.add_argument("show", help=SHOW_HELP)
    p.add_argument(
        "--format",
        required=True,
        choices=("csv", "gif", "mp4", "png"),
        help="csv: joint angles a row a frame; gif, mp4: the animation; png: a folder of frames",
    )
    p.add_argument(
        "-o",
        "--output",
        required=True,
        metavar="PATH",
        help="the file to write (a folder of frames for png; - for CSV on standard output)",
    )
    p.add_argument(
        "--fps",
        type=_positive,
        metavar="N",
        help="frames per second (default: 50 for csv, 25 for pictures)",
    )
    p.add_argument("--size", **SIZE)
    p.set_defaults(func=cmd_export)

    p = sub.add_parser("devices", help="list pen tablets and serial ports")
    p.add_argument("--json", action="store_true", help="one JSON object, for scripts")
    p.set_defaults(func=cmd_devices)

    p = sub.add_parser("pen", help="pen data: decode recordings, record a tablet")
    pens = p.add_subparsers(dest="pen_command", metavar="ACTION", required=True)
    q = pens.add_parser("decode", help="print the samples of a hid-recorder file as JSON lines")
    q.add_argument("file")
    q.add_argument("--device", type=int, help="which recorded device (default: the pen)")
    q.set_defaults(func=cmd_pen_decode)
    q = pens.add_parser("record", help="record a tablet to a hid-recorder file")
    q.add_argument("-o", "--output", required=True)
    q.add_argument("--device", metavar="PATH", help="the hidraw path (default: the first tablet)")
    q.add_argument("--seconds", type=_positive)
    q.set_defaults(func=cmd_pen_record)

    p = sub.add_parser(
        "live",
        help="perform a show from a pen source, optionally recording",
        epilog="example: penpuppet live --pen hid --show walk --output pca9685:1 "
        "--record mine.json",
    )
    p.add_argument(
        "--pen",
        required=True,
        metavar="SOURCE",
        help="trace:FILE (JSON lines), hidrec:FILE (a recording), hid or hid:PATH",
    )
    p.add_argument("--show", required=True, help=SHOW_HELP)
    p.add_argument(
        "--record",
        metavar="OUT",
        help="record the take and save the show here (a new file, or the --show file itself)",
    )
    p.add_argument(
        "--layer",
        help="the layer to perform into (new if no layer has that name; "
        "default: the first layer with pen takes)",
    )
    p.add_argument("--key-set", help="the key set to map the pen through")
    p.add_argument(
        "--start",
        type=_start,
        metavar="S",
        help="where the take starts on the timeline (default: the end, to append)",
    )
    p.add_argument("--output", **OUTPUT)
    p.add_argument(
        "--fast",
        action="store_true",
        help="do not wait for the samples' times (for tests and batch work)",
    )
    p.set_defaults(func=cmd_live)

    p = sub.add_parser("rigs", help="list the bundled characters")
    p.set_defaults(func=cmd_rigs)

    p = sub.add_parser("calibrate", help="calibrate a puppet channel by channel, guided")
    p.add_argument("puppet", help="a puppet file, a show, or a rig (bundled name or file)")
    p.add_argument("--output", required=True, metavar="SPEC", help="feetech:PORT or pca9685:BUS")
    p.add_argument(
        "-o",
        "--out",
        metavar="FILE",
        help="the puppet file to write "
        "(default: the puppet file given, else RIG-BACKEND.puppet.json)",
    )
    p.set_defaults(func=cmd_calibrate)

    p = sub.add_parser("capture", help="record the puppet moved by hand as a take")
    p.add_argument("show")
    p.add_argument("--output", required=True, metavar="feetech:PORT[@BAUD]")
    p.add_argument("--record", required=True, metavar="OUT", help="the show file to save")
    p.add_argument("--layer", default="captured")
    p.add_argument("--start", type=_start, metavar="S", help="default: the end (append)")
    p.add_argument("--seconds", type=_positive, metavar="S", help="stop after this long")
    p.add_argument("--puppet", metavar="FILE", help="a calibrated puppet file")
    p.set_defaults(func=cmd_capture)

    p = sub.add_parser("sim", help="emulate a device on a pseudo-terminal (prints pty: PATH)")
    sims = p.add_subparsers(dest="device", metavar="DEVICE", required=True)
    q = sims.add_parser("feetech", help="a bus of Feetech servos")
    q.add_argument("--ids", default="1-12", help="servo IDs, like 1-12 or 1,3,5 (default 1-12)")
    q.add_argument("--model", default="sts3215", choices=("sts3215", "scs0009"))
    q.add_argument("--baud", type=int, default=1_000_000)
    q.add_argument(
        "--faults",
        metavar="SPEC",
        help="drop=P,corrupt=P,garbage=P,silent=ID+ID,error=ID:BITS,seed=N",
    )
    q.set_defaults(func=cmd_sim)
    q = sims.add_parser("link", help="penpuppet's firmware, run behind a pty")
    q.add_argument(
        "--engine",
        choices=("simavr", "native"),
        default="simavr",
        help="simavr: the real ELF on a simulated ATmega328P (default); native: the same "
        "firmware built for this machine",
    )
    q.add_argument("--pulses", metavar="FILE", help="write every pulse as a JSON line")
    q.add_argument(
        "--hang-at",
        type=int,
        metavar="MS",
        help="simavr: hang the firmware's main loop after MS simulated milliseconds, "
        "interrupts still running (the watchdog must stop the pulses and reset it)",
    )
    q.set_defaults(func=cmd_sim_link)

    p = sub.add_parser("flash", help="build the firmware and flash an Arduino Uno or Nano")
    p.add_argument("--port", required=True, help="the board's serial port, e.g. /dev/ttyACM0")
    p.add_argument("--board", choices=("uno", "nano", "nano-old"), default="uno")
    p.add_argument("--dry-run", action="store_true", help="print the avrdude command only")
    p.set_defaults(func=cmd_flash)

    p = sub.add_parser("scan", help="list the servos on a bus: feetech:PORT[@BAUD]")
    p.add_argument("spec", metavar="feetech:PORT[@BAUD]")
    p.add_argument(
        "--model",
        default="sts3215",
        choices=("sts3215", "scs0009"),
        help="the family to speak (STS and SCS differ in byte order)",
    )
    p.add_argument(
        "--ids",
        type=lambda t: __import__("penpuppet.puppet.feetech.sim", fromlist=["parse_ids"]).parse_ids(
            t
        ),
        default=list(range(0, 254)),
        help="IDs to try (default all)",
    )
    p.set_defaults(func=cmd_scan)

    p = sub.add_parser("bench", help="measure speed; prints one JSON object of figures")
    p.add_argument(
        "--only",
        metavar="PREFIX",
        action="append",
        help="run only the figures whose names start with PREFIX (repeatable)",
    )
    p.add_argument(
        "--quick",
        action="store_true",
        help="fewer samples: checks that every figure runs, not a measurement",
    )
    p.set_defaults(func=cmd_bench)
    return parser


def _stop_on_signals() -> None:
    """SIGTERM and SIGHUP stop like Ctrl-C, so every output reaches its safe state on the way."""
    import signal

    def interrupt(signum: int, frame: object) -> None:
        raise KeyboardInterrupt

    for sig in (signal.SIGTERM, signal.SIGHUP):
        signal.signal(sig, interrupt)


def main(argv: Sequence[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    if args.command is None:
        parser.print_help()
        return 2
    if getattr(args, "tolerance", None) is not None and not args.tolerance > 0:
        parser.error("--tolerance: must be a positive number")
    from penpuppet.fileio import FileProblem, FormatError
    from penpuppet.puppet.errors import OutputError

    _stop_on_signals()

    try:
        return args.func(args)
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
