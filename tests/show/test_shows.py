"""Show files: round trips and every malformation located (recording: test_journal.py)."""

from __future__ import annotations

import base64
import json
from pathlib import Path

import numpy as np
import pytest

from conftest import ROOT, run_cli
from penpuppet.fileio import FormatError
from penpuppet.pen.source import PenSettings
from penpuppet.puppet.model import Puppet
from penpuppet.show.codec import dumps_show, show_from_dict
from penpuppet.show.examples import BUILDERS
from penpuppet.show.files import load_show, save_show

LIBRARY = ROOT / "host" / "penpuppet" / "show" / "library"


@pytest.mark.parametrize("name", sorted(BUILDERS))
def test_bundled_shows_are_what_the_examples_build(name: str) -> None:
    assert (LIBRARY / f"{name}.json").read_text() == dumps_show(BUILDERS[name]())


@pytest.mark.parametrize("name", sorted(BUILDERS))
def test_a_bundled_show_loaded_saves_its_puppets_as_they_were(name: str) -> None:
    show = load_show(name)  # its puppets and pen settings read into their types, and back
    assert all(isinstance(p, Puppet) for p in show.puppet.values()) and show.puppet
    saved, bundled = (
        json.loads(dumps_show(show)),
        json.loads((LIBRARY / f"{name}.json").read_text()),
    )
    assert saved["puppet"] == bundled["puppet"] and saved.keys() == bundled.keys()


def test_pen_settings_are_read_into_their_type_and_saved_as_they_were() -> None:
    data = walk()
    for pen in ({}, {"hover": "tip"}, {"filter": None, "keep_aspect": False},
                {"filter": {"beta": 5.0}, "area": [0.5, 0.0, 1.0, 0.5]}):  # fmt: skip
        data["pen"] = pen
        show = show_from_dict(data)
        assert isinstance(show.pen, PenSettings)
        assert json.loads(dumps_show(show))["pen"] == pen
    assert show.pen.area == (0.5, 0.0, 1.0, 0.5) and show.pen.filter is not None
    assert show.pen.filter.beta == 5.0 and show.pen.filter.mincutoff == 1.0  # the default
    del data["pen"]
    assert show_from_dict(data).pen is None and "pen" not in json.loads(
        dumps_show(show_from_dict(data))
    )
    data["puppet"] = None
    assert (
        show_from_dict(data).puppet == {}
        and json.loads(dumps_show(show_from_dict(data)))["puppet"] is None
    )


def test_a_puppet_that_no_longer_fits_an_edited_rig_is_said_not_driven() -> None:
    from dataclasses import replace

    from penpuppet.puppet.files import puppet_for
    from penpuppet.rig import Joint, Rig

    show = load_show("walk")
    rig = show.rig
    renamed = Rig(
        rig.name,
        tuple(
            Joint("elbow", j.x, j.y, j.limits_deg) if j.name == "elbow_l" else j for j in rig.joints
        ),
        tuple(tuple("elbow" if n == "elbow_l" else n for n in link) for link in rig.links),
        rig.root,
    )
    edited = replace(show, rig=renamed)  # as the app edits the drawing under a loaded show
    with pytest.raises(
        FormatError, match=r"\$\.puppet\.pca9685\.channels\[\d+\]\.drive: 'elbow_l' is not a joint"
    ):
        puppet_for(edited.rig, "pca9685", edited.puppet)
    assert puppet_for(show.rig, "pca9685", show.puppet) is show.puppet["pca9685"]


@pytest.mark.parametrize("name", sorted(BUILDERS))
def test_a_show_survives_save_and_load(name: str, tmp_path: Path) -> None:
    show = load_show(name)
    path = tmp_path / "copy.json"
    save_show(show, path)
    again = load_show(path)
    assert dumps_show(again) == dumps_show(show)
    for a, b in zip(show.layers, again.layers, strict=True):
        for ta, tb in zip(a.takes, b.takes, strict=True):
            assert ta.samples.equals(tb.samples)
    times = np.linspace(0, show.duration, 50)
    for t in times:
        assert again.composer.values_at(t) == pytest.approx(show.composer.values_at(t), abs=1e-12)


