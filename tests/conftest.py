"""Shared helpers: random rigs for property tests, an independent FK for checking the solver."""

from __future__ import annotations

import importlib
import math
import os
import subprocess
import sys
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

from hypothesis import settings
from hypothesis import strategies as st

from penpuppet.rig import Joint, Pose, Rig

# The app's tests draw offscreen, on a desktop too (pytest-qt makes the application).
os.environ.setdefault("QT_QPA_PLATFORM", "offscreen")

# The default profile is derandomised so that CI is repeatable; PENPUPPET_HYPOTHESIS=deep runs
# the property tests far longer with fresh randomness, for hunting.
settings.register_profile("default", max_examples=200, deadline=None, derandomize=True)
settings.register_profile("deep", max_examples=5000, deadline=None)
settings.load_profile(os.environ.get("PENPUPPET_HYPOTHESIS", "default"))


class ManualClock:
    """A clock the test moves: ``now`` is what it reads; ``sleep`` moves it on."""

    def __init__(self, now: float = 0.0) -> None:
        self.now = now

    def __call__(self) -> float:
        return self.now

    def sleep(self, s: float) -> None:
        self.now += s


def reference_positions(rig: Rig, pose: Pose) -> dict[str, tuple[float, float]]:
    """FK written out plainly from the definition (formula 1), to check the compiled one."""
    direction: dict[int, float] = {}
    pos: dict[int, tuple[float, float]] = {}
    angles = pose.angles.tolist()
    for j in rig.order:
        p = rig.parent[j]
        if p < 0:
            direction[j] = angles[j]
            pos[j] = (pose.x, pose.y)
        else:
            direction[j] = direction[p] + angles[j]
            px, py = pos[p]
            pos[j] = (
                px + rig.lengths[j] * math.cos(direction[j]),
                py + rig.lengths[j] * math.sin(direction[j]),
            )
    return {rig.joints[j].name: pos[j] for j in range(len(rig.joints))}


@st.composite
def random_rigs(draw: st.DrawFn, max_joints: int = 12, limits: bool = False) -> Rig:
    """A random tree drawn in the plane, with a random root and (optionally) random limits."""
    n = draw(st.integers(2, max_joints))
    xy = [(0.0, 0.0)]
    parents = [-1]
    for i in range(1, n):
        p = draw(st.integers(0, i - 1))
        length = draw(st.floats(0.5, 3.0))
        a = draw(st.floats(-math.pi, math.pi))
        xy.append((xy[p][0] + length * math.cos(a), xy[p][1] + length * math.sin(a)))
        parents.append(p)
    links = tuple((f"j{parents[i]}", f"j{i}") for i in range(1, n))
    root = f"j{draw(st.integers(0, n - 1))}"
    rig = Rig(
        "random",
        tuple(Joint(f"j{i}", x, y) for i, (x, y) in enumerate(xy)),
        links,
        root,
    )
    if not limits:
        return rig
    chosen = {}
    for j in range(n):
        if rig.parent[j] >= 0 and draw(st.booleans()):
            rest = math.degrees(rig.rest_angles[j])
            below, above = draw(st.floats(0.0, 120.0)), draw(st.floats(0.0, 120.0))
            chosen[f"j{j}"] = (rest - below, rest + above)
    return rig.with_limits(chosen)


ROOT = Path(__file__).resolve().parent.parent  # the repository
CLI = (sys.executable, "-m", "penpuppet")


@contextmanager
def sim_link(pulses: Path, engine: str = "simavr", *options: str) -> Iterator[str]:
    """``penpuppet sim link`` started as a user would (with ``options``, such as ``--show``);
    yields the firmware's pty path."""
    proc = subprocess.Popen(
        [*CLI, "sim", "link", "--engine", engine, "--pulses", str(pulses), *options],
        stdout=subprocess.PIPE,
        text=True,
    )
    try:
        line = proc.stdout.readline().strip()
        assert line.startswith("pty: "), line
        yield line.split(" ", 1)[1]
    finally:
        proc.terminate()
        proc.wait(timeout=10)


def run_cli(*args: str, cwd: str | None = None) -> subprocess.CompletedProcess[str]:
    """Run ``penpuppet`` as a user would, in a fresh interpreter."""
    return subprocess.run(
        [*CLI, *args],
        capture_output=True,
        text=True,
        cwd=cwd,
        check=False,
        timeout=300,
    )


def stubtest(modules: list[str], cwd: Path) -> subprocess.CompletedProcess[str]:
    """mypy's stubtest on compiled modules and the ``.pyi`` beside each (each name, parameter
    and class they disagree on; the bindings' docstrings carry their signatures), in one run
    (mypy's start costs most of it), its cache in ``cwd``. The stubs are found through
    MYPYPATH: an editable install's import hook is no path mypy follows, and stubtest passes a
    private module (``_ccd``) whose stub it cannot find."""
    for module in modules:
        compiled = Path(str(importlib.import_module(module).__file__))
        assert compiled.with_name(module.rsplit(".", 1)[1] + ".pyi").exists(), module
    return subprocess.run(
        # the project's mypy settings: its third-party modules that have no types
        [
            sys.executable,
            "-m",
            "mypy.stubtest",
            *modules,
            "--mypy-config-file",
            str(ROOT / "host" / "pyproject.toml"),
        ],
        cwd=cwd,
        env={**os.environ, "MYPYPATH": str(ROOT / "host")},
        capture_output=True,
        text=True,
        timeout=300,
        check=False,
    )


def wait_for(check, timeout: float = 2.0) -> bool:
    """Polls ``check`` until it holds or ``timeout`` passes (a bound on a failure, not a
    timed assertion); returns whether it held."""
    import time

    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if check():
            return True
        time.sleep(0.002)
    return bool(check())


def free_port() -> int:
    """A TCP port on loopback that nothing listens on now (for a ``tcp:`` MIDI port)."""
    import socket

    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])
