"""``penpuppet bench``: speed figures as one JSON object.

The handler imports the bench when it runs, so that ``--help`` stays fast.
"""

from __future__ import annotations

# imports inside functions: each waits for the command that needs it, so --help stays fast
import argparse
import json


def setup_bench(p: argparse.ArgumentParser) -> None:
    p.description = (
        "Measures speed (IK, key interpolation, the pipeline, exports, the outputs, the "
        "firmware, the app) against peers where there are some, and prints one JSON object "
        "of figures. Speed targets live here, never in the tests."
    )
    p.epilog = "example: penpuppet bench --only ik --quick"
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


def cmd_bench(args: argparse.Namespace) -> int:
    from penpuppet.bench import run_bench

    print(json.dumps(run_bench(args.only, quick=args.quick), indent=2))
    return 0
