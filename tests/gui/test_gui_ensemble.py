"""The app and a show of several characters: it edits one character, so it refuses to open
such a show (a line naming its characters) and never saves one character over it; a show of
one opens and saves as before."""

from __future__ import annotations

import os
from dataclasses import replace
from pathlib import Path

import pytest

os.environ.setdefault("QT_QPA_PLATFORM", "offscreen")
pytest.importorskip("PySide6")
pytest.importorskip("pytestqt")

from penpuppet.gui import file_actions
from penpuppet.gui.window import make_window
from penpuppet.show.codec import dumps_show
from penpuppet.show.files import load_ensemble_file, load_show, save_ensemble
from penpuppet.show.model import Character, Ensemble, Placement


def duet(path: Path) -> bytes:
    shadow = replace(load_show("shadow-play"), name="shadow")
    skull = replace(load_show("hello"), name="skull", audio=())
    save_ensemble(
        Ensemble("duet", (Character(shadow), Character(skull, Placement((3.0, 0.0))))), path
    )
    return path.read_bytes()


def test_the_app_refuses_a_show_of_several_and_never_saves_over_one(
    qtbot, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    path = tmp_path / "duet.json"
    before = duet(path)
    warned: list[str] = []
    monkeypatch.setattr(
        file_actions.QMessageBox, "warning", lambda _w, _t, text: warned.append(text)
    )
    window = make_window(load_show("walk"))
    qtbot.addWidget(window)
    kept = dumps_show(window.session.show)
    assert not window.open_path(str(path), asked=True)
    assert (
        warned and "2 characters (shadow, skull): this takes a show of one character" in (warned[0])
    )
    assert dumps_show(window.session.show) == kept  # what was open stays open
    said: list[str] = []
    monkeypatch.setattr(window, "say", said.append)
    assert not window.save_to(path)  # the walk over the duet: refused, the file untouched
    assert said[-1].startswith(f"cannot save {path}: ") and "would lose the others" in said[-1]
    assert path.read_bytes() == before and load_ensemble_file(path).names == ("shadow", "skull")
    assert not (tmp_path / "duet-images").exists()
    # a show of one opens and saves as it always did
    mine = tmp_path / "walk.json"
    assert window.save_to(mine) and window.open_path(str(mine), asked=True)
    assert dumps_show(window.session.show) == kept == dumps_show(load_show(mine))
