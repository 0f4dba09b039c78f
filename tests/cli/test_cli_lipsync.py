"""``penpuppet lipsync`` end to end, as a user runs it: a take file that goes into a show as it
is, JSON lines on standard output, and one clear line for bad audio, nothing written (issue 17)."""

from __future__ import annotations

import json
import sys
from pathlib import Path

import numpy as np
import pytest

from conftest import ROOT, run_cli
from penpuppet.perform.layers import Layer
from penpuppet.rig import load_rig
from penpuppet.show.attached import save_show_as
from penpuppet.show.files import load_show, save_show
from penpuppet.show.model import Show
from penpuppet.show.takefile import load_take_file

sys.path.insert(0, str(ROOT / "tests" / "sound"))
import itertools

from voices import HELLO, HELLO_TEXT, hello, write_wav


def test_mouth_shapes_as_a_take_file_that_goes_into_a_show(tmp_path: Path) -> None:
    out = tmp_path / "mouth.json"
    result = run_cli("lipsync", str(HELLO), "--text", HELLO_TEXT, "-o", str(out))
    assert result.returncode == 0, result.stderr
    assert "mouth shapes" in result.stderr and str(out) in result.stderr
    tf = load_take_file(out)
    assert (tf.rig, tf.method, tf.text, tf.audio) == ("skull", "shapes", HELLO_TEXT, str(HELLO))
    assert tf.shapes[0] == (0.0, "X") and tf.shapes[-1][1] == "X"
    assert {s for _, s in tf.shapes} & set("CDE")
    assert tf.take.channels == ("jaw",)
    skull = load_rig("skull")
    jaw = skull.index["jaw"]
    lo, hi = skull.limits[jaw]
    values = tf.take.samples.values[:, 0]
    assert lo - 1e-6 <= values.min() and values.max() <= hi + 1e-6  # inside the jaw's limits
    # the take goes into a show as it is, and plays there
    show = Show("talk", skull, layers=(Layer("mouth", (tf.take,), frozenset({"jaw"})),))
    save_show(show, tmp_path / "talk.json")
    again = load_show(tmp_path / "talk.json")
    assert again.layers[0].takes[0].samples.equals(tf.take.samples)
    k = int(np.argmin(values))
    at = float(tf.take.samples.t[k])
    assert again.composer.values_at(at)[2 + jaw] == pytest.approx(float(values[k]), abs=1e-6)


