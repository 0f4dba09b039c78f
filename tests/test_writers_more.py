"""The writers, attacked again: a penpuppet file replaced by a writer of another kind, stray
temp files after a kill, a PNG export that is not whole, an ignored folder fsync error,
duplicate JSON keys, a two-line ffmpeg message."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from penpuppet import export
from penpuppet.cli import main
from penpuppet.fileio import FileProblem, write_atomic
from penpuppet.show.files import load_show, save_show

SHORT = load_show("walk")


def cli(capsys: pytest.CaptureFixture[str], *args: str) -> tuple[int, str, str]:
    code = main(list(args))
    out, err = capsys.readouterr()
    assert "Traceback" not in err
    return code, out, err


# -- 6: a penpuppet file is replaced only by a writer of its own kind ---------------------------


def test_a_journal_is_never_replaced_by_any_writer(tmp_path, capsys) -> None:
    journal = tmp_path / "r.json.journal"
    journal.write_text('{"format": "penpuppet-journal", "version": 1}\n[0.0, 0.5]\n')
    before = journal.read_bytes()
    for fmt in ("csv", "gif"):
        code, _, err = cli(capsys, "export", "walk", "--format", fmt, "-o", str(journal))
        assert code == 1 and str(journal) in err and "journal" in err
    new = tmp_path / "new.json.journal"  # not even a new one: only the recorder makes them
    with pytest.raises(FileProblem, match="journal"):
        write_atomic(new, "x")
    with pytest.raises(FileProblem, match="journal"):
        save_show(SHORT, journal)
    assert journal.read_bytes() == before and not new.exists()
    assert sorted(p.name for p in tmp_path.iterdir()) == ["r.json.journal"]


def test_a_show_is_not_replaced_by_an_export_or_a_picture(tmp_path, capsys) -> None:
    show = tmp_path / "SHOW.json"
    save_show(SHORT, show)
    before = show.read_bytes()
    for fmt in ("csv", "gif"):
        code, _, err = cli(capsys, "export", "walk", "--format", fmt, "-o", str(show))
        assert code == 1, err
        assert f"{show}: is a penpuppet show: not replaced by a {fmt} export" in err
    code, _, err = cli(capsys, "ik", "child", "--png", str(show))
    assert code == 1 and str(show) in err and "is a penpuppet show" in err
    with pytest.raises(FileProblem, match="is a penpuppet show: not replaced"):
        write_atomic(show, "plain text")
    assert show.read_bytes() == before
    save_show(SHORT, show)  # a show writer replaces a show
    assert show.read_bytes() == before


def test_each_penpuppet_writer_replaces_its_own_kind_only(tmp_path: Path) -> None:
    from penpuppet.puppet import puppet_for
    from penpuppet.puppet.files import save_puppet
    from penpuppet.rig import load_rig
    from penpuppet.rig.files import save_rig

    rig = load_rig("child")
    writers = {
        "show": lambda p: save_show(SHORT, p),
        "rig": lambda p: save_rig(rig, p),
        "puppet": lambda p: save_puppet(puppet_for(rig, "pca9685", None), "child", p),
    }
    for kind, write in writers.items():
        path = tmp_path / f"{kind}.json"
        write(path)
        write(path)  # its own kind: replaced
        for other, write_other in writers.items():
            if other != kind:
                with pytest.raises(FileProblem, match=f"is a penpuppet {kind}: not replaced"):
                    write_other(path)
        assert json.loads(path.read_text())["format"] == f"penpuppet-{kind}"


def test_a_file_that_only_mentions_penpuppet_is_replaced(tmp_path: Path) -> None:
    notes = tmp_path / "notes.txt"
    notes.write_text('my notes: "format": "penpuppet-show" is what a show says\n')
    other = tmp_path / "other.json"
    other.write_text('{"format": "something-else", "note": "penpuppet-show"}')
    for path in (notes, other):
        export.export_csv(SHORT, path, 2.0)
        assert path.read_text().startswith("t,")
