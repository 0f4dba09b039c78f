"""Exports (CSV identical on every run; GIF, MP4, PNG frames) and the play and live commands."""

from __future__ import annotations

import csv
import json
import math
from pathlib import Path

import numpy as np
import pytest
from PIL import Image

from conftest import ManualClock, run_cli
from penpuppet.pen.trace import read_trace
from penpuppet.perform.layers import Layer
from penpuppet.puppet.sim.output import SimOutput
from penpuppet.show.files import load_show
from penpuppet.stage.live import live
from penpuppet.stage.play import play


def test_csv_has_the_named_columns_and_the_same_bytes_every_run(tmp_path: Path) -> None:
    a, b = tmp_path / "a.csv", tmp_path / "b.csv"
    assert run_cli("export", "walk", "--format", "csv", "-o", str(a)).returncode == 0
    assert run_cli("export", "walk", "--format", "csv", "-o", str(b)).returncode == 0
    assert a.read_bytes() == b.read_bytes()
    rows = list(csv.reader(a.open()))
    show = load_show("walk")
    assert rows[0] == ["t", *show.rig.joint_names, "root_x", "root_y"]
    assert len(rows) == 1 + 201  # 4 s at 50 fps, both ends
    last = dict(zip(rows[0], rows[-1], strict=True))
    pose = show.composer.pose_at(4.0)
    assert float(last["t"]) == 4.0
    assert float(last["root_x"]) == pytest.approx(pose.x, rel=1e-7)  # float32's digits
    assert last["root_x"] == "280"  # 70 units a second for 4 s, not 279.999969 or 280.000031
    # the root's digits are float32's, not its binary noise: none has more than 8 significant
    assert all(len(r[-2].replace("-", "").replace(".", "").lstrip("0")) <= 8 for r in rows[1:])
    assert float(last["hand_l"]) == pytest.approx(
        math.degrees(pose.angles[show.rig.index["hand_l"]]), abs=1e-6
    )
    assert not any(cell in ("-0.000000", "-0") for row in rows[1:] for cell in row)


def test_gif_and_png_frames(tmp_path: Path) -> None:
    gif = tmp_path / "walk.gif"
    result = run_cli(
        "export", "walk", "--format", "gif", "-o", str(gif), "--fps", "10", "--size", "200x120"
    )
    assert result.returncode == 0, result.stderr
    img = Image.open(gif)
    assert img.n_frames == 41 and img.size == (200, 120)
    first = np.asarray(img.convert("RGB"))
    img.seek(40)
    last = np.asarray(img.convert("RGB"))

    # the character travelled: its ink moved right across the frame
    def ink_x(a: np.ndarray) -> float:
        return float(np.nonzero(a.max(axis=2) < 80)[1].mean())

    assert ink_x(last) > ink_x(first) + 50
    frames = tmp_path / "frames"
    assert (
        run_cli(
            "export", "long-jump", "--format", "png", "-o", str(frames), "--fps", "5"
        ).returncode
        == 0
    )
    names = sorted(p.name for p in frames.iterdir())
    assert names[0] == "frame_00000.png" and len(names) == 17


def _ffmpeg() -> str:
    from penpuppet.export import ffmpeg_path

    try:
        return ffmpeg_path()
    except RuntimeError:
        pytest.skip("no ffmpeg here")


def test_mp4_plays_every_frame_at_the_show_rate_as_drawn(tmp_path: Path) -> None:
    import subprocess

    from penpuppet.export import frames

    ffmpeg = _ffmpeg()
    out = tmp_path / "walk.mp4"
    result = run_cli("export", "walk", "--format", "mp4", "-o", str(out), "--size", "321x181")
    assert result.returncode == 0, result.stderr
    assert out.read_bytes()[4:8] == b"ftyp"
    assert "101 frames" in result.stdout
    info = subprocess.run([ffmpeg, "-i", str(out)], capture_output=True, text=True, check=False)
    info = info.stderr  # ffmpeg with no output says what it read, and fails
    assert "320x180" in info and "25 fps" in info and "h264" in info and "yuv420p" in info
    # read back: every frame there, each the frame drawn (to within the encoder's loss)
    decoded = subprocess.run(
        [ffmpeg, "-loglevel", "error", "-i", str(out), "-f", "rawvideo", "-pix_fmt", "rgb24", "-"],
        capture_output=True,
        check=True,
    ).stdout
    assert len(decoded) == 101 * 320 * 180 * 3
    played = np.frombuffer(decoded, np.uint8).reshape(101, 180, 320, 3).astype(int)
    drawn = [np.asarray(img).astype(int) for img in frames(load_show("walk"), 25.0, (320, 180))]
    for k in (0, 50, 100):
        assert np.abs(played[k] - drawn[k]).mean() < 2.0
    assert np.abs(played[50] - drawn[60]).mean() > 2 * np.abs(played[50] - drawn[50]).mean()


