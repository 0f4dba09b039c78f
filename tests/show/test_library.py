"""The bundled characters: their joint names are part of the public interface."""

from __future__ import annotations

import math

from penpuppet.rig import joint_positions, load_rig, solve_ik


def test_child_is_the_papers_figure() -> None:
    rig = load_rig("child")
    assert rig.root == "neck"
    assert set(rig.effector_names) == {"hand_l", "hand_r", "foot_l", "foot_r"}
    assert "head" in rig.index
    for end in rig.effector_names:
        # two links per limb below the branch joint
        path = [rig.joint_names[j] for j in rig.path_to_root(rig.index[end])]
        assert len(path) == 4, path  # end, elbow/knee, shoulders/pelvis, neck
    # the two arms share a parent link attached to the root; the legs share another
    assert rig.joint_names[rig.parent[rig.index["elbow_l"]]] == "shoulders"
    assert rig.joint_names[rig.parent[rig.index["knee_r"]]] == "pelvis"


def test_dog_snake_and_shadow() -> None:
    dog = load_rig("dog")
    assert {"paw_fl", "paw_fr", "paw_hl", "paw_hr", "tail_tip"} <= set(dog.effector_names)
    snake = load_rig("snake")
    assert len(snake.links) >= 12
    assert snake.effector_names == ("tail",)
    shadow = load_rig("shadow")
    assert all(lim is not None for j, lim in enumerate(shadow.limits) if shadow.parent[j] >= 0)


def test_every_bundled_rig_can_be_posed() -> None:
    for name in ("child", "dog", "snake", "shadow", "skull"):
        rig = load_rig(name)
        rest = joint_positions(rig, rig.rest)
        for end in rig.effector_names:
            # a tenth of a link toward the root: reachable however the limb is drawn
            (x, y), (rx, ry) = rest[end], rest[rig.root]
            d = math.dist((x, y), (rx, ry))
            step = 0.1 * rig.mean_link_length / d
            goal = (x + (rx - x) * step, y + (ry - y) * step)
            result = solve_ik(rig, rig.rest, {end: goal})
            assert result.converged, (name, end)
            reached = joint_positions(rig, result.pose)[end]
            assert math.dist(reached, goal) < 1e-3 * rig.mean_link_length


def test_every_bundled_character_has_a_show_that_plays_and_exports(tmp_path) -> None:
    from penpuppet.export import export_csv, export_gif
    from penpuppet.puppet import open_output
    from penpuppet.rig.files import library_names as rig_names
    from penpuppet.show.files import CHARACTER_SHOWS, load_show
    from penpuppet.stage.play import play

    assert set(CHARACTER_SHOWS) == set(rig_names())
    for character, name in CHARACTER_SHOWS.items():
        show = load_show(character)  # a character's name opens its show
        assert show.name == name and show.rig.name == character
        assert show.duration >= 3.0 and all(layer.takes for layer in show.layers)
        # the show moves every joint it drives: a show, not a still
        poses = [show.composer.pose_at(t).values for t in (0.0, 0.7, 1.9, show.duration)]
        assert max(abs(p - poses[0]).max() for p in poses) > 0.2
        for spec in ("sim", "pca9685:sim"):
            result = play(show, open_output(spec, show.rig, show.puppet), speed=50.0)
            assert result.frames > 0 and not result.interrupted
        assert export_csv(show, tmp_path / f"{name}.csv", 10.0) == round(show.duration * 10) + 1
        assert export_gif(show, tmp_path / f"{name}.gif", 2.0, (64, 48)) > 0


def test_the_shadow_play_keeps_every_joint_within_its_limits() -> None:
    from penpuppet.show.files import load_show

    show = load_show("shadow-play")
    rig = show.rig
    for k in range(int(show.duration * 25) + 1):
        angles = show.composer.pose_at(k / 25).angles
        for j, lim in enumerate(rig.limits):
            if lim is not None:
                assert lim[0] - 1e-9 <= angles[j] <= lim[1] + 1e-9, (rig.joint_names[j], k)


