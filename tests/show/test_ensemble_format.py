"""Shows of several characters (format version 4): each character's rig, key sets, layers,
puppets, skins and cues with its place on the stage, one sound for them all; saved and read
back as saved, every problem at its JSON path; a show of one character is still saved as
version 3, and versions 1 to 3 read as one character named for the show."""

from __future__ import annotations

import json
from dataclasses import replace
from pathlib import Path
from typing import Any

import pytest

from conftest import run_cli
from penpuppet.fileio import FileProblem, FormatError
from penpuppet.puppet.files import save_puppet
from penpuppet.show.codec import show_to_dict
from penpuppet.show.ensemble import dumps_ensemble, ensemble_from_dict, ensemble_to_dict
from penpuppet.show.files import (
    load_ensemble,
    load_ensemble_file,
    load_show,
    save_ensemble,
    save_show,
)
from penpuppet.show.model import AudioTrack, Character, Ensemble, Placement


def duet() -> Ensemble:
    shadow = replace(load_show("shadow-play"), name="shadow")
    skull = replace(load_show("hello"), name="skull", audio=())
    return Ensemble(
        "duet",
        (Character(shadow, Placement((-3.0, 0.5), 0.8)), Character(skull, Placement((2.0, 0.0)))),
        (AudioTrack("hello.wav", 0.25, -2.0),),
    )


def duet_dict() -> dict[str, Any]:
    return ensemble_to_dict(duet())


def problems(data: Any) -> list[str]:
    with pytest.raises(FormatError) as e:
        ensemble_from_dict(data, "duet.json")
    return [str(p) for p in e.value.problems]


def test_several_characters_save_as_version_4_and_load_again_as_saved(tmp_path: Path) -> None:
    show = duet()
    save_ensemble(show, tmp_path / "duet.json")
    data = json.loads((tmp_path / "duet.json").read_text())
    assert data["version"] == 4 and data["name"] == "duet"
    assert [c["name"] for c in data["characters"]] == ["shadow", "skull"]
    assert data["characters"][0]["place"] == {"offset": [-3.0, 0.5], "scale": 0.8}
    assert data["audio"] == [{"file": "hello.wav", "offset": 0.25, "gain_db": -2.0, "mute": False}]
    assert "audio" not in data["characters"][1] and "rig" not in data
    again = load_ensemble_file(tmp_path / "duet.json")
    assert dumps_ensemble(again) == dumps_ensemble(show)
    assert again.names == ("shadow", "skull") and again.audio == show.audio
    assert again.character("shadow").place == Placement((-3.0, 0.5), 0.8)
    assert again.character("skull").show.cues == ()  # each its own: the skull has none
    assert [c.name for c in again.character("shadow").show.cues] == ["stand", "wave", "bow"]
    assert again.duration == max(c.show.duration for c in show.characters)
    assert again.solo() is None


def test_a_show_of_one_character_saves_as_version_3_as_before(tmp_path: Path) -> None:
    hello = load_show("hello")
    save_show(hello, tmp_path / "a.json")
    save_ensemble(Ensemble.of(hello), tmp_path / "b.json")
    assert (tmp_path / "a.json").read_bytes() == (tmp_path / "b.json").read_bytes()
    assert json.loads((tmp_path / "a.json").read_text())["version"] == 3
    assert ensemble_to_dict(Ensemble.of(hello)) == show_to_dict(hello)


@pytest.mark.parametrize("version", [1, 2, 3])
def test_older_versions_read_as_one_character_named_for_the_show(version: int) -> None:
    data = show_to_dict(load_show("walk"))
    data["version"] = version
    if version == 1:
        for layer in data["layers"]:
            del layer["hold"]
    show = ensemble_from_dict(data)
    assert show.names == ("walk",) and show.name == "walk"
    assert show.characters[0].place == Placement()
    solo = show.solo()
    assert solo is not None and solo.duration == load_show("walk").duration


def test_a_character_of_its_own_name_or_place_is_kept_as_version_4(tmp_path: Path) -> None:
    walk = load_show("walk")
    for one in (
        Ensemble("stage", (Character(walk),)),
        Ensemble("walk", (Character(walk, Placement((1.0, 0.0))),)),
    ):
        save_ensemble(one, tmp_path / "one.json")
        again = load_ensemble_file(tmp_path / "one.json")
        assert json.loads((tmp_path / "one.json").read_text())["version"] == 4
        assert again.characters[0].place == one.characters[0].place and again.name == one.name


def test_one_character_commands_refuse_a_show_of_several_naming_them(tmp_path: Path) -> None:
    save_ensemble(duet(), tmp_path / "duet.json")
    with pytest.raises(FormatError) as e:
        load_show(tmp_path / "duet.json")
    assert str(e.value.problems[0]) == (
        "$.characters: 2 characters (shadow, skull): this takes a show of one character "
        "(only play, live, serve and check read more)"
    )
    assert load_ensemble(tmp_path / "duet.json").names == ("shadow", "skull")


