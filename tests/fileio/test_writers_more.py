"""The writers, attacked again: a penpuppet file replaced by a writer of another kind, stray
temp files after a kill, a PNG export that is not whole, an ignored folder fsync error,
duplicate JSON keys, a two-line ffmpeg message."""

from __future__ import annotations

import errno
import fcntl
import json
import os
import signal
import stat
import subprocess
import sys
import time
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
    from penpuppet.puppet.files import puppet_for, save_puppet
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


# -- 1: a PNG export is whole or not at all ----------------------------------------------------


def _frame_set(folder: Path) -> dict[str, bytes]:
    return {p.name: p.read_bytes() for p in sorted(folder.glob("frame_*.png"))}


def _made_by(folder: Path) -> set[str]:
    """Which shows the frames in ``folder`` come from (their FRAME_MARK chunk says)."""
    from PIL import Image

    shows = set()
    for p in folder.glob("frame_*.png"):
        with Image.open(p) as img:
            shows.add(img.text[export.FRAME_MARK])
    return shows


def _temps(folder: Path) -> list[str]:
    return sorted(p.name for p in folder.iterdir() if p.name.startswith("."))


def test_a_png_export_killed_while_rendering_leaves_the_old_frames(tmp_path: Path) -> None:
    frames = tmp_path / "frames"
    export.export_png(SHORT, frames, 1.0, (64, 48))
    old = _frame_set(frames)
    assert len(old) == 5
    cmd = [sys.executable, "-m", "penpuppet", "export", "long-jump", "--format", "png",
           "-o", str(frames), "--fps", "200", "--size", "320x240"]  # fmt: skip
    proc = subprocess.Popen(cmd, stderr=subprocess.DEVNULL)
    try:
        deadline = time.monotonic() + 60  # a bound for a broken test, not a measurement
        rendered = 0
        while proc.poll() is None and time.monotonic() < deadline:
            rendered = sum(len(list(d.glob("frame_*.png"))) for d in frames.glob(".*"))
            if rendered >= 5:
                break
            time.sleep(0.01)
        proc.send_signal(signal.SIGKILL)
    finally:
        proc.wait()
    assert rendered >= 5, "the export ended before it was killed"
    assert _frame_set(frames) == old  # the old set, whole
    assert len(_temps(frames)) == 1  # the dead export's temp folder, until the next export
    export.export_png(SHORT, frames, 2.0, (64, 48))
    assert len(_frame_set(frames)) == 9 and _temps(frames) == []


def test_a_png_export_failing_midway_leaves_the_old_frames(tmp_path, monkeypatch) -> None:
    frames = tmp_path / "frames"
    export.export_png(SHORT, frames, 1.0, (64, 48))
    (frames / "notes.txt").write_text("mine")
    old = _frame_set(frames)
    calls = []
    real_fsync = os.fsync

    def full_disk(fd: int) -> None:
        calls.append(fd)
        if len(calls) == 4:
            raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))
        real_fsync(fd)

    monkeypatch.setattr(os, "fsync", full_disk)
    with pytest.raises(FileProblem, match=f"{frames}: .*No space left on device"):
        export.export_png(load_show("long-jump"), frames, 10.0, (64, 48))
    monkeypatch.undo()
    assert _frame_set(frames) == old and _temps(frames) == []
    assert sorted(p.name for p in frames.iterdir()) == [*old, "notes.txt"]


def test_a_png_export_into_a_new_folder_that_fails_leaves_no_folder(tmp_path, monkeypatch):
    def full_disk(fd: int) -> None:
        raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))

    monkeypatch.setattr(os, "fsync", full_disk)
    with pytest.raises(FileProblem, match="No space left"):
        export.export_png(SHORT, tmp_path / "new", 1.0, (64, 48))
    assert list(tmp_path.iterdir()) == []


def test_two_png_exports_to_one_folder_at_once_leave_one_whole_set(tmp_path: Path) -> None:
    frames = tmp_path / "frames"
    counts = {}
    procs = []
    for name in ("walk", "long-jump"):  # the second starts while the first renders
        counts[name] = len(export.frame_times(load_show(name), 50.0))
        cmd = [sys.executable, "-m", "penpuppet", "export", name, "--format", "png",
               "-o", str(frames), "--fps", "50", "--size", "64x48"]  # fmt: skip
        procs.append(subprocess.Popen(cmd, stderr=subprocess.PIPE, text=True))
        deadline = time.monotonic() + 60  # a bound for a broken test, not a measurement
        while procs[0].poll() is None and time.monotonic() < deadline:
            if frames.exists() and len(list(frames.rglob("frame_*.png"))) >= 10:
                break
            time.sleep(0.01)
    for proc in procs:
        assert proc.wait() == 0, proc.stderr.read() if proc.stderr else ""
    made = _made_by(frames)
    assert len(made) == 1, made  # one show's frames, not a mix
    (show,) = made
    names = sorted(p.name for p in frames.iterdir())
    assert names == [f"frame_{k:05d}.png" for k in range(counts[show])]