def test_the_skull_has_a_jaw_eyes_and_a_neck_within_a_typical_skulls_limits() -> None:
    rig = load_rig("skull")
    limits = {
        n: rig.limits[rig.index[n]] for n in ("jaw", "eye_pan", "eye_tilt", "neck_pan", "neck_tilt")
    }
    spans = {n: math.degrees(hi - lo) for n, (lo, hi) in limits.items()}
    assert 25 <= spans["jaw"] <= 40 and 80 <= spans["neck_pan"] <= 120
    assert 30 <= spans["neck_tilt"] <= 50 and 50 <= spans["eye_pan"] <= 70
    # the jaw is drawn shut: its drawn angle is at the end of its range
    assert math.degrees(limits["jaw"][1] - rig.rest_angles[rig.index["jaw"]]) < 1.0


def test_hello_is_the_voice_made_into_a_mouth_and_the_look_performed() -> None:
    from penpuppet.show.examples import HELLO_TEXT, HELLO_VOICE
    from penpuppet.show.files import load_show
    from penpuppet.sound.jaw import jaw_settings, jaw_take
    from penpuppet.sound.lipsync import lip_sync, mouth_take
    from penpuppet.sound.voice import read_voice

    show = load_show("skull")
    rig = show.rig
    layers = {layer.name: layer for layer in show.layers}
    assert list(layers) == ["neck", "eyes", "loudness", "mouth"]
    assert layers["loudness"].mute and not layers["mouth"].mute
    voice = read_voice(HELLO_VOICE)
    settings = jaw_settings(rig)
    made = mouth_take(lip_sync(voice, HELLO_TEXT), voice.size / 16000, rig, settings)
    assert layers["mouth"].takes[0].samples.equals(made.samples)  # as the pipeline makes it
    assert layers["loudness"].takes[0].samples.equals(jaw_take(voice, settings).samples)
    # every servo moves, and every joint stays within its limits all through
    seen = {n: [] for n in ("jaw", "eye_pan", "eye_tilt", "neck_pan", "neck_tilt")}
    for k in range(int(show.duration * 50) + 1):
        angles = show.composer.pose_at(k / 50).angles
        for j, lim in enumerate(rig.limits):
            if lim is not None:
                assert lim[0] - 1e-9 <= angles[j] <= lim[1] + 1e-9, (rig.joint_names[j], k)
        for n in seen:
            seen[n].append(angles[rig.index[n]])
    assert all(math.degrees(max(v) - min(v)) > 8 for v in seen.values()), seen.keys()
    # the eyes lead the head: the eyes reach the left look before the neck does
    left = [math.degrees(a - rig.rest_angles[rig.index["eye_pan"]]) for a in seen["eye_pan"]]
    turn = [math.degrees(a) for a in seen["neck_pan"]]
    assert next(k for k, a in enumerate(left) if a > 10) < next(
        k for k, a in enumerate(turn) if a > 12
    )


def test_the_skulls_puppets_are_its_five_servos_inside_its_limits() -> None:
    from penpuppet.show.files import load_show

    show = load_show("hello")
    rig = show.rig
    for backend, puppet in show.puppet.items():
        assert [c.drive for c in puppet.channels] == [
            "neck_tilt",
            "neck_pan",
            "jaw",
            "eye_pan",
            "eye_tilt",
        ]
        first = 1 if backend == "feetech" else 0
        assert [c.address for c in puppet.channels] == list(range(first, first + 5))
        for c in puppet.channels:
            lo, hi = rig.limits[rig.index[c.drive]]
            ends = sorted((c.to_drive(c.minimum), c.to_drive(c.maximum)))
            assert math.degrees(lo) - 1e-3 <= ends[0] < ends[1] <= math.degrees(hi) + 1e-3
            assert c.minimum <= c.rest <= c.maximum
