"""Cues: blending from the pose output, never past the speed limits, interrupt and queue order,
layer cues on their masks, the return to idle, seeking, live channels."""

from __future__ import annotations

import math

import numpy as np
from hypothesis import given
from hypothesis import strategies as st

from penpuppet.perform.cues import Blend, Cue, CueDeck, CueState
from penpuppet.perform.layers import Layer
from penpuppet.perform.takes import ChannelSamples, ChannelTake
from penpuppet.rig import load_rig

RIG = load_rig("child")
N = RIG.rest.values.size
ELBOW = 2 + RIG.index["elbow_l"]
KNEE = 2 + RIG.index["knee_r"]
DT = 0.02


def channel_layer(name: str, joint: str, start: float, values: list[float], step: float = 0.1):
    t = np.arange(len(values)) * step
    take = ChannelTake((joint,), start, ChannelSamples.of(t, np.array(values)[:, None]))
    return Layer(name, (take,), frozenset({joint}))


# idle holds the elbow at 0.2; "raise" takes it to 1.5 and back over 1 s; "kick" moves the knee
IDLE = channel_layer("idle", "elbow_l", 0.0, [0.2, 0.2])
RAISE = channel_layer(
    "raise", "elbow_l", 0.0, [0.2, 1.0, 1.5, 1.5, 1.0, 0.5, 0.2, 0.2, 0.2, 0.2, 0.2]
)
KICK = channel_layer("kick", "knee_r", 0.0, [0.0, -1.0, -1.0, 0.0])
LAYERS = (IDLE, RAISE, KICK)
CUES = (
    Cue("idle", ("idle",), idle=True, blend_in=Blend(0.3), blend_out=Blend(0.3)),
    Cue("raise", ("raise",), blend_in=Blend(0.2, "linear"), blend_out=Blend(0.4)),
    Cue("again", ("raise",), policy="queue", blend_in=Blend(0.1)),
    Cue("kick", ("kick",), policy="layer", blend_in=Blend(0.1), blend_out=Blend(0.1)),
    Cue("loop", ("raise",), loop=True),
)


def deck(speed: float | None = None) -> CueDeck:
    return CueDeck(RIG, (), LAYERS, CUES, None if speed is None else np.full(N, speed))


def run(
    d: CueDeck, events: dict[int, tuple[str, ...]], frames: int
) -> list[tuple[CueState, np.ndarray]]:
    """Advance ``frames`` frames of DT, firing events[k] (go NAME, or stop) before frame k."""
    state = d.start(0.0)
    out = []
    for k in range(frames):
        t = k * DT
        for what in events.get(k, ()):
            state = d.stop(state, t) if what == "stop" else d.go(state, what, t)
        state, pose = d.advance(state, t)
        out.append((state, pose))
    return out


def steps(poses: list[np.ndarray]) -> np.ndarray:
    return np.abs(np.diff(np.array(poses), axis=0))


def test_a_cue_enters_from_the_pose_output_and_leaves_back_to_idle() -> None:
    frames = run(deck(), {10: ("raise",)}, 150)
    elbow = [p[ELBOW] for _, p in frames]
    assert (
        elbow[10] == elbow[9] and abs(elbow[9] - 0.2) < 1e-6
    )  # the blend starts where the puppet was
    assert abs(elbow[20] - 1.5) < 1e-6  # blended in after 0.2 s: the clip itself (at 0.2 s)
    assert abs(max(elbow) - 1.5) < 1e-6
    assert frames[40][0].base is not None and frames[40][0].base.cue == "raise"
    # the clip ends at 1.0 s after it started (frame 60): back to idle, blended over 0.3 s
    assert frames[61][0].base is not None and frames[61][0].base.cue == "idle"
    assert all(abs(e - 0.2) < 1e-6 for e in elbow[80:])
    assert float(steps(elbow).max()) < 0.25  # no jump: the clip its fastest 0.16 a frame


def test_interrupt_cuts_in_and_queue_waits_for_the_end_in_order() -> None:
    d = deck()
    frames = run(d, {5: ("raise",), 15: ("again", "kick"), 20: ("raise",)}, 200)
    names = [s.base.cue if s.base else None for s, _ in frames]
    # raise from frame 5; at 20 raise again (interrupt: cut in, restart), the queued one after
    assert names[5] == "raise" and frames[19][0].queue == ("again",)
    end = next(k for k in range(21, 200) if names[k] != "raise")
    assert end == 70 and names[end] == "again"  # 1 s after the restart at 20
    back = next(k for k in range(end, 200) if names[k] != "again")
    assert back == 120 and names[back] == "idle"


def test_queue_over_the_idle_cue_starts_at_once_and_a_loop_yields_at_its_cycle_end() -> None:
    frames = run(deck(), {3: ("again",)}, 10)
    assert frames[3][0].base is not None and frames[3][0].base.cue == "again"
    frames = run(deck(), {0: ("loop",), 30: ("again",)}, 200)
    names = [s.base.cue if s.base else None for s, _ in frames]
    assert names[49] == "loop" and names[50] == "again"  # the loop's cycle ends at 1.0 s


