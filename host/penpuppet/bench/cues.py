"""Cue figures: the largest step at a cue change against the puppet's speed limit, over random
poses and cues (``cue_blend_step_max``, at most 1), and an OSC cue's way from the packet to the
first output frame it changed, through the real server, ``serve``'s loop and a sim output
(``osc_cue_to_output_ms``, the worst of the trials; at most 10)."""

from __future__ import annotations

import socket
import statistics
import threading
import time
from dataclasses import replace

import numpy as np

from penpuppet.bench.timing import Figures
from penpuppet.control.osc import OscServer
from penpuppet.control.serve import serve
from penpuppet.perform.cues import POLICIES, Blend, Cue
from penpuppet.puppet import default_puppet
from penpuppet.puppet.model import speed_limits
from penpuppet.puppet.sim.output import SimOutput
from penpuppet.rig.pose import Pose
from penpuppet.show.files import load_show
from penpuppet.show.model import Show

WINDOW = 2.0  # s after a cue change whose steps count


def bench_cues(quick: bool = False) -> Figures:
    return {
        "cue_blend_step_max": _step_max(20 if quick else 200),
        **_osc_latency(5 if quick else 30),
    }


def _random_cues(show: Show, rng: np.random.Generator, n: int) -> tuple[Cue, ...]:
    """``n`` cues over random ranges of the show, random policies, blends and masks, and its
    idle cue."""
    joints = show.rig.joint_names
    cues = [c for c in show.cues if c.idle]
    for i in range(n):
        a = float(rng.uniform(0.0, show.duration - 0.2))
        b = float(rng.uniform(a + 0.1, show.duration))
        policy = str(rng.choice(POLICIES))
        mask = frozenset(rng.choice(joints, int(rng.integers(1, len(joints))), replace=False))
        easing = str(rng.choice(("linear", "ease-in-out")))
        cues.append(
            Cue(
                f"c{i}",
                span=(a, b),
                policy=policy,
                loop=bool(rng.random() < 0.3),
                mask=mask if policy == "layer" else None,
                blend_in=Blend(float(rng.uniform(0.0, 0.6)), easing),
                blend_out=Blend(float(rng.uniform(0.0, 0.6)), easing),
            )
        )
    return tuple(cues)


def _step_max(trials: int) -> float:
    """Random starting poses (the puppet anywhere: every channel set live, then released) and
    random cues fired at random frames, through the engine with the Feetech puppet's limits: the
    largest step in the 2 s after a change, in device units, over its ``max_speed`` a frame."""
    show = load_show("shadow-play")
    puppet = default_puppet(show.rig, "feetech")
    speed = speed_limits(show.rig, [puppet])
    units_speed = np.array([c.max_speed for c in puppet.channels])
    index = puppet.drive_index(show.rig)
    dt = 1.0 / puppet.rate_hz
    names = ("root_x", "root_y", *show.rig.joint_names)
    rng = np.random.default_rng(18)
    worst = 0.0
    for _ in range(trials):
        deck = replace(show, cues=_random_cues(show, rng, 6)).cue_deck(speed)
        state = deck.start(0.0)
        for i, name in enumerate(names):  # radians for a joint, rig units for the root
            scale = 1.0 if i >= 2 else 40.0
            state = deck.set_live(state, name, scale * float(rng.uniform(-2.5, 2.5)))
        state, pose = deck.advance(state, 0.0)
        last = puppet.units_for(show.rig, Pose(pose), index)
        changes = sorted(int(k) for k in rng.integers(1, 300, 8))
        since = 0.0
        for k in range(1, 400):
            t = k * dt
            if k == 1:
                state, since = deck.release(state, t), t
            for _ in range(changes.count(k)):
                which = str(rng.choice([*deck.cues, "stop"]))
                state = deck.stop(state, t) if which == "stop" else deck.go(state, which, t)
                since = t
            state, pose = deck.advance(state, t)
            units = puppet.units_for(show.rig, Pose(pose), index)
            if t - since <= WINDOW:
                worst = max(worst, float(np.max(np.abs(units - last) / (units_speed * dt))))
            last = units
    return round(worst, 6)


class _Watched(SimOutput):
    """The sim output, noting when a pose that differs from the one before arrives, and how
    many alike arrived in a row."""

    def __init__(self, show: Show) -> None:
        super().__init__(show.rig)
        self.changed_at: float | None = None
        self.alike = 0
        self.event = threading.Event()

    def send(self, pose: Pose, now: float | None = None) -> None:
        before = self.last
        super().send(pose, now)
        if before is not None and not np.array_equal(before.values, pose.values):
            self.changed_at, self.alike = time.perf_counter(), 0
            self.event.set()
        else:
            self.alike += 1


def _message(address: str, arg: str) -> bytes:
    from pythonosc.osc_message_builder import OscMessageBuilder  # with the server's extra

    b = OscMessageBuilder(address)
    b.add_arg(arg)
    return b.build().dgram


def _osc_latency(trials: int) -> Figures:
    """Standing still on the idle cue, then ``/penpuppet/go reach`` from a client socket: the
    time from its send to the first output frame that differs; back to idle between trials."""
    show = load_show("shadow-play")
    reach = Cue("reach", ("act",), span=(2.0, 2.4), blend_in=Blend(0.1, "linear"))
    show = replace(show, cues=(*show.cues, reach))
    output = _Watched(show)
    server = OscServer(("127.0.0.1", 0))
    halt = threading.Event()
    thread = threading.Thread(
        target=serve, args=(show, [output], server), kwargs={"halt": halt}, daemon=True
    )
    thread.start()
    client = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    go, idle = _message("/penpuppet/go", "reach"), _message("/penpuppet/go", "stand")
    times = []
    try:
        for _ in range(trials):
            deadline = time.monotonic() + 10.0
            while output.alike < 10 and time.monotonic() < deadline:  # standing still
                time.sleep(0.01)
            output.event.clear()
            sent = time.perf_counter()
            client.sendto(go, server.address)
            if not output.event.wait(5.0) or output.changed_at is None:
                raise RuntimeError("a cue sent over OSC never reached the output")
            times.append((output.changed_at - sent) * 1000.0)
            client.sendto(idle, server.address)
            time.sleep(0.2)
    finally:
        halt.set()
        thread.join(5.0)
        client.close()
    return {
        "osc_cue_to_output_ms": round(max(times), 3),
        "osc_cue_to_output_median_ms": round(statistics.median(times), 3),
    }