# -- 2: a killed writer's temp file or folder is swept by the next write -------------------------


def _planted(folder: Path, name: str, folder_temp: bool = False) -> Path:
    path = folder / name
    if folder_temp:
        path.mkdir()
        (path / ".lock").write_bytes(b"")
        (path / "frame_00000.png").write_bytes(b"a frame of a dead export")
    else:
        path.write_bytes(b"half of a dead writer's file")
    return path


def test_stale_temp_files_of_dead_writers_are_removed_and_live_ones_kept(tmp_path) -> None:
    for target, suffix, write in [
        ("out.csv", "tmp", lambda p: export.export_csv(SHORT, p, 2.0)),
        ("o.gif", "gif", lambda p: export.export_gif(SHORT, p, 2.0, (32, 24))),
        ("s.json", "tmp", lambda p: save_show(SHORT, p)),
    ]:
        stale = _planted(tmp_path, f".{target}.abcd_123.{suffix}")
        live = _planted(tmp_path, f".{target}.live5678.{suffix}")
        other = _planted(tmp_path, f".{target}.notes")  # not a name we make: the user's
        alien = _planted(tmp_path, f".x{target}.abcd_123.{suffix}")  # another target's
        with open(live, "rb") as held:
            fcntl.flock(held, fcntl.LOCK_EX)  # a writer still at work
            write(tmp_path / target)
            assert not stale.exists() and live.exists()
        assert other.exists() and alien.exists()
        assert (tmp_path / target).exists()
        for p in (live, other, alien):
            p.unlink()
    assert sorted(p.name for p in tmp_path.iterdir()) == ["o.gif", "out.csv", "s.json"]


def test_a_temp_file_is_locked_while_it_is_written(tmp_path: Path) -> None:
    from penpuppet.fileio import atomic_output

    with atomic_output(tmp_path / "out.txt") as tmp:
        tmp.write_text("x")
        with open(tmp, "rb") as other, pytest.raises(BlockingIOError):
            fcntl.flock(other, fcntl.LOCK_EX | fcntl.LOCK_NB)
        write_atomic(tmp_path / "out.txt", "a second writer meanwhile")  # leaves it alone
        assert tmp.exists()
    assert (tmp_path / "out.txt").read_text() == "x"
    assert [p.name for p in tmp_path.iterdir()] == ["out.txt"]


def test_stale_png_temp_folders_are_removed_and_live_ones_kept(tmp_path: Path) -> None:
    frames = tmp_path / "frames"
    frames.mkdir()
    stale = _planted(frames, ".penpuppet-frames.dead0000", folder_temp=True)
    live = _planted(frames, ".penpuppet-frames.live0000", folder_temp=True)
    with open(live / ".lock", "rb") as held:
        fcntl.flock(held, fcntl.LOCK_EX)
        export.export_png(SHORT, frames, 1.0, (32, 24))
    assert not stale.exists() and live.exists()
    assert len(_frame_set(frames)) == 5


# -- 3: an I/O error syncing the folder after the rename is an error -----------------------------


def _failing_folder_fsync(monkeypatch: pytest.MonkeyPatch, code: int) -> None:
    real_fsync = os.fsync

    def fsync(fd: int) -> None:
        if stat.S_ISDIR(os.fstat(fd).st_mode):
            raise OSError(code, os.strerror(code))
        real_fsync(fd)

    monkeypatch.setattr(os, "fsync", fsync)


@pytest.mark.parametrize("code", [errno.EIO, errno.ENOSPC])
def test_an_io_error_syncing_the_folder_is_reported(tmp_path, monkeypatch, capsys, code) -> None:
    _failing_folder_fsync(monkeypatch, code)
    message = f"cannot write: {os.strerror(code)}"
    with pytest.raises(FileProblem, match=message):
        save_show(SHORT, tmp_path / "s.json")
    with pytest.raises(FileProblem, match=message):
        export.export_png(SHORT, tmp_path / "frames", 1.0, (32, 24))
    out = tmp_path / "out.csv"
    code_, _, err = cli(capsys, "export", "walk", "--format", "csv", "-o", str(out))
    assert code_ == 1 and str(out) in err and os.strerror(code) in err
    assert len(err.strip().splitlines()) == 1


