"""``calibrate`` and ``capture`` end to end without hardware: ``penpuppet sim feetech --hand``
moves the emulated servos as a puppeteer would, and the real commands, run as a user runs them,
read them through the pty. Nothing here is timed: the hand script waits for the commands' reads
(``{"wait": "read"}``), and the test presses Enter when the hand says it is ready."""

from __future__ import annotations

import math
import queue
import signal
import subprocess
import threading
import time
from collections.abc import Iterator, Sequence
from contextlib import contextmanager
from pathlib import Path

import numpy as np
import pytest

from conftest import CLI, ROOT
from penpuppet.puppet import default_puppet
from penpuppet.puppet.feetech.bus import FeetechBus
from penpuppet.puppet.files import load_puppet
from penpuppet.rig import load_rig
from penpuppet.show.files import load_show

EXAMPLES = ROOT / "host/docs/hand"  # the README's example: a rig, a show and hand scripts
STEPS_PER_DEGREE = 4096 / 360  # STS3215
WAIT = 120.0  # seconds before a step that never comes fails the test (a bound, not a timing)


class Hand:
    """``penpuppet sim feetech --hand SCRIPT`` running; ``said`` waits for one of its lines."""

    def __init__(self, proc: subprocess.Popen[str]) -> None:
        self.proc = proc
        assert proc.stdout is not None
        first = proc.stdout.readline().strip()
        assert first.startswith("pty: "), first
        self.path = first.split(" ", 1)[1]
        self.lines: queue.Queue[str] = queue.Queue()
        threading.Thread(target=self._read, daemon=True).start()

    def _read(self) -> None:
        assert self.proc.stdout is not None
        for line in self.proc.stdout:
            self.lines.put(line.rstrip("\n"))

    def said(self, text: str, watching: subprocess.Popen[str]) -> bool:
        """Waits for the hand to say ``text``; False if the command ``watching`` ends first
        (its own output then says why)."""
        deadline = time.monotonic() + WAIT
        while time.monotonic() < deadline and watching.poll() is None:
            try:
                if self.lines.get(timeout=0.05) == f"hand: {text}":
                    return True
            except queue.Empty:
                pass
        assert watching.poll() is not None, f"the hand never said {text!r}"
        return False