RAW_RGB_IN = ("-f", "rawvideo", "-pix_fmt", "rgb24", "-s", "160x90", "-i", "-")


def test_mp4_frames_are_converted_to_yuv_as_ffmpeg_converts_them() -> None:
    import subprocess

    from penpuppet.export import frames

    ffmpeg = _ffmpeg()
    show = load_show("shadow-play")
    rgb = list(frames(show, 25.0, (160, 90)).raw())
    yuv = list(frames(show, 25.0, (160, 90), yuv=True).raw())
    for k in (0, 1, 80, 160):  # each of them on a picture kept from the frames before it
        theirs = subprocess.run(
            [
                ffmpeg,
                "-loglevel",
                "error",
                *RAW_RGB_IN,
                *("-f", "rawvideo", "-pix_fmt", "yuv420p", "-"),
            ],
            input=rgb[k],
            capture_output=True,
            check=True,
        ).stdout
        ours = np.frombuffer(yuv[k], np.uint8).astype(int)
        diff = np.abs(ours - np.frombuffer(theirs, np.uint8).astype(int))
        luma, chroma = diff[: 160 * 90], diff[160 * 90 :]
        assert len(ours) == 160 * 90 * 3 // 2 and luma.max() <= 1
        # ffmpeg's chroma filter reaches a little past the 2x2 block: a few levels at edges
        assert chroma.max() <= 10 and chroma.mean() < 0.1, (chroma.max(), chroma.mean())
    with pytest.raises(ValueError, match="encoder"):
        next(frames(show, 25.0, (160, 90), yuv=True))


def test_a_gif_holds_the_frames_drawn_and_only_what_changed(tmp_path: Path) -> None:
    from penpuppet.export import export_gif, frames, gif_palette

    show = load_show("trot")
    out = tmp_path / "trot.gif"
    assert export_gif(show, out, 25.0, (160, 90)) == 101
    drawn = list(frames(show, 25.0, (160, 90), None, gif_palette(show)))
    with Image.open(out) as gif:
        assert gif.n_frames == 101 and gif.info["loop"] == 0
        for k in range(101):
            gif.seek(k)
            extent = gif.dispose_extent  # where this frame's data goes
            assert gif.info["duration"] == 40
            assert np.array_equal(
                np.asarray(gif.convert("RGB")), np.asarray(drawn[k].convert("RGB"))
            )
            # the first frame whole, each after it only the part that changed
            assert (extent == (0, 0, 160, 90)) == (k == 0)


def test_a_gif_frame_longer_than_a_gif_delay_holds_is_written_in_parts(tmp_path: Path) -> None:
    from penpuppet.export import export_gif

    out = tmp_path / "slow.gif"
    assert export_gif(load_show("walk"), out, 0.001, (48, 32)) == 1  # one frame, of 1000 s
    with Image.open(out) as gif:
        durations = []
        for k in range(gif.n_frames):
            gif.seek(k)
            durations.append(gif.info["duration"])
    assert durations == [655_350, 1_000_000 - 655_350]  # a GIF's delay is 16 bits of cs


def test_export_refuses_bad_arguments(tmp_path: Path) -> None:
    for args, code, needle in (
        (["--format", "avi", "-o", "x"], 2, "invalid choice"),
        (["--format", "csv", "-o", str(tmp_path / "no" / "x.csv")], 1, "does not exist"),
        (["--format", "gif", "-o", "x.gif", "--fps", "0"], 2, "positive"),
        (["--format", "png", "-o", str(Path(__file__))], 1, "go into a folder"),
    ):
        result = run_cli("export", "walk", *args)
        assert (
            result.returncode == code
            and needle in result.stderr
            and "Traceback" not in result.stderr
        )
    assert "no bundled show" in run_cli("export", "dance", "--format", "csv", "-o", "x").stderr


