"""The bundled example shows, built with the engine itself.

``walk`` is the paper's section 2.3 example: two keys, one limb take, one root-translation layer.
``long-jump`` is the paper's evaluation task, a child's standing long jump: four keys (rbf), a
pen take through them, and the body's flight as a second layer. Each other bundled character has
a show of its own: ``trot`` (the dog), ``slither`` (the snake), ``shadow-play`` (the shadow
puppet, within its joint limits), ``hello`` (the talking skull: its mouth made from its voice,
``library/hello.wav``, by lip sync, its eyes and neck performed through a key set). The files
in ``library/`` are written by ``write_library()``; a test checks they are what this module
builds.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import replace
from pathlib import Path

from penpuppet.perform.cues import Blend, Cue
from penpuppet.perform.keys import KeySet
from penpuppet.perform.layers import Layer
from penpuppet.perform.takes import DirectTake, PenTake, Samples
from penpuppet.puppet import default_puppet
from penpuppet.puppet.model import Puppet
from penpuppet.rig import Pose, joint_positions, load_rig, solve_ik
from penpuppet.rig.model import Rig
from penpuppet.show.files import save_ensemble, save_show
from penpuppet.show.model import AudioTrack, Character, Ensemble, Placement, Show
from penpuppet.sound.jaw import jaw_settings, jaw_take
from penpuppet.sound.lipsync import lip_sync, mouth_take
from penpuppet.sound.voice import RATE as VOICE_RATE
from penpuppet.sound.voice import read_voice

RATE = 100.0  # samples per second of the synthetic performances
WAVING = ("elbow_f", "hand_f")  # the shadow puppet's front arm
LIMBS = ("elbow_l", "hand_l", "elbow_r", "hand_r", "knee_l", "foot_l", "knee_r", "foot_r")


def _pose(rig: Rig, offsets: dict[str, tuple[float, float]]) -> Pose:
    rest = joint_positions(rig, rig.rest)
    targets = {n: (rest[n][0] + dx, rest[n][1] + dy) for n, (dx, dy) in offsets.items()}
    return solve_ik(rig, rig.rest, targets).pose


def _ease(u: float) -> float:
    return 0.5 - 0.5 * math.cos(math.pi * u)


def path_samples(waypoints: Sequence[tuple[float, float, float, float]]) -> Samples:
    """Samples at RATE through ``(t, x, y, pressure)`` waypoints, eased in and out of each."""
    rows = []
    end = waypoints[-1][0]
    for k in range(int(end * RATE) + 1):
        t = k / RATE
        i = max(j for j in range(len(waypoints)) if waypoints[j][0] <= t + 1e-12)
        if i == len(waypoints) - 1:
            _, x, y, p = waypoints[i]
        else:
            (t0, x0, y0, p0), (t1, x1, y1, p1) = waypoints[i], waypoints[i + 1]
            u = _ease((t - t0) / (t1 - t0))
            x, y, p = x0 + u * (x1 - x0), y0 + u * (y1 - y0), p0 + u * (p1 - p0)
        rows.append((t, x, y, p, 1))
    return Samples.from_rows(rows)


def build_walk() -> Show:
    rig = load_rig("child")
    stride = KeySet("stride", 4, 3, interpolator="linear-xy")
    left = _pose(
        rig, {"foot_l": (22, 7), "foot_r": (-20, 2), "hand_l": (-16, 8), "hand_r": (18, 10)}
    )
    right = _pose(
        rig, {"foot_l": (-20, 2), "foot_r": (22, 7), "hand_l": (18, 10), "hand_r": (-16, 8)}
    )
    stride = stride.bind((0, 1), left).bind((3, 1), right)
    (x0, y), (x1, _) = stride.centre((0, 1)), stride.centre((3, 1))
    seconds, cycle = 4.0, 1.25  # one left-right swing of the pen per step pair
    rows = []
    for k in range(int(seconds * RATE) + 1):
        t = k / RATE
        u = 0.5 - 0.5 * math.cos(2 * math.pi * t / cycle)
        rows.append((t, x0 + u * (x1 - x0), y, 0.8, 1))
    limbs = Layer("limbs", (PenTake("stride", 0.0, Samples.from_rows(rows)),), frozenset(LIMBS))
    # the second pass: drag the blue root along, bobbing with each step
    speed = 70.0  # rig units per second: about a stride per step
    travel = [
        (k / RATE, speed * k / RATE, -2.5 * abs(math.sin(2 * math.pi * (k / RATE) / cycle)), 1.0, 1)
        for k in range(int(seconds * RATE) + 1)
    ]
    root = Layer(
        "travel",
        (DirectTake("neck", 0.0, Samples.from_rows(travel)),),
        frozenset({"root_x", "root_y"}),
    )
    return Show("walk", rig, (stride,), (limbs, root), default_puppets(rig))


def build_long_jump() -> Show:
    rig = load_rig("child")
    keys = KeySet("jump", 4, 2, interpolator="rbf")
    stand = rig.rest
    crouch = _pose(
        rig, {"foot_l": (6, 26), "foot_r": (6, 26), "hand_l": (-22, 16), "hand_r": (-22, 16)}
    )
    launch = _pose(
        rig, {"foot_l": (-10, 4), "foot_r": (-12, 2), "hand_l": (28, 84), "hand_r": (30, 84)}
    )
    tuck = _pose(
        rig, {"foot_l": (26, 44), "foot_r": (26, 44), "hand_l": (38, 30), "hand_r": (38, 30)}
    )
    for block, pose in (((0, 0), stand), ((1, 0), crouch), ((2, 0), launch), ((3, 0), tuck)):
        keys = keys.bind(block, pose)
    c = {
        name: keys.centre(b)
        for name, b in (("stand", (0, 0)), ("crouch", (1, 0)), ("launch", (2, 0)), ("tuck", (3, 0)))
    }
    timing = [
        ("stand", 0.0),
        ("stand", 0.3),
        ("crouch", 1.0),
        ("crouch", 1.15),
        ("launch", 1.35),
        ("tuck", 1.75),
        ("crouch", 2.15),
        ("crouch", 2.35),
        ("stand", 2.9),
        ("stand", 3.2),
    ]
    pressure = {"stand": 0.3, "crouch": 0.7, "launch": 1.0, "tuck": 0.9}
    pen = path_samples([(t, *c[name], pressure[name]) for name, t in timing])
    body = Layer("body", (PenTake("jump", 0.0, pen),), frozenset(LIMBS))
    # the flight: the neck sinks with the crouch, flies a parabola, sinks on landing, rises
    rows = []
    for k in range(int(3.2 * RATE) + 1):
        t = k / RATE
        if t < 1.15:
            x, y = 0.0, -26.0 * _ease(min(1.0, max(0.0, (t - 0.3) / 0.7)))
        elif t < 1.95:
            u = (t - 1.15) / 0.8
            x, y = 120.0 * u, -26.0 + 26.0 * u + 150.0 * u * (1 - u)
        elif t < 2.35:
            x, y = 120.0, -26.0 * _ease(min(1.0, (t - 1.95) / 0.2))
        else:
            x, y = 120.0, -26.0 + 26.0 * _ease(min(1.0, (t - 2.35) / 0.55))
        rows.append((t, x, y, 1.0, 1))
    flight = Layer(
        "flight",
        (DirectTake("neck", 0.0, Samples.from_rows(rows)),),
        frozenset({"root_x", "root_y"}),
    )
    return Show("long-jump", rig, (keys,), (body, flight), default_puppets(rig))


def _angles(rig: Rig, degrees: dict[str, float]) -> Pose:
    """The rest pose with some joints turned by ``degrees`` from rest."""
    angles = rig.rest.angles.copy()
    for name, d in degrees.items():
        angles[rig.index[name]] += math.radians(d)
    return Pose.from_parts(rig.rest.x, rig.rest.y, angles)


def _swing(seconds: float, cycle: float, a: tuple[float, float], b: tuple[float, float]) -> Samples:
    """A pen swinging between two panel points, ``cycle`` seconds a swing there and back."""
    rows = []
    for k in range(int(seconds * RATE) + 1):
        t = k / RATE
        u = 0.5 - 0.5 * math.cos(2 * math.pi * t / cycle)
        rows.append((t, a[0] + u * (b[0] - a[0]), a[1] + u * (b[1] - a[1]), 0.8, 1))
    return Samples.from_rows(rows)


def _travel(seconds: float, position: Callable[[float], tuple[float, float]]) -> Samples:
    """A direct take of the root along ``position(t) -> (x, y)``."""
    rows = [(k / RATE, *position(k / RATE), 1.0, 1) for k in range(int(seconds * RATE) + 1)]
    return Samples.from_rows(rows)


DOG_LEGS = ("elbow_fl", "paw_fl", "elbow_fr", "paw_fr", "knee_hl", "paw_hl", "knee_hr", "paw_hr")
DOG_TAIL = ("tail_1", "tail_2", "tail_tip")


def build_trot() -> Show:
    """The dog trots: diagonal pairs of legs swing together (front left with hind right), the
    tail wags against them, and a second layer carries the body along with a bob."""
    rig = load_rig("dog")
    a = _pose(
        rig,
        {"paw_fl": (12, 5), "paw_hr": (12, 5), "paw_fr": (-10, 0), "paw_hl": (-10, 0),
         "tail_tip": (6, 8), "nose": (0, 2)},
    )  # fmt: skip
    b = _pose(
        rig,
        {"paw_fr": (12, 5), "paw_hl": (12, 5), "paw_fl": (-10, 0), "paw_hr": (-10, 0),
         "tail_tip": (-6, -6), "nose": (0, -2)},
    )  # fmt: skip
    gait = KeySet("gait", 4, 3, interpolator="linear-xy").bind((0, 1), a).bind((3, 1), b)
    seconds, cycle = 4.0, 0.6
    legs = Layer(
        "legs",
        (PenTake("gait", 0.0, _swing(seconds, cycle, gait.centre((0, 1)), gait.centre((3, 1)))),),
        frozenset((*DOG_LEGS, *DOG_TAIL, "head", "nose")),
    )
    travel = Layer(
        "travel",
        (
            DirectTake(
                "withers",
                0.0,
                _travel(
                    seconds, lambda t: (85.0 * t, -1.5 * abs(math.sin(2 * math.pi * t / cycle)))
                ),
            ),
        ),
        frozenset({"root_x", "root_y"}),
    )
    return Show("trot", rig, (gait,), (legs, travel), default_puppets(rig))


def build_slither() -> Show:
    """The snake slithers: four keys hold a wave along the body a quarter turn apart, set
    round the panel, and the pen circling them makes the wave travel from head to tail while
    a second layer carries the head forward."""
    rig = load_rig("snake")
    segments = [j.name for j in rig.joints if j.name != rig.root]
    keys = KeySet("wave", 3, 3, interpolator="rbf")
    blocks = ((1, 0), (2, 1), (1, 2), (0, 1))  # north, east, south, west: a circle
    rest = rig.rest.angles
    chain = [rig.index[n] for n in segments]  # head to tail, each after its parent
    for q, block in enumerate(blocks):
        phase = q * math.pi / 2
        # each segment's heading along a sine (a quarter turn later per key); its joint's
        # angle is the turn from the segment before, so the body waves about a straight line
        heading = [math.radians(28.0) * math.sin(0.6 * k - phase) for k in range(len(chain))]
        angles = rest.copy()
        for k, j in enumerate(chain):
            angles[j] = rest[j] + heading[k] - (heading[k - 1] if k else 0.0)
        keys = keys.bind(block, Pose.from_parts(rig.rest.x, rig.rest.y, angles))
    seconds, period = 6.0, 1.5  # one wave a period
    centre, radius = (0.5, 0.5), 1.0 / 3.0
    rows = []
    for k in range(int(seconds * RATE) + 1):
        t = k / RATE
        a = -math.pi / 2 + 2 * math.pi * t / period  # from north, clockwise on the panel
        rows.append((t, centre[0] + radius * math.cos(a), centre[1] + radius * math.sin(a), 0.7, 1))
    body = Layer("body", (PenTake("wave", 0.0, Samples.from_rows(rows)),), frozenset(segments))
    travel = Layer(
        "travel",
        (DirectTake("head", 0.0, _travel(seconds, lambda t: (28.0 * t, 0.0))),),
        frozenset({"root_x", "root_y"}),
    )
    return Show("slither", rig, (keys,), (body, travel), default_puppets(rig))


def build_shadow_play() -> Show:
    """A shadow-puppet scene: the figure walks in, waves three times, bows and straightens,
    its joints within their limits (the rig's limits are the puppet's rods and pins)."""
    rig = load_rig("shadow")
    stand = rig.rest
    wave_up = _pose(rig, {"hand_f": (6, 62)})
    wave_down = _pose(rig, {"hand_f": (16, 40)})
    # the upper body leans forward (the root's turn) over legs and arms kept hanging, head low
    bow = _angles(
        rig, {"body": -35.0, "waist": 35.0, "head": -15.0, "elbow_f": 35.0, "elbow_b": 35.0}
    )
    keys = KeySet("scene", 4, 2, interpolator="rbf")
    for block, pose in (((0, 0), stand), ((1, 0), wave_up), ((2, 0), wave_down), ((3, 1), bow)):
        keys = keys.bind(block, pose)
    c = {n: keys.centre(b) for n, b in
         (("stand", (0, 0)), ("up", (1, 0)), ("down", (2, 0)), ("bow", (3, 1)))}  # fmt: skip
    timing = [("stand", 0.0), ("stand", 1.6), ("up", 2.0), ("down", 2.35), ("up", 2.7),
              ("down", 3.05), ("up", 3.4), ("stand", 3.9), ("stand", 4.2), ("bow", 4.8),
              ("bow", 5.4), ("stand", 6.0), ("stand", 6.4)]  # fmt: skip
    pen = path_samples([(t, *c[name], 0.8) for name, t in timing])
    act = Layer("act", (PenTake("scene", 0.0, pen),), None)
    steps = [(k / RATE, -70.0 + 70.0 * _ease(min(1.0, k / RATE / 1.6)),
              -2.0 * abs(math.sin(math.pi * k / RATE / 0.4)) if k / RATE < 1.6 else 0.0,
              1.0, 1) for k in range(int(6.4 * RATE) + 1)]  # fmt: skip
    walk_in = Layer(
        "walk-in",
        (DirectTake("body", 0.0, Samples.from_rows(steps)),),
        frozenset({"root_x", "root_y"}),
    )
    # its parts as cues for ``serve``: standing as the idle, the wave on the front arm over
    # whatever plays, the bow after the cue playing; fired by MIDI notes C4, D4 and E4 too
    cues = (
        Cue("stand", ("act",), span=(0.0, 1.6), idle=True, note=60),
        Cue("wave", ("act",), span=(1.6, 3.9), policy="layer", mask=frozenset(WAVING), note=62),
        Cue("bow", ("act",), span=(4.2, 6.4), policy="queue", blend_in=Blend(0.8), note=64),
    )
    show = Show("shadow-play", rig, (keys,), (act, walk_in), default_puppets(rig))
    return replace(show, cues=cues)


def default_puppets(rig: Rig) -> dict[str, Puppet]:
    """A puppet for each back-end: Feetech IDs from 1, PWM channels from 0, one per joint."""
    return {b: default_puppet(rig, b) for b in ("feetech", "pca9685")}


HELLO_TEXT = "Hello there. Welcome to my haunted house."
# made once: espeak-ng -v en-us -s 150 -w voice.wav HELLO_TEXT, resampled to 16 kHz mono and
# given 0.25 s of silence before and 0.15 s after
HELLO_VOICE = Path(__file__).with_name("library") / "hello.wav"
SKULL_SERVOS = ("neck_tilt", "neck_pan", "jaw", "eye_pan", "eye_tilt")  # the rest is its shape


def build_hello() -> Show:
    """The skull says its line: the mouth from the voice by lip sync (aligned to the line's
    text), the loudness jaw beside it on a muted layer to compare, and the eyes and neck
    performed with the pen through five looks (centre, left, right, up, down), the eyes a
    little ahead of the head, as a puppeteer leads a look with the eyes. Its audio track is
    the voice, so that ``play hello`` says the line in time with the jaw."""
    rig = load_rig("skull")
    voice = read_voice(HELLO_VOICE)
    settings = jaw_settings(rig)
    cues = lip_sync(voice, HELLO_TEXT)
    mouth = Layer(
        "mouth", (mouth_take(cues, voice.size / VOICE_RATE, rig, settings),), frozenset({"jaw"})
    )
    loudness = Layer("loudness", (jaw_take(voice, settings),), frozenset({"jaw"}), mute=True)
    looks = {
        "centre": ((1, 1), {}),
        "left": ((0, 1), {"neck_pan": 25.0, "eye_pan": 20.0}),
        "right": ((2, 1), {"neck_pan": -25.0, "eye_pan": -20.0}),
        "up": ((1, 0), {"neck_tilt": -10.0, "eye_tilt": 15.0}),
        "down": ((1, 2), {"neck_tilt": 12.0, "eye_tilt": -15.0}),
    }
    keys = KeySet("look", 3, 3, interpolator="rbf")
    for block, turns in looks.values():
        keys = keys.bind(block, _angles(rig, turns))
    timing = [("centre", 0.0), ("centre", 0.25), ("left", 0.6), ("left", 1.0), ("right", 1.4),
              ("right", 1.6), ("centre", 1.9), ("up", 2.4), ("up", 2.6), ("down", 3.1),
              ("down", 3.3), ("centre", 3.8)]  # fmt: skip
    at = {name: keys.centre(block) for name, (block, _) in looks.items()}
    lead = 0.15  # seconds the eyes move before the head
    eyes = path_samples(
        [(max(0.0, t - lead) if 0 < t < 3.8 else t, *at[n], 0.8) for n, t in timing]
    )
    neck = path_samples([(t, *at[n], 0.8) for n, t in timing])
    layers = (
        Layer("neck", (PenTake("look", 0.0, neck),), frozenset({"neck_tilt", "neck_pan"})),
        Layer("eyes", (PenTake("look", 0.0, eyes),), frozenset({"eye_pan", "eye_tilt"})),
        loudness,
        mouth,
    )
    line = (AudioTrack(HELLO_VOICE.name),)  # beside the show in the library: the line it says
    return Show("hello", rig, (keys,), layers, skull_puppets(rig), audio=line)


def skull_puppets(rig: Rig) -> dict[str, Puppet]:
    """The skull's five servos for each back-end (Feetech IDs from 1, PWM channels from 0),
    each channel's range its joint's limits."""
    out = {}
    for backend in ("feetech", "pca9685"):
        base = default_puppet(rig, backend)
        first = min(c.address for c in base.channels)
        channels = []
        for n, drive in enumerate(SKULL_SERVOS):
            c = next(c for c in base.channels if c.drive == drive)
            lo, hi = rig.limits[rig.index[drive]] or (-math.pi, math.pi)
            a, b = sorted((c.to_units(math.degrees(lo)), c.to_units(math.degrees(hi))))
            channels.append(
                replace(
                    c,
                    address=first + n,
                    minimum=max(c.minimum, math.ceil(a * 1000) / 1000),
                    maximum=min(c.maximum, math.floor(b * 1000) / 1000),
                )
            )
        out[backend] = replace(base, channels=tuple(channels))
    return out


def build_duet() -> Ensemble:
    """Two characters on one stage: the shadow puppet walks in, waves and bows while the skull
    beside it says its line, each on its own puppet (``penpuppet play duet --output
    shadow=SPEC --output skull=SPEC``), the shadow's cues cued by name in ``serve``."""
    shadow = replace(build_shadow_play(), name="shadow")
    hello = build_hello()
    skull = replace(hello, name="skull", audio=())
    beside = Placement((60.0, -80.0))  # to the shadow's right, the skull's base on its feet
    return Ensemble("duet", (Character(shadow), Character(skull, beside)), hello.audio)


BUILDERS = {
    "walk": build_walk,
    "long-jump": build_long_jump,
    "trot": build_trot,
    "slither": build_slither,
    "shadow-play": build_shadow_play,
    "hello": build_hello,
}


# the bundled shows of several characters
ENSEMBLES = {"duet": build_duet}


def write_library(folder: Path | None = None) -> None:
    folder = folder or Path(__file__).with_name("library")
    for name, build in BUILDERS.items():
        save_show(build(), folder / f"{name}.json")
    for name, stage in ENSEMBLES.items():
        save_ensemble(stage(), folder / f"{name}.json")


if __name__ == "__main__":
    write_library()