@contextmanager
def hand(script: Path, ids: str = "1-3") -> Iterator[Hand]:
    proc = subprocess.Popen(
        [*CLI, "sim", "feetech", "--ids", ids, "--hand", str(script)],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    try:
        yield Hand(proc)
    finally:
        proc.terminate()
        proc.wait(timeout=30)
        assert proc.stderr is not None
        err = proc.stderr.read()  # (its standard output is the reader thread's)
    assert proc.returncode == 0 and "Traceback" not in err, err
    assert "holds against the hand" not in err  # the commands turned the torque off first


# what host/docs/hand/calibrate.jsonl does: servo -> the unit it uses, then the centre it holds
# the servo at, one end it moves it to and the other
CALIBRATION = {1: ("to", 2000, 1200, 2900), 2: ("to", 2100, 1500, 2600), 3: ("deg", -10, -90, 75)}


def steps_of(unit: str, value: float) -> float:
    return value if unit == "to" else 2048 + value * STEPS_PER_DEGREE


def test_calibrate_on_the_emulated_bus_moved_by_a_scripted_hand(tmp_path: Path) -> None:
    out = tmp_path / "arm.puppet.json"
    with hand(EXAMPLES / "calibrate.jsonl") as h:
        output = f"feetech:{h.path}"
        calibrate = subprocess.Popen(
            [*CLI, "calibrate", str(EXAMPLES / "arm.json"), "--output", output, "-o", str(out)],
            stdin=subprocess.PIPE,
            stdout=subprocess.PIPE,
            stderr=subprocess.PIPE,
            text=True,
        )
        assert calibrate.stdin is not None
        try:
            readies = [
                f"servo {i} {when}"
                for i in CALIBRATION
                for when in ("at its centre", "went through its range")
            ]
            for ready in readies:  # Enter when the hand is where the prompt asks
                if not h.said(ready, calibrate):
                    break
                calibrate.stdin.write("\n")
                calibrate.stdin.flush()
            printed, prompts = calibrate.communicate(timeout=WAIT)
        finally:
            calibrate.kill()
            calibrate.wait()
        assert calibrate.returncode == 0, prompts
        assert prompts.count("press Enter") == 6
        assert f"wrote {out} (and the limits into the servos)" in printed
        # the limits are in the servos themselves, locked in
        bus = FeetechBus(h.path)
        bus.open()
        try:
            limits = {
                i: (bus.read(i, "min_angle_limit"), bus.read(i, "max_angle_limit"))
                for i in CALIBRATION
            }
            locks = [bus.read(i, "lock") for i in CALIBRATION]
        finally:
            bus.close()
    puppet, _ = load_puppet(out)
    for ch in puppet.channels:
        unit, centre, low, high = CALIBRATION[ch.address]
        # what the servo reads is its position to the step: the scripted one, rounded
        assert abs(ch.neutral - steps_of(unit, centre)) <= 0.5 and ch.rest == ch.neutral
        assert abs(ch.minimum - steps_of(unit, low)) <= 0.5
        assert abs(ch.maximum - steps_of(unit, high)) <= 0.5
        assert limits[ch.address] == (ch.minimum, ch.maximum)
    assert [c.neutral for c in puppet.channels[:2]] == [2000, 2100]  # steps are exact
    assert not (EXAMPLES / "arm-feetech.puppet.json").exists()  # -o chose where it went
    assert locks == [1, 1, 1]


# what host/docs/hand/capture.jsonl does: the hand raised (P0 to P1), held, then the elbow
# lowered while the hand comes back (P1 to P2), as (base, elbow, hand) positions
P0, P1, P2 = (2048, 2048, 2048), (2048, 2048, 2548), (2048, 1648, 2048)


def places_on(path: Sequence[Sequence[float]], points: np.ndarray, tol: float) -> list[float]:
    """Each point's place along the polyline ``path`` (segment index + fraction), the places
    never going back; fails at the first point off the path, or behind the one before."""
    vertices = np.array(path, dtype=float)
    places: list[float] = []
    for n, p in enumerate(points):
        found = None
        for k in range(len(vertices) - 1):
            a, d = vertices[k], vertices[k + 1] - vertices[k]
            u = float(np.clip(np.dot(p - a, d) / np.dot(d, d), 0.0, 1.0))
            if np.linalg.norm(a + u * d - p) <= tol and (not places or k + u >= places[-1] - 1e-3):
                found = k + u
                break
        assert found is not None, f"sample {n} at {p.tolist()} is off the path, or goes back"
        places.append(found)
    return places


def test_capture_on_the_emulated_bus_follows_the_scripted_hand(tmp_path: Path) -> None:
    show_file = EXAMPLES / "arm-show.json"
    taken = tmp_path / "taken.json"
    with hand(EXAMPLES / "capture.jsonl") as h:
        output = f"feetech:{h.path}"
        capture = subprocess.Popen(
            [*CLI, "capture", str(show_file), "--output", output, "--record", str(taken)],
            stdout=subprocess.PIPE,
            stderr=subprocess.PIPE,
            text=True,
        )
        try:
            if h.said("put down", capture):
                capture.send_signal(signal.SIGINT)  # Ctrl-C ends the take, as the prompt says
            printed, err = capture.communicate(timeout=WAIT)
        finally:
            capture.kill()
            capture.wait()
        assert capture.returncode == 0, err
        assert "torque off: move the puppet by hand" in err
        assert "into layer 'captured'" in printed
    take = load_show(taken).layer("captured").takes[0]
    assert take.channels == ("base", "elbow", "hand")
    arm = load_rig(EXAMPLES / "arm.json")
    puppet = default_puppet(arm, "feetech")
    degrees = np.degrees(np.asarray(take.samples.values, dtype=float))
    steps = np.array(
        [[c.to_units(d) for c, d in zip(puppet.channels, row, strict=True)] for row in degrees]
    )
    # every sample is where the scripted hand was, in the script's order: on the path from
    # P0 through P1 to P2 (to the step each position is read to), never going back along it
    places = places_on([P0, P1, P2], steps, tol=0.75)
    assert places[0] == 0.0 and places[-1] == 2.0
    assert any(abs(p - 1.0) < 1e-3 for p in places)  # it was seen held up
    assert any(0 < p < 1 for p in places) and any(1 < p < 2 for p in places)  # and moving
    # and the take plays back as the arm's animation, ending where the hand left it
    end = load_show(taken).composer.pose_at(take.end)
    assert math.degrees(end.angles[arm.index["elbow"]]) == pytest.approx(degrees[-1][1], abs=1e-3)
