"""Rig and pose files: exact round trips, and bad files rejected with every problem located."""

from __future__ import annotations

import json
import math
from pathlib import Path

import pytest

from conftest import ROOT
from penpuppet.fileio import FormatError, dumps
from penpuppet.rig import load_rig, rig_from_dict, rig_to_dict, save_rig
from penpuppet.rig.files import library_names, load_pose, pose_from_dict, pose_to_dict

LIBRARY = ROOT / "host" / "penpuppet" / "rig" / "library"


@pytest.mark.parametrize("name", ["child", "dog", "snake", "shadow", "skull"])
def test_bundled_rigs_round_trip_byte_for_byte(name: str, tmp_path: Path) -> None:
    rig = load_rig(name)
    out = tmp_path / f"{name}.json"
    save_rig(rig, out)
    assert out.read_bytes() == (LIBRARY / f"{name}.json").read_bytes()
    again = load_rig(out)
    assert again == rig
    assert again.rest == rig.rest


def test_a_hand_written_rig_reads_and_writes_canonically(tmp_path: Path) -> None:
    text = """{"format":"penpuppet-rig","version":1,"name":"stick","root":"a",
      "joints":[{"name":"a","x":0,"y":0},{"name":"b","x":1,"y":2,"limits":[-90,90]}],
      "links":[["a","b"]]}"""
    path = tmp_path / "stick.json"
    path.write_text(text)
    rig = load_rig(path)
    assert rig.joints[1].limits_deg == (-90.0, 90.0)
    save_rig(rig, path)
    first = path.read_text()
    save_rig(load_rig(path), path)
    assert path.read_text() == first
    assert json.loads(first) == rig_to_dict(rig)


def bad(data: object) -> list[str]:
    with pytest.raises(FormatError) as err:
        rig_from_dict(data, "test.json")
    assert err.value.source == "test.json"
    return [str(p) for p in err.value.problems]


def minimal() -> dict:
    return {
        "format": "penpuppet-rig",
        "version": 1,
        "name": "stick",
        "root": "a",
        "joints": [{"name": "a", "x": 0, "y": 0}, {"name": "b", "x": 1, "y": 0}],
        "links": [["a", "b"]],
    }


def test_wrong_types_are_located_by_json_path() -> None:
    data = minimal()
    data["joints"][1]["x"] = "1"
    data["joints"][0]["limits"] = [1]
    data["links"].append(["a"])
    data["name"] = 3
    data["colour"] = "red"
    assert bad(data) == [
        "$.colour: unknown key",
        "$.name: expected a string, got a number",
        "$.joints[0].limits: expected [min, max] in degrees",
        "$.joints[1].x: expected a finite number, got a string",
        "$.links[1]: expected [joint name, joint name]",
    ]


def test_header_problems() -> None:
    assert bad([1, 2]) == ["$: expected a penpuppet-rig object, got a list"]
    assert bad({**minimal(), "format": "penpuppet-show"}) == [
        "$.format: expected 'penpuppet-rig', got 'penpuppet-show'"
    ]
    assert bad({**minimal(), "version": 7}) == [
        "$.version: version 7 is newer than this penpuppet reads (1)"
    ]
    assert bad({**minimal(), "version": True}) == ["$.version: expected a whole number, got True"]


def test_booleans_and_non_finite_numbers_are_not_coordinates() -> None:
    data = minimal()
    data["joints"][0]["x"] = True
    data["joints"][1]["y"] = math.inf
    assert bad(data) == [
        "$.joints[0].x: expected a finite number, got true/false",
        "$.joints[1].y: expected a finite number, got a number",
    ]


def test_graph_problems_carry_the_file_name() -> None:
    data = minimal()
    data["joints"].append({"name": "c", "x": 5, "y": 5})
    data["links"].append(["b", "c"])
    data["links"].append(["c", "a"])
    assert bad(data) == ["$.links[2]: closes a cycle: c - b - a - c"]


def test_unreadable_files(tmp_path: Path) -> None:
    cases = {
        "truncated.json": b'{"format": "penpuppet-rig", "version": 1, "joi',
        "binary.json": b"\xff\xfe\x00garbage",
        "empty.json": b"",
    }
    for name, raw in cases.items():
        (tmp_path / name).write_bytes(raw)
        with pytest.raises(FormatError) as err:
            load_rig(tmp_path / name)
        assert str(tmp_path / name) in str(err.value)
    with pytest.raises(FormatError, match="line 1 column 43: invalid JSON"):
        load_rig(tmp_path / "truncated.json")
    with pytest.raises(FormatError, match="not UTF-8"):
        load_rig(tmp_path / "binary.json")
    with pytest.raises(FormatError, match="no such file"):
        load_rig(tmp_path / "missing.json")
    with pytest.raises(FormatError, match="no bundled rig of that name"):
        load_rig("unicorn")


def test_a_failed_save_leaves_the_old_file_whole(tmp_path: Path, monkeypatch) -> None:
    rig = load_rig("child")
    path = tmp_path / "child.json"
    save_rig(rig, path)
    before = path.read_bytes()
    import penpuppet.fileio.atomic as atomic

    def boom(*args: object) -> None:
        raise OSError("disk full")

    monkeypatch.setattr(atomic.os, "fsync", boom)
    with pytest.raises((OSError, atomic.FileProblem), match="disk full"):  # one clear line
        save_rig(load_rig("dog"), path)
    assert path.read_bytes() == before
    assert [p.name for p in tmp_path.iterdir()] == ["child.json"]  # no temporary left behind


def test_poses_round_trip_through_degrees(tmp_path: Path) -> None:
    rig = load_rig("child")
    from penpuppet.rig import solve_ik

    pose = solve_ik(rig, rig.rest, {"hand_l": (-30.0, -20.0)}).pose
    path = tmp_path / "pose.json"
    path.write_text(dumps(pose_to_dict(rig, pose)))
    back = load_pose(rig, path)
    assert back.values == pytest.approx(pose.values, abs=1e-12)
    # angles left out keep the rest angles
    partial = pose_from_dict(rig, {"format": "penpuppet-pose", "version": 1, "angles_deg": {}})
    assert partial == rig.rest


def test_bad_poses() -> None:
    rig = load_rig("child")
    with pytest.raises(FormatError) as err:
        pose_from_dict(
            rig,
            {
                "format": "penpuppet-pose",
                "version": 1,
                "root": [0],
                "angles_deg": {"paw": 1, "head": "up"},
            },
        )
    assert [str(p) for p in err.value.problems] == [
        "$.root: expected [x, y]",
        "$.angles_deg.paw: not a joint of rig 'child'",
        "$.angles_deg.head: expected a finite number, got a string",
    ]


def test_library_lists_the_bundled_rigs() -> None:
    assert library_names() == ["child", "dog", "shadow", "skull", "snake"]