def problems(data: object) -> list[str]:
    with pytest.raises(FormatError) as err:
        show_from_dict(data, "bad.json")
    return [str(p) for p in err.value.problems]


def walk() -> dict:
    return json.loads(dumps_show(load_show("walk")))


def test_wrong_types_and_unknown_names_are_located() -> None:
    data = walk()
    data["layers"][0]["mask"].append("paw")
    data["layers"][0]["weight"] = "heavy"
    data["layers"][1]["takes"][0]["joint"] = "tail"
    data["key_sets"][0]["keys"][0]["pose"]["angles_deg"]["wing"] = 3
    data["key_sets"][0]["interpolator"] = "cubic"
    data["layers"][0]["takes"][0]["key_set"] = "nope"
    assert problems(data) == [
        "$.key_sets[0].interpolator: expected one of linear-xy, rbf, got 'cubic'",
        "$.key_sets[0].keys[0].pose.angles_deg.wing: not a joint of rig 'child'",
        "$.layers[0].mask[8]: 'paw' is not a channel of rig 'child' "
        "(root_x, root_y or a joint name)",
        "$.layers[0].weight: expected a number from 0 to 1, got a string",
        "$.layers[0].takes[0].key_set: no key set named 'nope' in this show",
        "$.layers[1].takes[0].joint: 'tail' is not a joint of rig 'child'",
    ]


def test_duplicates_are_located() -> None:
    data = walk()
    data["key_sets"][0]["keys"].append(data["key_sets"][0]["keys"][0])
    data["layers"].append(data["layers"][0])
    data["key_sets"].append(data["key_sets"][0])
    got = problems(data)
    assert (
        "$.key_sets[0].keys[2]: duplicate key: block [0, 1] is bound twice "
        "(first at $.key_sets[0].keys[0])" in got
    )
    assert "$.key_sets[1].name: duplicate key set name 'stride' (first at $.key_sets[0])" in got
    assert "$.layers[2].name: duplicate layer name 'limbs' (first at $.layers[0])" in got


def test_broken_samples_are_located() -> None:
    data = walk()
    samples = data["layers"][0]["takes"][0]["samples"]
    t = np.frombuffer(base64.b64decode(samples["t"]), "<f8").copy()
    t[7] = t[6]
    samples["t"] = base64.b64encode(t.tobytes()).decode()
    p = np.frombuffer(base64.b64decode(samples["pressure"]), "<f4").copy()
    p[3] = 1.5
    samples["pressure"] = base64.b64encode(p.tobytes()).decode()
    samples["x"] = samples["x"][:-8]
    other = data["layers"][1]["takes"][0]["samples"]
    other["y"] = "!!! not base64 !!!"
    other["count"] = 0
    got = problems(data)
    assert got == [
        "$.layers[0].takes[0].samples.x: holds 399 values, count says 401",
        "$.layers[1].takes[0].samples.count: expected a whole number of samples (1 or more), got 0",
    ]
    samples["x"] = (
        data and json.loads(dumps_show(load_show("walk")))["layers"][0]["takes"][0]["samples"]["x"]
    )
    other["count"], other["y"] = 401, "!!! not base64 !!!"
    assert problems(data) == [
        "$.layers[0].takes[0].samples.t: sample 7 is not later than sample 6",
        "$.layers[0].takes[0].samples.pressure: sample 3 is outside 0..1",
        "$.layers[1].takes[0].samples.y: not valid base64",
    ]


def test_header_rig_and_puppet_problems() -> None:
    assert problems({"format": "penpuppet-rig"}) == [
        "$.format: expected 'penpuppet-show', got 'penpuppet-rig'"
    ]
    data = walk()
    data["rig"]["links"].append(["hand_l", "foot_l"])
    data["puppet"] = 5
    got = problems(data)
    assert got[0].startswith("$.rig.links[11]: closes a cycle: hand_l - elbow_l - shoulders")
    assert got[-1] == "$.puppet: expected an object or null, got a number"