def test_play_sends_every_frame_in_step_with_the_show() -> None:
    show = load_show("walk")
    out = SimOutput(show.rig)
    clock = ManualClock()
    seen = []
    send = out.send

    def spy(pose, now=None):
        seen.append((clock.now, pose))
        send(pose, now)

    out.send = spy  # type: ignore[method-assign]
    result = play(
        show, out, t_from=1.0, t_to=2.0, speed=2.0, rate=50.0, clock=clock, sleep=clock.sleep
    )
    assert not result.interrupted and out.stopped
    assert result.end_time == 2.0 and result.frames == 26  # 0.5 s of wall time at 50 Hz
    for wall, pose in seen:
        t = min(2.0, 1.0 + 2.0 * wall)
        assert pose == show.composer.pose_at(t)


def test_play_and_live_from_the_command_line(tmp_path: Path) -> None:
    result = run_cli("play", "walk", "--speed", "8")
    assert result.returncode == 0 and "walk: played to 4.00 s" in result.stderr
    for args, needle in (
        (["--from", "9"], "is not before the end"),
        (["--output", "dmx:/dev/null"], "unknown output"),
        (["--speed", "-1"], "positive"),
    ):
        bad = run_cli("play", "walk", *args)
        assert bad.returncode != 0 and needle in bad.stderr and "Traceback" not in bad.stderr


def trace_file(path: Path, count: int = 150) -> Path:
    with open(path, "w") as f:
        for k in range(count):
            f.write(
                json.dumps(
                    {
                        "t": 100 + k / 100,
                        "x": 0.5 + 0.4 * math.sin(k / 10),
                        "y": 0.5,
                        "pressure": 0.8,
                    }
                )
                + "\n"
            )
    return path


def test_live_records_a_take_that_plays_back_as_performed(tmp_path: Path) -> None:
    trace = trace_file(tmp_path / "pen.jsonl")
    out = tmp_path / "recorded.json"
    result = run_cli(
        "live", "--pen", f"trace:{trace}", "--show", "walk", "--record", str(out), "--fast"
    )
    assert result.returncode == 0, result.stderr
    assert f"recorded 150 samples to {out}" in result.stderr
    show = load_show(out)
    take = show.layer("limbs").takes[-1]
    assert take.start == 4.0  # appended at the end
    assert len(take.samples) == 150 and show.duration == pytest.approx(5.49)
    # playing back the take gives what the pen did, through the key set
    samples = read_trace(trace)
    mapper = show.composer.mapper("stride")
    for k in (0, 70, 149):
        s = samples[k]
        got = show.composer.values_at(4.0 + s.t - samples[0].t)
        want = mapper(np.float32(s.x), np.float32(s.y), np.float32(s.pressure))
        limb = [2 + show.rig.index[n] for n in ("hand_l", "foot_r")]
        assert got[limb] == pytest.approx(want[limb], abs=1e-6)
    # and a second take can go anywhere: here over the start of the first layer
    again = run_cli(
        "live",
        "--pen",
        f"trace:{trace}",
        "--show",
        str(out),
        "--record",
        str(out),
        "--start",
        "0",
        "--layer",
        "extra",
        "--fast",
    )
    assert again.returncode == 0, again.stderr
    assert load_show(out).layer("extra").takes[0].start == 0.0


def test_live_shows_the_earlier_layers_while_performing(tmp_path: Path) -> None:
    show = load_show("walk")
    samples = read_trace(trace_file(tmp_path / "pen.jsonl", 50))
    out = SimOutput(show.rig)
    poses = []
    send = out.send
    out.send = lambda pose, now=None: (poses.append(pose), send(pose, now))  # type: ignore[method-assign]
    live(
        show,
        samples,
        out,
        layer=Layer("new", (), frozenset({"hand_l"})),
        key_set="stride",
        start=1.0,
        realtime=False,
    )
    travel = show.composer.values_at(1.0)[:2]
    assert poses[0].values[:2] == pytest.approx(travel)  # the walk's travel plays along