def test_a_layer_cue_plays_on_its_mask_over_what_plays_and_leaves_it() -> None:
    frames = run(deck(), {5: ("raise",), 10: ("kick",)}, 120)
    knee = [p[KNEE] for _, p in frames]
    elbow = [p[ELBOW] for _, p in frames]
    raise_only = [p[ELBOW] for _, p in run(deck(), {5: ("raise",)}, 120)]
    assert elbow == raise_only  # the kick leaves the elbow to the cue playing
    assert abs(min(knee) + 1.0) < 1e-6 and knee[9] == RIG.rest.values[KNEE]
    assert frames[30][0].layers == () and abs(knee[60] - RIG.rest.values[KNEE]) < 1e-6


def test_stop_goes_back_to_idle_and_empties_the_queue() -> None:
    frames = run(deck(), {5: ("raise",), 6: ("again", "kick"), 15: ("stop",)}, 80)
    state = frames[15][0]
    assert state.base is not None and state.base.cue == "idle" and state.queue == ()
    assert state.layers == () and abs(frames[79][1][ELBOW] - 0.2) < 1e-6


def test_seek_blends_to_the_new_place_and_live_channels_hold_and_release() -> None:
    d = deck()
    state = d.go(d.start(0.0), "raise", 0.0)
    state, _ = d.advance(state, 0.0)
    state, before = d.advance(state, 0.5)
    state = d.seek(state, 0.2, 0.5)
    state, pose = d.advance(state, 0.5)
    assert pose[ELBOW] == before[ELBOW]  # the fade starts from the pose output
    state, pose = d.advance(state, 0.8)
    assert abs(pose[ELBOW] - 0.5) < 1e-6  # the clip at 0.5 s: 0.3 s after the seek to 0.2 s
    state, pose = d.advance(state, 1.5)
    assert state.base is not None and state.base.cue == "idle"  # ended 0.8 s after the seek
    state = d.set_live(state, "knee_r", -0.7)
    state, pose = d.advance(state, 1.6)
    assert pose[KNEE] == -0.7 and d.describe(state, 1.6)["live"] == ["knee_r"]
    state = d.release(state, 1.6)
    state, pose = d.advance(state, 2.5)
    assert abs(pose[KNEE] - RIG.rest.values[KNEE]) < 1e-6


NAMES = [c.name for c in CUES] + ["stop"]


@given(
    st.lists(st.tuples(st.integers(0, 150), st.sampled_from(NAMES)), min_size=1, max_size=12),
    st.lists(st.floats(-3.0, 3.0), min_size=N, max_size=N),
    st.floats(0.2, 20.0),
)
def test_no_step_ever_passes_the_speed_limit_whatever_the_pose_and_the_cues(
    fired: list[tuple[int, str]], live: list[float], speed: float
) -> None:
    d = deck(speed)
    events: dict[int, tuple[str, ...]] = {}
    for k, name in fired:
        events[k] = (*events.get(k, ()), name)
    state = d.start(0.0)
    state, first = d.advance(state, 0.0)
    for i, v in enumerate(live):  # somewhere else entirely: a channel set live, then released
        state = d.set_live(state, ("root_x", "root_y", *RIG.joint_names)[i], v)
    poses = [first]
    for k in range(1, 200):
        t = k * DT
        if k == 40:
            state = d.release(state, t)
        for what in events.get(k, ()):
            state = d.stop(state, t) if what == "stop" else d.go(state, what, t)
        state, pose = d.advance(state, t)
        poses.append(pose)
    assert float(steps(poses).max()) <= speed * DT


@given(st.floats(0.0, 2.0), st.floats(-2.0, 2.0), st.sampled_from(("linear", "ease-in-out")))
def test_a_blend_alone_is_stretched_to_keep_within_the_limit(
    seconds: float, offset: float, easing: str
) -> None:
    """The blend's own speed fits the limit, so the clamp does not have to bend it."""
    speed = 1.0
    cues = (
        Cue("idle", ("idle",), idle=True),
        Cue("raise", ("raise",), blend_in=Blend(seconds, easing)),
    )
    d = CueDeck(RIG, (), LAYERS, cues, np.full(N, speed))
    state = d.set_live(d.start(0.0), "elbow_l", 0.2 + offset)
    state, _ = d.advance(state, 0.0)
    state = d.go(d.release(state, 0.0), "raise", 0.0)  # the fade of the go covers the release
    fade = state.fades[-1]
    need = abs(d.target(state, 0.0)[ELBOW] - (0.2 + offset)) / speed
    assert fade.blend.seconds >= max(seconds, need * (1.5 if easing == "ease-in-out" else 1.0))
    assert math.isfinite(fade.blend.seconds)
