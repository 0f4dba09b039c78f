"""Takes and layers: masks, modes, weights, overlay versus append, holding, determinism."""

from __future__ import annotations

import math

import numpy as np
import pytest

from penpuppet.perform.keys import KeySet
from penpuppet.perform.layers import Composer, Layer, LiveInput, active_take
from penpuppet.perform.takes import DirectTake, PenTake, Samples
from penpuppet.rig import Pose, joint_positions, load_rig
from penpuppet.show.files import load_show

RIG = load_rig("child")
ELBOW = 2 + RIG.index["elbow_l"]
KNEE = 2 + RIG.index["knee_r"]


def pose(**deg: float) -> Pose:
    v = RIG.rest.values.copy()
    for name, d in deg.items():
        v[2 + RIG.index[name]] = math.radians(d)
    return Pose(v)


KEYS = (
    KeySet("k", 2, 1)
    .bind((0, 0), pose(elbow_l=0, knee_r=0))
    .bind((1, 0), pose(elbow_l=90, knee_r=-60))
)
LEFT, RIGHT = KEYS.centre((0, 0)), KEYS.centre((1, 0))


def sweep(seconds: float, start_x: float, end_x: float, pressure: float = 1.0) -> Samples:
    """A pen stroke at 100 Hz from start_x to end_x on the middle line."""
    n = int(seconds * 100) + 1
    t = np.arange(n) / 100
    return Samples.of(
        t, np.linspace(start_x, end_x, n), np.full(n, 0.5), np.full(n, pressure), np.ones(n)
    )


def elbow(values: np.ndarray) -> float:
    return math.degrees(values[ELBOW])


def test_samples_interpolate_between_times_and_clamp() -> None:
    s = Samples.from_rows([(0.0, 0.0, 0.0, 0.0, 1), (1.0, 1.0, 0.5, 1.0, 3)])
    assert s.at(0.25) == pytest.approx((0.25, 0.125, 0.25, 1))
    assert s.at(-5) == (0.0, 0.0, 0.0, 1)
    assert s.at(9) == (1.0, 0.5, 1.0, 3)
    assert s.duration == 1.0


def test_a_faster_stroke_gives_faster_motion_and_a_wider_one_wider_motion() -> None:
    slow = Composer(RIG, [KEYS], [Layer("a", (PenTake("k", 0, sweep(2.0, LEFT[0], RIGHT[0])),))])
    fast = Composer(RIG, [KEYS], [Layer("a", (PenTake("k", 0, sweep(1.0, LEFT[0], RIGHT[0])),))])
    assert elbow(fast.values_at(0.5)) == pytest.approx(2 * elbow(slow.values_at(0.5)))
    narrow = Composer(RIG, [KEYS], [Layer("a", (PenTake("k", 0, sweep(1.0, LEFT[0], 0.5)),))])
    assert elbow(narrow.values_at(1.0)) == pytest.approx(45.0)
    assert elbow(slow.values_at(2.0)) == pytest.approx(90.0)


def test_a_mask_limits_what_a_layer_drives() -> None:
    take = PenTake("k", 0, sweep(1.0, RIGHT[0], RIGHT[0]))
    c = Composer(RIG, [KEYS], [Layer("arm", (take,), frozenset({"elbow_l"}))])
    v = c.values_at(0.5)
    assert elbow(v) == pytest.approx(90.0)
    assert v[KNEE] == RIG.rest.values[KNEE]  # the knee is keyed too, but masked out


def test_override_weight_and_additive_mode() -> None:
    take = PenTake("k", 0, sweep(1.0, RIGHT[0], RIGHT[0]))
    half = Composer(RIG, [KEYS], [Layer("a", (take,), frozenset({"elbow_l"}), weight=0.5)])
    rest = math.degrees(RIG.rest.values[ELBOW])
    assert elbow(half.values_at(0.5)) == pytest.approx(rest + 0.5 * (90 - rest))
    base = Layer("base", (take,), frozenset({"elbow_l"}))
    add_keys = KeySet("d", 1, 1).bind(
        (0, 0), pose(elbow_l=math.degrees(RIG.rest.values[ELBOW]) + 10)
    )
    add = Layer(
        "add", (PenTake("d", 0, sweep(1.0, 0.5, 0.5)),), frozenset({"elbow_l"}), "additive", 0.5
    )
    c = Composer(RIG, [KEYS, add_keys], [base, add])
    assert elbow(c.values_at(0.5)) == pytest.approx(90.0 + 5.0)