def test_live_refuses_bad_traces(tmp_path: Path) -> None:
    bad = tmp_path / "bad.jsonl"
    bad.write_text('{"t": 0, "x": 0.5, "y": 0.5}\n{"t": 0.01, "x": "left", "y": 0.5}\n')
    result = run_cli("live", "--pen", f"trace:{bad}", "--show", "walk")
    assert result.returncode == 1 and f"{bad}: line 2: x: expected a finite number" in result.stderr
    bad.write_text('{"t": 1, "x": 0.5, "y": 0.5}\n{"t": 0.5, "x": 0.5, "y": 0.5}\n')
    assert (
        "times must increase" in run_cli("live", "--pen", f"trace:{bad}", "--show", "walk").stderr
    )
    assert "expected trace:FILE" in run_cli("live", "--pen", "tablet", "--show", "walk").stderr
    assert "no pen tablet found" in run_cli("live", "--pen", "hid", "--show", "walk").stderr


def test_play_loops_until_stopped_and_ctrl_c_leaves_the_output_safe() -> None:
    show = load_show("walk")
    out = SimOutput(show.rig)
    clock = ManualClock()
    looped = play(
        show, out, t_from=1.0, t_to=1.5, loop=True, clock=clock, sleep=clock.sleep, max_seconds=3.0
    )
    assert looped.frames >= 150 and 1.0 <= looped.end_time < 1.5 and out.stopped

    def interrupt(_: float) -> None:
        raise KeyboardInterrupt

    out = SimOutput(show.rig)
    stopped = play(show, out, clock=clock, sleep=interrupt)
    assert stopped.interrupted and out.stopped and out.frames == 1
    with pytest.raises(RuntimeError, match="stopped"):
        out.send(show.rig.rest)


def test_recording_a_root_drag_makes_a_direct_take(tmp_path: Path) -> None:
    from penpuppet.show.recording import Recorder

    show = load_show("walk")
    layer = Layer("drift", (), frozenset({"root_y"}))
    rec = Recorder(show, tmp_path / "s.json", layer, start=0.0, joint="neck")
    for k in range(50):
        rec.add(k / 50, 0.0, 10.0 * k / 50, 1.0, 1)
    saved = load_show(tmp_path / "s.json") if rec.finish() else None
    take = saved.layer("drift").takes[0]
    assert take.joint == "neck" and len(take.samples) == 50
    assert saved.composer.pose_at(0.5).y == pytest.approx(5.0, abs=1e-6)  # the drag, root_y only
    assert saved.composer.pose_at(0.5).x == pytest.approx(show.composer.pose_at(0.5).x)


@pytest.mark.parametrize("kind", ["png", "svg"])
def test_exports_draw_the_skins_where_the_app_does(tmp_path: Path, kind: str) -> None:
    import dataclasses

    from penpuppet.export import frames
    from penpuppet.render import render_pose
    from penpuppet.rig.kinematics import forward
    from penpuppet.show.files import save_show
    from penpuppet.show.model import Skin

    if kind == "png":
        Image.new("RGB", (40, 12), (255, 0, 0)).save(tmp_path / "arm.png")
    else:
        (tmp_path / "arm.svg").write_text(
            '<svg xmlns="http://www.w3.org/2000/svg" width="40" height="12">'
            '<rect width="40" height="12" fill="#ff0000"/></svg>'
        )
    show = load_show("walk")
    rig = show.rig
    length = rig.lengths[rig.index["hand_l"]]
    skin = Skin(("elbow_l", "hand_l"), f"arm.{kind}", (length / 2, 0.0), 0.0, length / 40, 0)
    show = dataclasses.replace(show, skins=(skin,), folder=str(tmp_path))
    pose = show.composer.pose_at(1.0)
    img = render_pose(rig, pose, (400, 400), skins=show.skins, folder=show.folder)
    px = np.asarray(img).astype(int)
    red = np.argwhere((px[:, :, 0] > 200) & (px[:, :, 1] < 80) & (px[:, :, 2] < 80))
    assert len(red) > 20
    # the image's centre is the bone's middle, where the picture's mapping puts it
    xy = forward(rig, pose)
    bone_mid = (xy[rig.index["elbow_l"]] + xy[rig.index["hand_l"]]) / 2
    bare = np.asarray(render_pose(rig, pose, (400, 400))).astype(int)
    assert not ((bare[:, :, 0] > 200) & (bare[:, :, 1] < 80)).any()
    x0, y0, x1, y1 = xy[:, 0].min(), xy[:, 1].min(), xy[:, 0].max(), xy[:, 1].max()
    k = 0.85 * min(400 / (x1 - x0), 400 / (y1 - y0))
    expect = (200 + (bone_mid[0] - (x0 + x1) / 2) * k, 200 - (bone_mid[1] - (y0 + y1) / 2) * k)
    got = red.mean(axis=0)[::-1]
    assert math.dist(got, expect) < 4
    # and the GIF export carries them, from a saved show
    save_show(show, tmp_path / "walk.json")
    frame = next(frames(load_show(str(tmp_path / "walk.json")), 5.0, (200, 200)))
    f = np.asarray(frame).astype(int)
    assert ((f[:, :, 0] > 200) & (f[:, :, 1] < 80) & (f[:, :, 2] < 80)).sum() > 5


