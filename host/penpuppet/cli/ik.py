"""``penpuppet ik``: inverse kinematics on a rig, the pose printed as JSON.

The handler imports what it uses when it runs, so that ``--help`` stays fast.
"""

from __future__ import annotations

# imports inside functions: each waits for the command that needs it, so --help stays fast
import argparse
import json
import sys
from typing import Any

from penpuppet.cli.args import ParserError, UsageError, add_puppet, iteration_count, joint_target
from penpuppet.cli.completion import completes, rigs

IK_NOT_REACHED = 3  # the exit code of an ik whose goal is out of reach (the pose is still printed)


def setup_ik(p: argparse.ArgumentParser) -> None:
    p.description = (
        "Move effectors to goals with the others pinned (multi-constraint CCD). With no "
        "target, prints the rest pose (or --pose). Exit 3 (with a line on standard error) when "
        "a goal is not reached: the pose printed is then the nearest the solver found."
    )
    p.epilog = "example: penpuppet ik child --target hand_r=40,0 --png child.png"
    rig = p.add_argument("rig", help="a rig file, or a bundled rig by name (see `penpuppet rigs`)")
    completes(rig, rigs)
    p.add_argument(
        "--target",
        type=joint_target,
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
        type=iteration_count,
        default=500,
        metavar="N",
        help="the CCD iterations at most, 0 to 1000000 (default: 500)",
    )
    p.add_argument("--png", metavar="FILE", help="also draw the result to a PNG")
    add_puppet(p, "for its limits: the solution stays within them")
    p.set_defaults(func=cmd_ik)


def cmd_ik(args: argparse.Namespace) -> int:
    import math

    if args.tolerance is not None and not args.tolerance > 0:
        raise ParserError("--tolerance: must be a positive number")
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
        from penpuppet.fileio import check_writable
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