def test_json_lines_on_standard_output() -> None:
    shapes = run_cli("lipsync", str(HELLO), "-o", "-")
    assert shapes.returncode == 0, shapes.stderr
    lines = [json.loads(line) for line in shapes.stdout.splitlines()]
    assert lines[0] == {"t": 0.0, "shape": "X"} and all(set(d) == {"t", "shape"} for d in lines)
    assert all(a["t"] < b["t"] for a, b in itertools.pairwise(lines))
    jaw = run_cli("lipsync", str(HELLO), "--jaw", "-o", "-")
    assert jaw.returncode == 0, jaw.stderr
    rows = [json.loads(line) for line in jaw.stdout.splitlines()]
    assert all(set(d) == {"t", "value"} for d in rows)
    assert len(rows) == -(-hello().size // 160)
    values = [d["value"] for d in rows]
    assert values[0] == pytest.approx(-36.8699, abs=1e-3)  # shut: the jaw as drawn
    assert min(values) < -55  # open well toward its -68 degree limit while speaking


def test_any_rate_and_channels_are_read(tmp_path: Path) -> None:
    # the voice at 44.1 kHz in stereo: resampled and mixed, the same shapes come out
    import soundfile

    data, rate = soundfile.read(HELLO, dtype="float32")
    up = np.interp(
        np.arange(int(data.size * 44100 / rate)) * rate / 44100, np.arange(data.size), data
    )
    stereo = tmp_path / "stereo.wav"
    soundfile.write(stereo, np.stack([up, up], axis=1), 44100, subtype="FLOAT")
    ours = run_cli("lipsync", str(stereo), "--text", HELLO_TEXT, "-o", "-")
    base = run_cli("lipsync", str(HELLO), "--text", HELLO_TEXT, "-o", "-")
    assert ours.returncode == 0, ours.stderr
    a = [json.loads(x)["shape"] for x in ours.stdout.splitlines()]
    b = [json.loads(x)["shape"] for x in base.stdout.splitlines()]
    assert a[:6] == b[:6]


def test_the_jaw_range_and_rig_are_chosen(tmp_path: Path) -> None:
    jaw = run_cli("lipsync", str(HELLO), "--jaw", "--closed", "-40", "--open", "-50", "-o", "-")
    values = [json.loads(x)["value"] for x in jaw.stdout.splitlines()]
    assert values[0] == pytest.approx(-40.0) and min(values) >= -50.0 - 1e-6 and min(values) < -48


@pytest.mark.parametrize(
    "make, message",
    [
        (lambda d: d / "missing.wav", "no such file"),
        (lambda d: d, "is a folder"),
        (lambda d: _text(d / "notes.wav", "these are words, not sound\n"), "not an audio file"),
        (lambda d: write_wav(d / "empty.wav", np.zeros(0, np.int16)), "holds no sound"),
        (lambda d: _cut(d / "cut.wav"), "not an audio file"),
    ],
)
def test_bad_audio_is_one_line_and_nothing_is_written(tmp_path: Path, make, message: str) -> None:
    bad = make(tmp_path)
    out = tmp_path / "take.json"
    result = run_cli("lipsync", str(bad), "-o", str(out))
    assert result.returncode == 1
    assert result.stderr.count("\n") == 1 and message in result.stderr, result.stderr
    assert "Traceback" not in result.stderr and not out.exists()
    assert [p.name for p in tmp_path.iterdir() if p.name.startswith(".")] == []


def test_a_refusal_leaves_an_earlier_take_file_as_it_was(tmp_path: Path) -> None:
    out = tmp_path / "take.json"
    assert run_cli("lipsync", str(HELLO), "--jaw", "-o", str(out)).returncode == 0
    before = out.read_bytes()
    words = run_cli("lipsync", str(HELLO), "--text", "hello zzyzxq", "-o", str(out))
    assert words.returncode == 1 and "not in the English dictionary: zzyzxq" in words.stderr
    rig = run_cli("lipsync", str(HELLO), "--rig", "child", "-o", str(out))
    assert rig.returncode == 1 and "has no joint 'jaw'" in rig.stderr
    both = run_cli("lipsync", str(HELLO), "--jaw", "--text", "hello", "-o", str(out))
    assert both.returncode == 2 and "--text" in both.stderr
    assert out.read_bytes() == before
    show = tmp_path / "show.json"
    save_show(Show("s", load_rig("skull")), show)
    over = run_cli("lipsync", str(HELLO), "-o", str(show))
    assert over.returncode == 1 and "penpuppet show: not replaced" in over.stderr


def _text(path: Path, text: str) -> Path:
    path.write_text(text)
    return path


def _cut(path: Path) -> Path:
    path.write_bytes(HELLO.read_bytes()[:30])  # the header torn off part-way
    return path


def test_recorded_into_a_show_it_is_a_layer_like_any_other(tmp_path: Path) -> None:
    show = tmp_path / "talk.json"
    save_show_as(load_show("hello"), show)  # its voice goes along
    take_file = tmp_path / "mouth.json"
    said = run_cli(
        "lipsync", str(HELLO), "--text", HELLO_TEXT, "--show", str(show), "--record", str(show),
        "-o", str(take_file),
    )  # fmt: skip
    assert said.returncode == 0, said.stderr
    assert "into layer 'mouth'" in said.stderr
    jaw = run_cli("lipsync", str(HELLO), "--jaw", "--show", str(show), "--record", str(show),
                  "--at", "1.5")  # fmt: skip
    assert jaw.returncode == 0, jaw.stderr
    talk = load_show(show)
    layers = {layer.name: layer for layer in talk.layers}
    assert len(layers["mouth"].takes) == 2  # the new take overlays the bundled one
    assert layers["mouth"].takes[-1].samples.equals(load_take_file(take_file).take.samples)
    assert layers["jaw"].takes[0].start == 1.5 and layers["jaw"].mask == frozenset({"jaw"})
    assert not (tmp_path / "talk.json.journal").exists()
    assert run_cli("check", str(show)).returncode == 0
    # the loudness jaw on top overrides the mouth; muted, it leaves the jaw to the mouth again
    from dataclasses import replace

    from penpuppet.perform.layers import Composer

    jaw_at = 2 + talk.rig.index["jaw"]
    muted = [replace(x, mute=True) if x.name == "jaw" else x for x in talk.layers]
    without = [x for x in talk.layers if x.name != "jaw"]
    times = np.arange(1.6, 3.5, 0.05)  # before the mouth blends out at its end
    on = [talk.composer.values_at(t)[jaw_at] for t in times]
    off = [Composer(talk.rig, talk.key_sets, muted).values_at(t)[jaw_at] for t in times]
    gone = [Composer(talk.rig, talk.key_sets, without).values_at(t)[jaw_at] for t in times]
    assert off == gone and on != off


def test_recording_needs_a_show_and_somewhere_to_go() -> None:
    alone = run_cli("lipsync", str(HELLO), "--record", "x.json")
    assert alone.returncode == 2 and "--record: give --show" in alone.stderr
    nowhere = run_cli("lipsync", str(HELLO))
    assert nowhere.returncode == 2 and "say where the take goes" in nowhere.stderr
    both = run_cli("lipsync", str(HELLO), "--show", "hello", "--rig", "skull", "-o", "-")
    assert both.returncode == 2 and "--rig" in both.stderr