def test_a_puppet_file_is_named_again_and_stays_in_the_show_folder(tmp_path: Path) -> None:
    show = duet()
    shadow = show.characters[0].show
    (tmp_path / "puppets").mkdir()
    save_puppet(shadow.puppet["feetech"], "shadow", tmp_path / "puppets" / "shadow.json")
    data = ensemble_to_dict(show)
    data["characters"][0]["puppet"]["feetech"] = "puppets/shadow.json"
    (tmp_path / "duet.json").write_text(json.dumps(data))
    again = load_ensemble_file(tmp_path / "duet.json")
    assert again.characters[0].show.puppet_files == {"feetech": "puppets/shadow.json"}
    save_ensemble(again, tmp_path / "again.json")
    saved = json.loads((tmp_path / "again.json").read_text())
    assert saved["characters"][0]["puppet"]["feetech"] == "puppets/shadow.json"
    data["characters"][0]["puppet"]["feetech"] = "../shadow.json"
    assert problems(data)[0] == (
        "$.characters[0].puppet.feetech: a puppet file must be inside the show's folder (no '..')"
    )


def test_problems_are_named_at_their_character() -> None:
    data = duet_dict()
    data["characters"][1]["layers"][0]["mode"] = "loud"
    data["characters"][0]["key_sets"][0]["panel"] = [0, 1]
    assert problems(data) == [
        "$.characters[0].key_sets[0].panel: expected [columns, rows], each 1 to 64",
        "$.characters[1].layers[0].mode: expected one of override, additive, got 'loud'",
    ]


def test_bad_stages_are_refused_with_their_place() -> None:
    data = duet_dict()
    data["characters"][1]["name"] = "shadow"
    data["characters"][0]["place"] = {"offset": [1.0], "scale": 0.0, "turn": 3}
    data["characters"][1]["audio"] = []
    data["rig"] = {}
    assert problems(data) == [
        "$.rig: unknown key",
        "$.characters[0].place.turn: unknown key",
        "$.characters[0].place.offset: expected [x, y]",
        "$.characters[0].place.scale: expected a number from 0.001 to 1000, got 0",
        "$.characters[1].name: duplicate character name 'shadow' (first at $.characters[0])",
        "$.characters[1].audio: unknown key",
    ]
    assert problems({**duet_dict(), "characters": []}) == [
        "$.characters: a show has at least one character"
    ]
    assert problems({**duet_dict(), "characters": None}) == [
        "$.characters: expected a list, got null"
    ]
    assert problems({**duet_dict(), "characters": [3]}) == [
        "$.characters[0]: expected an object, got a number"
    ]
    assert problems({**duet_dict(), "version": 5}) == [
        "$.version: version 5 is newer than this penpuppet reads (4)"
    ]
    old = show_to_dict(load_show("walk"))
    assert problems({**old, "characters": []}) == ["$.characters: unknown key"]


def test_check_tells_each_character_and_finds_its_problems(tmp_path: Path) -> None:
    data = duet_dict()
    data["characters"][1]["skins"] = [{"link": ["hinge", "jaw"], "image": "jaw.png"}]
    del data["audio"]
    (tmp_path / "duet.json").write_text(json.dumps(data))
    checked = run_cli("check", str(tmp_path / "duet.json"))
    assert checked.returncode == 0, checked.stderr
    lines = checked.stdout.splitlines()
    assert lines[0] == f"{tmp_path / 'duet.json'}: show 'duet', 2 characters"
    assert lines[1].startswith("  'shadow' at (-3, 0.5) x0.8: rig 'shadow', ")
    assert lines[2].startswith("  'skull' at (2, 0) x1: rig 'skull', ")
    assert checked.stderr == (
        f"penpuppet: warning: {tmp_path / 'duet.json'}: "
        "$.characters[1].skins[0].image: jaw.png: not there (drawn without it)\n"
    )
    (tmp_path / "jaw.png").write_bytes(b"not a png")
    assert run_cli("check", str(tmp_path / "duet.json")).returncode == 1


def test_one_character_is_never_saved_over_a_show_of_several(tmp_path: Path) -> None:
    path = tmp_path / "duet.json"
    save_ensemble(duet(), path)
    before = path.read_bytes()
    with pytest.raises(FileProblem) as e:
        save_show(load_show("walk"), path)
    assert "holds a show of 2 characters (shadow, skull): one character saved over it" in str(
        e.value
    )
    assert path.read_bytes() == before
    save_ensemble(duet(), path)  # the whole show may be saved there, and a show of one
    save_show(load_show("walk"), tmp_path / "walk.json")  # over a show of one, as ever
    save_show(load_show("walk"), tmp_path / "walk.json")


def test_the_bundled_duet_is_as_its_builder_makes_it_and_the_app_lists_it_not() -> None:
    from penpuppet.show.examples import ENSEMBLES
    from penpuppet.show.files import SHOWS, library_names

    assert SHOWS.path("duet") is None  # a bundled name, not a file here
    library = Path(__file__).parents[2] / "host" / "penpuppet" / "show" / "library"
    assert (library / "duet.json").read_text() == dumps_ensemble(ENSEMBLES["duet"]())
    duet_show = load_ensemble("duet")
    assert duet_show.names == ("shadow", "skull") and duet_show.duration == 6.4
    assert "duet" in library_names() and "duet" not in library_names(one_character=True)
    assert set(library_names(one_character=True)) == set(library_names()) - {"duet"}