def test_truncated_and_garbage_files_fail_cleanly(tmp_path: Path) -> None:
    text = (LIBRARY / "walk.json").read_text()
    for name, content in (("cut.json", text[: len(text) // 2]), ("junk.json", "\x00\x01 hello")):
        path = tmp_path / name
        path.write_text(content)
        result = run_cli("check", str(path))
        assert result.returncode == 1 and "Traceback" not in result.stderr
        assert f"{path}: line" in result.stderr and "invalid JSON" in result.stderr


def test_check_reports_every_problem_of_a_show(tmp_path: Path) -> None:
    data = walk()
    data["layers"][0]["mode"] = "multiply"
    data["key_sets"][0]["panel"] = [0, 3]
    path = tmp_path / "bad.json"
    path.write_text(json.dumps(data))
    result = run_cli("check", str(path))
    assert result.returncode == 1 and "Traceback" not in result.stderr
    assert f"{path}: $.key_sets[0].panel: expected [columns, rows], each 1 to 64" in result.stderr
    assert (
        f"{path}: $.layers[0].mode: expected one of override, additive, got 'multiply'"
        in result.stderr
    )
    ok = run_cli("check", "long-jump")
    assert ok.returncode == 0 and "show 'long-jump'" in ok.stdout


def test_version_1_shows_play_as_they_did_and_version_2_says_what_a_layer_holds() -> None:
    data = walk()
    assert data["version"] == 3 and all(layer["hold"] == "none" for layer in data["layers"])
    old = json.loads(json.dumps(data))
    old["version"] = 1
    for layer in old["layers"]:
        del layer["hold"]
    assert {layer.hold for layer in show_from_dict(old).layers} == {"both"}  # as they played
    del data["layers"][0]["hold"]
    assert show_from_dict(data).layers[0].hold == "none"  # version 2's default
    data["layers"][0]["hold"] = "sometimes"
    with pytest.raises(FormatError, match=r"\$\.layers\[0\]\.hold: expected one of none, first"):
        show_from_dict(data)
    old["layers"][0]["hold"] = "last"
    with pytest.raises(FormatError, match="a version 1 show has no hold"):
        show_from_dict(old)


def test_a_take_appended_on_a_new_layer_leaves_the_earlier_show_alone(tmp_path: Path) -> None:
    # issue 15: the new layer held its first value from t = 0, freezing those joints
    trace = tmp_path / "pen.jsonl"
    trace.write_text("".join(f'{{"t": {k / 50}, "x": 0.9, "y": 0.2}}\n' for k in range(50)))
    out = tmp_path / "more.json"
    result = run_cli(
        "live", "--pen", f"trace:{trace}", "--show", "walk", "--layer", "extra",
        "--record", str(out), "--fast",
    )  # fmt: skip
    assert result.returncode == 0, result.stderr
    before, after = load_show("walk"), load_show(out)
    assert after.layer("extra").takes[0].start == before.duration  # appended at the end
    for t in (0.0, 1.3, 3.5):  # the show before the take is as it was
        assert after.composer.pose_at(t).values == pytest.approx(before.composer.pose_at(t).values)
    moved = after.composer.pose_at(before.duration + 0.5).values
    assert moved != pytest.approx(before.composer.pose_at(before.duration).values)


def test_a_layers_colour_is_kept_and_a_bad_one_is_located(tmp_path: Path) -> None:
    data = walk()
    assert all("colour" not in layer for layer in data["layers"])  # (none: by its place)
    data["layers"][1]["colour"] = "#E8743A"
    show = show_from_dict(data)
    assert [x.colour for x in show.layers] == [None, "#e8743a"]
    save_show(show, tmp_path / "coloured.json")
    saved = json.loads((tmp_path / "coloured.json").read_text())
    assert [x.get("colour") for x in saved["layers"]] == [None, "#e8743a"]
    assert "colour" not in saved["layers"][0]  # an unset colour is not written
    data["layers"][0]["colour"] = "orange"
    with pytest.raises(
        FormatError, match=r"\$\.layers\[0\]\.colour: expected a colour as '#rrggbb'"
    ):
        show_from_dict(data)