def test_pressure_can_drive_a_layers_weight() -> None:
    soft = PenTake("k", 0, sweep(1.0, RIGHT[0], RIGHT[0], pressure=0.25))
    c = Composer(RIG, [KEYS], [Layer("a", (soft,), frozenset({"elbow_l"}), weight_from="pressure")])
    rest = math.degrees(RIG.rest.values[ELBOW])
    assert elbow(c.values_at(0.5)) == pytest.approx(rest + 0.25 * (90 - rest))


def test_mute_and_solo() -> None:
    a = Layer("a", (PenTake("k", 0, sweep(1.0, RIGHT[0], RIGHT[0])),), frozenset({"elbow_l"}))
    b = Layer("b", (PenTake("k", 0, sweep(1.0, RIGHT[0], RIGHT[0])),), frozenset({"knee_r"}))
    rest = RIG.rest.values
    muted = Composer(RIG, [KEYS], [a, Layer(**{**b.__dict__, "mute": True})]).values_at(0.5)
    assert elbow(muted) == pytest.approx(90) and muted[KNEE] == rest[KNEE]
    solo = Composer(RIG, [KEYS], [a, Layer(**{**b.__dict__, "solo": True})]).values_at(0.5)
    assert solo[ELBOW] == rest[ELBOW] and math.degrees(solo[KNEE]) == pytest.approx(-60)


def test_a_new_take_overlays_within_its_span_and_appends_at_the_end() -> None:
    first = PenTake("k", 0.0, sweep(2.0, LEFT[0], LEFT[0]))  # elbow 0 for 0..2 s
    over = PenTake("k", 0.5, sweep(0.5, RIGHT[0], RIGHT[0]))  # elbow 90 for 0.5..1 s
    after = PenTake("k", 2.0, sweep(1.0, RIGHT[0], RIGHT[0]))  # appended: 2..3 s
    layer = Layer("a", (first, over, after), frozenset({"elbow_l"}))
    c = Composer(RIG, [KEYS], [layer])
    assert elbow(c.values_at(0.25)) == pytest.approx(0.0)
    assert elbow(c.values_at(0.75)) == pytest.approx(90.0)  # the newer take wins where it is
    assert elbow(c.values_at(1.5)) == pytest.approx(0.0)  # and the older shows again after it
    assert elbow(c.values_at(2.5)) == pytest.approx(90.0)
    assert c.duration == 3.0
    assert active_take(layer.takes, 99.0) is after  # holds the last take's end
    late = Layer(
        "late",
        (PenTake("k", 5.0, sweep(1.0, RIGHT[0], RIGHT[0])),),
        frozenset({"elbow_l"}),
        hold="both",
    )
    assert elbow(Composer(RIG, [KEYS], [late]).values_at(1.0)) == pytest.approx(
        90.0
    )  # holds its start


def test_a_layer_plays_nothing_outside_its_takes_unless_it_holds() -> None:
    # issue 15: a take appended on a new layer froze its joints over the whole earlier show
    base = Layer("base", (PenTake("k", 0.0, sweep(6.0, LEFT[0], LEFT[0])),), frozenset({"elbow_l"}))
    take = PenTake("k", 2.0, sweep(2.0, RIGHT[0], RIGHT[0]))  # elbow 90 for 2..4 s
    for hold, before, after in (
        ("none", 0, 0),
        ("first", 90, 0),
        ("last", 0, 90),
        ("both", 90, 90),
    ):
        extra = Layer("extra", (take,), frozenset({"elbow_l"}), hold=hold)
        c = Composer(RIG, [KEYS], [base, extra])
        assert elbow(c.values_at(1.0)) == pytest.approx(before), hold
        assert elbow(c.values_at(3.0)) == pytest.approx(90.0), hold
        assert elbow(c.values_at(5.0)) == pytest.approx(after), hold


