"""The ``penpuppet`` command line. Imports stay inside the commands so that start-up is fast."""

from __future__ import annotations

import argparse
import json
import sys
from collections.abc import Sequence
from typing import Any

from penpuppet import __version__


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
    from penpuppet.demo import run_demo

    _check_writable(args.output)
    result = run_demo(args.output, args.size)
    print(
        f"wrote {result.path} (child posed by IK: residual {result.residual:.2g}, "
        f"{result.iterations} iterations)"
    )
    return 0


def cmd_ik(args: argparse.Namespace) -> int:
    from penpuppet.rig import joint_positions, load_rig, solve_ik
    from penpuppet.rig.files import load_pose, pose_to_dict

    rig = load_rig(args.rig)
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

        _check_writable(args.png)
        save_png(render_pose(rig, pose, targets=targets, pinned=pins if targets else ()), args.png)
        print(f"wrote {args.png}", file=sys.stderr)
    return 0


def cmd_check(args: argparse.Namespace) -> int:
    from penpuppet.rig import load_rig

    rig = load_rig(args.file)
    print(
        f"{args.file}: rig {rig.name!r}, {len(rig.joints)} joints, {len(rig.links)} links, "
        f"root {rig.root}, effectors {', '.join(rig.effector_names) or 'none'}"
    )
    return 0


def cmd_rigs(args: argparse.Namespace) -> int:
    from penpuppet.rig import load_rig
    from penpuppet.rig.files import library_names

    for name in library_names():
        rig = load_rig(name)
        print(
            f"{name:8} {len(rig.joints):3} joints  root {rig.root:10} "
            f"effectors {', '.join(rig.effector_names)}"
        )
    return 0


def cmd_bench(args: argparse.Namespace) -> int:
    from penpuppet.bench import run_bench

    print(json.dumps(run_bench(args.only, quick=args.quick), indent=2))
    return 0


def _check_writable(path: str) -> None:
    import os

    folder = os.path.dirname(os.path.abspath(path))
    if not os.path.isdir(folder):
        raise UsageError(f"{path}: the folder {folder} does not exist")
    if os.path.isdir(path):
        raise UsageError(f"{path}: is a folder")


# -- parser --------------------------------------------------------------------------------------


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="penpuppet",
        description="Perform a 2D character with a pen and mirror it onto a real puppet.",
    )
    parser.add_argument("--version", action="version", version=f"penpuppet {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")

    p = sub.add_parser("demo", help="pose the bundled child by IK and write a picture of it")
    p.add_argument("-o", "--output", default="penpuppet-demo.png", help="PNG to write")
    p.add_argument("--size", type=_size, default=(640, 640), metavar="WxH")
    p.set_defaults(func=cmd_demo)

    p = sub.add_parser(
        "ik",
        help="solve inverse kinematics on a rig and print the pose as JSON",
        description="Move effectors to goals with the others pinned (multi-"
        "constraint CCD). With no target, prints the rest pose (or --pose).",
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
    p.add_argument("--max-iterations", type=int, default=500)
    p.add_argument("--png", metavar="FILE", help="also draw the result to a PNG")
    p.set_defaults(func=cmd_ik)

    p = sub.add_parser("check", help="validate a rig file: exit 0, or print every problem")
    p.add_argument("file")
    p.set_defaults(func=cmd_check)

    p = sub.add_parser("rigs", help="list the bundled characters")
    p.set_defaults(func=cmd_rigs)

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


def main(argv: Sequence[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    if args.command is None:
        parser.print_help()
        return 2
    if getattr(args, "max_iterations", 1) < 0:
        parser.error("--max-iterations: must not be negative")
    if getattr(args, "tolerance", None) is not None and not args.tolerance > 0:
        parser.error("--tolerance: must be a positive number")
    from penpuppet.fileio import FileProblem
    from penpuppet.rig.model import RigError

    try:
        return args.func(args)
    except RigError as e:
        where = f"{e.source}: " if e.source else ""
        for problem in e.problems:
            print(f"penpuppet: {where}{problem}", file=sys.stderr)
        return 1
    except (FileProblem, UsageError, ValueError) as e:
        print(f"penpuppet: {e}", file=sys.stderr)
        return 1
    except KeyboardInterrupt:
        return 130
    except BrokenPipeError:
        return 0