@pytest.mark.parametrize("code", [errno.EINVAL, errno.EOPNOTSUPP])
def test_a_folder_that_cannot_be_synced_at_all_is_no_error(tmp_path, monkeypatch, code) -> None:
    _failing_folder_fsync(monkeypatch, code)
    save_show(SHORT, tmp_path / "s.json")
    assert export.export_png(SHORT, tmp_path / "frames", 1.0, (32, 24)) == 5
    assert load_show(tmp_path / "s.json").name == SHORT.name


# -- 4: a duplicate key in a JSON object is refused with its place -------------------------------


def test_a_duplicate_key_is_refused_with_its_line_column_and_path(tmp_path: Path) -> None:
    from penpuppet.fileio import read_json

    path = tmp_path / "d.json"
    path.write_text('{\n  "a": [1, {"b": 2,\n   "b": 3}],\n  "c": 1\n}\n')
    with pytest.raises(FileProblem) as raised:
        read_json(path)
    assert raised.value.where == "line 3 column 4"
    assert raised.value.message == 'duplicate key "b" in $.a[1] (a key may appear once)'
    path.write_text('{"format": "x", "odd key": {}, "odd key": 1}')
    with pytest.raises(FileProblem, match=r'line 1 column 32: duplicate key "odd key" in \$ '):
        read_json(path)
    path.write_text('{"a": {"x": 1}, "b": {"x": 1}, "c": [{"x": 1}, {"x": 2}]}')
    assert read_json(path)["c"][1] == {"x": 2}  # the same key in different objects is fine


def test_a_show_with_a_duplicate_key_is_refused_by_check(tmp_path, capsys) -> None:
    path = tmp_path / "dup.json"
    save_show(SHORT, path)
    text = path.read_text()
    path.write_text(text.replace('"name": "walk"', '"name": "walk", "name": "run"', 1))
    code, out, err = cli(capsys, "check", str(path))
    assert code == 1 and 'duplicate key "name"' in out + err


# -- 5: ffmpeg's failure is one line -------------------------------------------------------------

FFMPEG_FULL_DISK = """#!/bin/sh
{read}
echo '[out#0/mp4 @ 0x55d0c1] Error writing trailer: No space left on device' >&2
echo '[out#0/mp4 @ 0x55d0c1] Error closing file: No space left on device' >&2
echo '' >&2
echo 'Conversion failed!' >&2
exit 1
"""


@pytest.mark.parametrize("reads", [True, False])
def test_an_ffmpeg_failure_is_one_line(tmp_path, monkeypatch, capsys, reads) -> None:
    fake = tmp_path / "ffmpeg"
    fake.write_text(FFMPEG_FULL_DISK.format(read="cat >/dev/null" if reads else ""))
    fake.chmod(0o755)
    monkeypatch.setattr("penpuppet.export.mp4.ffmpeg_path", lambda: str(fake))
    out = tmp_path / "o.mp4"
    code, _, err = cli(capsys, "export", "walk", "--format", "mp4", "-o", str(out),
                       "--fps", "10", "--size", "64x48")  # fmt: skip
    assert code == 1 and not out.exists()
    assert err.strip().splitlines() == [
        f"penpuppet: {out}: ffmpeg failed: Error closing file: No space left on device"
    ]
    assert sorted(p.name for p in tmp_path.iterdir()) == ["ffmpeg"]


def test_a_users_file_named_like_a_temp_is_never_swept(tmp_path: Path) -> None:
    from penpuppet.fileio import write_atomic

    target = tmp_path / "s.csv"
    users = [tmp_path / ".s.csv.abcdefgh.tmpx", tmp_path / ".s.csv.abcdefgh.tmpfoo"]
    for u in users:
        u.write_text("mine")
    write_atomic(target, "a,b\n")
    assert all(u.read_text() == "mine" for u in users)


def test_a_png_export_never_makes_a_folder_at_a_journals_name(tmp_path: Path) -> None:
    from conftest import run_cli

    target = tmp_path / "zz.json.journal"
    result = run_cli("export", "walk", "--format", "png", "-o", str(target))
    assert result.returncode == 1 and "recording's" in result.stderr and not target.exists()