@pytest.mark.parametrize("fps", [30.0, 60.0, 7.0])
def test_a_gif_lasts_as_long_as_the_show_at_any_fps(tmp_path: Path, fps: float) -> None:
    from penpuppet.export import export_gif, frame_times

    show = load_show("walk")
    out = tmp_path / "walk.gif"
    count = export_gif(show, out, fps, (48, 32))
    assert count == len(frame_times(show, fps))
    durations = []
    with Image.open(out) as img:
        for k in range(img.n_frames):
            img.seek(k)
            durations.append(img.info["duration"])
    # the frames' durations add up to count / fps (4.03 s at 30 fps; it was 3.63 s), and none
    # is under 2 centiseconds (which browsers would show for 10)
    assert abs(sum(durations) - 1000 * count / fps) <= 10
    assert min(durations) >= 20


@pytest.mark.parametrize("paletted", [False, True])
def test_frames_drawn_on_one_kept_picture_are_the_frames_drawn_afresh(paletted: bool) -> None:
    import penpuppet.export as export

    show = load_show("trot")
    palette = export.gif_palette(show) if paletted else None
    seen: list[tuple[int, int]] = []
    kept = [
        img.tobytes()
        for img in export.frames(show, 25.0, (160, 90), lambda k, n: seen.append((k, n)), palette)
    ]
    assert len(kept) == 101 and seen == [(k + 1, 101) for k in range(101)]
    for k in (0, 1, 37, 100):  # each on a picture of its own, with nothing drawn before
        assert export.frames(show, 25.0, (160, 90), None, palette).frame(k) == kept[k]
    # a subset, as a GIF at a low fps keeps, and the progress still reaches the end
    seen.clear()
    some = list(
        export.frames(
            show, 25.0, (160, 90), lambda k, n: seen.append((k, n)), palette, lambda k: k % 10 == 0
        )
    )
    assert [img.tobytes() for img in some] == kept[::10] and seen[-1] == (101, 101)


def test_exports_use_one_palette_for_every_frame(tmp_path: Path) -> None:
    out = tmp_path / "t.gif"
    assert run_cli("export", "trot", "--format", "gif", "-o", str(out)).returncode == 0
    with Image.open(out) as gif:
        palettes = set()
        for k in range(gif.n_frames):
            gif.seek(k)
            palettes.add(bytes(gif.getpalette() or []))  # none: the file's global table
    assert len(palettes - {b""}) == 1


def test_export_no_skeleton_draws_the_skins_alone(tmp_path: Path) -> None:
    import dataclasses

    from penpuppet.show.files import save_show
    from penpuppet.show.model import Skin

    Image.new("RGB", (40, 12), (255, 0, 0)).save(tmp_path / "arm.png")
    show = load_show("walk")
    length = show.rig.lengths[show.rig.index["hand_l"]]
    skin = Skin(("elbow_l", "hand_l"), "arm.png", (length / 2, 0.0), 0.0, length / 40, 0)
    save_show(dataclasses.replace(show, skins=(skin,), folder=str(tmp_path)), tmp_path / "s.json")
    ink = np.array([40, 44, 52])
    for flag, bones in (([], True), (["--no-skeleton"], False)):
        out = tmp_path / f"frames{len(flag)}"
        result = run_cli(
            "export", str(tmp_path / "s.json"), "--format", "png", "-o", str(out),
            "--fps", "2", "--size", "200x150", *flag,
        )  # fmt: skip
        assert result.returncode == 0, result.stderr
        px = np.asarray(Image.open(out / "frame_00000.png").convert("RGB")).astype(int)
        red = ((px[:, :, 0] > 200) & (px[:, :, 1] < 80) & (px[:, :, 2] < 80)).sum()
        dark = (np.abs(px - ink).max(axis=2) < 20).sum()
        assert red > 5 and (dark > 50) == bones, (flag, dark)