def test_a_take_blends_in_and_out_where_its_layer_holds_nothing() -> None:
    from penpuppet.perform.layers import BLEND

    base = Layer("base", (PenTake("k", 0.0, sweep(6.0, LEFT[0], LEFT[0])),), frozenset({"elbow_l"}))
    extra = Layer(
        "extra", (PenTake("k", 2.0, sweep(2.0, RIGHT[0], RIGHT[0])),), frozenset({"elbow_l"})
    )
    c = Composer(RIG, [KEYS], [base, extra])
    ts = np.arange(1.5, 4.5, 0.005)
    curve = np.array([elbow(c.values_at(float(t))) for t in ts])
    assert np.abs(np.diff(curve)).max() < 90.0 * 0.005 / BLEND + 1e-6  # no jump, in or out
    assert elbow(c.values_at(2.0 + BLEND / 2)) == pytest.approx(45.0)  # halfway in
    assert elbow(c.values_at(4.0 - BLEND / 2)) == pytest.approx(45.0)  # halfway out
    # a take at the show's start, or one held on its side, does not blend there
    held = Layer("held", extra.takes, extra.mask, hold="last")
    c = Composer(RIG, [KEYS], [base, held])
    assert elbow(c.values_at(3.999)) == pytest.approx(90.0)


def test_the_papers_walk_limbs_in_place_plus_the_root_is_a_walk() -> None:
    show = load_show("walk")
    c = show.composer
    limbs_only = Composer(show.rig, show.key_sets, [show.layer("limbs")])
    travel_only = Composer(show.rig, show.key_sets, [show.layer("travel")])
    for t in (0.3, 1.1, 2.7):
        both = c.values_at(t)
        assert both[2:] == pytest.approx(limbs_only.values_at(t)[2:])  # the swing, unchanged
        assert both[:2] == pytest.approx(travel_only.values_at(t)[:2])  # carried along
    # the body travels forward and the feet alternate
    feet = [joint_positions(show.rig, c.pose_at(t)) for t in np.arange(0, 4.0, 0.05)]
    assert feet[-1]["neck"][0] > feet[0]["neck"][0] + 200
    ahead = [f["foot_l"][0] - f["foot_r"][0] for f in feet]
    assert max(ahead) > 20 and min(ahead) < -20


def test_direct_takes_drive_an_effector_through_ik_over_the_layers_below() -> None:
    hand = joint_positions(RIG, RIG.rest)["hand_r"]
    n = 11
    t = np.linspace(0, 1, n)
    drag = Samples.of(t, np.full(n, hand[0] + 20), np.full(n, hand[1] + 30), np.ones(n), np.ones(n))
    c = Composer(
        RIG, [], [Layer("reach", (DirectTake("hand_r", 0, drag),), frozenset(RIG.joint_names))]
    )
    reached = joint_positions(RIG, c.pose_at(0.5))
    assert math.dist(reached["hand_r"], (hand[0] + 20, hand[1] + 30)) < 0.05


def test_live_input_stands_in_for_the_recording_layer() -> None:
    a = Layer("a", (PenTake("k", 0, sweep(1.0, LEFT[0], LEFT[0])),), frozenset({"elbow_l"}))
    c = Composer(RIG, [KEYS], [a])
    assert elbow(c.values_at(0.5)) == pytest.approx(0.0)
    assert elbow(c.values_at(0.5, LiveInput("a", RIGHT[0], 0.5, key_set="k"))) == pytest.approx(90)


def test_evaluation_is_deterministic_in_any_order() -> None:
    c = load_show("long-jump").composer
    times = np.linspace(0, 3.2, 97)
    forward = [c.values_at(float(t)) for t in times]
    backward = [c.values_at(float(t)) for t in times[::-1]][::-1]
    again = load_show("long-jump").composer
    for f, b, t in zip(forward, backward, times, strict=True):
        assert np.array_equal(f, b)
        assert np.array_equal(f, again.values_at(float(t)))
