"""Every writer: atomic, validated, refusing what is not a file, and loud on a full disk.

What issue #11 found: fixed temp names a planted link redirected, FIFOs and devices replaced by
regular files, tracebacks on a full disk, two exports at once reporting a wrong file, a PNG
export leaving an earlier export's extra frames behind.
"""

from __future__ import annotations

import errno
import json
import os
import subprocess
import sys
from collections.abc import Callable
from pathlib import Path

import pytest
from PIL import Image

from penpuppet import export
from penpuppet.cli import main
from penpuppet.fileio import FileProblem, write_atomic
from penpuppet.show.codec import dumps_show
from penpuppet.show.files import load_show, save_show


def cli(capsys: pytest.CaptureFixture[str], *args: str) -> tuple[int, str, str]:
    code = main(list(args))
    out, err = capsys.readouterr()
    assert "Traceback" not in err
    return code, out, err


def _save_rig(path: Path) -> None:
    from penpuppet.rig import load_rig
    from penpuppet.rig.files import save_rig

    save_rig(load_rig("child"), path)


def _save_puppet(path: Path) -> None:
    from penpuppet.puppet.files import puppet_for, save_puppet
    from penpuppet.rig import load_rig

    rig = load_rig("child")
    save_puppet(puppet_for(rig, "pca9685", None), "child", path)


def _save_recording(path: Path) -> None:
    from penpuppet.pen.hid.recording import RecordedDevice, write_recording

    write_recording(RecordedDevice(0, "pen", "", 3, 1, 2, b"\x05\x0d", [(0.0, b"\x01")]), path)


SHORT = load_show("walk")

WRITERS: dict[str, Callable[[Path], object]] = {
    "show": lambda p: save_show(SHORT, p),
    "rig": _save_rig,
    "puppet": _save_puppet,
    "hid-recording": _save_recording,
    "csv": lambda p: export.export_csv(SHORT, p, 10.0),
    "gif": lambda p: export.export_gif(SHORT, p, 2.0, (64, 48)),
    "mp4": lambda p: export.export_mp4(SHORT, p, 2.0, (64, 48)),
    "png-frame": lambda p: export.export_png(SHORT, p.parent / "frames", 2.0, (64, 48)),
}


@pytest.mark.parametrize("kind", sorted(WRITERS))
@pytest.mark.parametrize(
    ("where", "code"),
    [("replace", errno.ENOSPC), ("mkstemp", errno.EROFS), ("fsync", errno.EIO)],
)
def test_a_full_disk_or_read_only_folder_is_one_clear_error_and_nothing_changes(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, kind: str, where: str, code: int
) -> None:
    if kind == "mp4":
        pytest.importorskip("imageio_ffmpeg")
    target = tmp_path / ("frames" if kind == "png-frame" else f"out.{kind}")
    if kind == "png-frame":
        target.mkdir()
        (target / "frame_00000.png").write_bytes(b"old frame")
        old = target / "frame_00000.png"
    else:
        target.write_bytes(b"the old file")
        old = target
    before = sorted(p.name for p in tmp_path.rglob("*"))

    def fail(*_args: object, **_kw: object) -> None:
        raise OSError(code, os.strerror(code))

    target_fn = {
        "replace": "penpuppet.fileio.atomic.os.replace",
        "mkstemp": "penpuppet.fileio.atomic.tempfile.mkstemp",
        "fsync": "penpuppet.fileio.atomic.os.fsync",
    }[where]
    monkeypatch.setattr(target_fn, fail)
    if where == "mkstemp":  # a PNG export's temporary folder
        monkeypatch.setattr("penpuppet.export.png.tempfile.mkdtemp", fail)
    with pytest.raises(FileProblem, match=os.strerror(code)) as raised:
        WRITERS[kind](tmp_path / f"out.{kind}")
    monkeypatch.undo()
    assert str(tmp_path) in str(raised.value)  # it names the file
    assert old.read_bytes() in (b"the old file", b"old frame")
    assert sorted(p.name for p in tmp_path.rglob("*")) == before  # no temp file left


@pytest.mark.parametrize("kind", ["fifo", "device", "folder"])
def test_an_output_that_is_not_a_file_is_refused_and_kept(tmp_path, capsys, kind) -> None:
    if kind == "fifo":
        target = tmp_path / "pipe"
        os.mkfifo(target)
    elif kind == "device":
        target = Path("/dev/null")
    else:
        target = tmp_path / "folder"
        target.mkdir()
    for fmt in ("csv", "gif"):
        code, _, err = cli(capsys, "export", "walk", "--format", fmt, "-o", str(target))
        assert code == 1 and str(target) in err and "not replaced" in err
    with pytest.raises(FileProblem, match="not replaced"):
        write_atomic(target, "x")
    if kind == "fifo":
        assert target.is_fifo()
    elif kind == "device":
        assert target.is_char_device()
    else:
        assert target.is_dir()


def test_a_link_as_the_output_replaces_the_file_it_names(tmp_path: Path) -> None:
    real = tmp_path / "real.json"
    real.write_text("old")
    link = tmp_path / "link.json"
    link.symlink_to(real)
    save_show(SHORT, link)
    assert link.is_symlink() and load_show(real).name == SHORT.name


def test_links_planted_at_old_fixed_temp_names_are_never_followed(tmp_path, capsys) -> None:
    victim = tmp_path / "victim.txt"
    victim.write_text("precious")
    planted = {f".{name}.tmp" for name in ("out.csv", "out.gif", "out.json")} | {".out.tmp.mp4"}
    for name in planted:
        (tmp_path / name).symlink_to(victim)
    assert cli(capsys, "export", "walk", "--format", "csv", "-o", str(tmp_path / "out.csv"))[0] == 0
    assert cli(capsys, "export", "walk", "--format", "gif", "-o", str(tmp_path / "out.gif"),
               "--fps", "2", "--size", "64x48")[0] == 0  # fmt: skip
    save_show(SHORT, tmp_path / "out.json")
    assert victim.read_text() == "precious"


def test_an_empty_output_path_is_refused(tmp_path, capsys) -> None:
    for fmt in ("csv", "png"):
        code, _, err = cli(capsys, "export", "walk", "--format", fmt, "-o", "")
        assert code == 1 and "empty path" in err


def test_csv_to_standard_output_is_the_file_byte_for_byte(tmp_path, capsys) -> None:
    path = tmp_path / "walk.csv"
    assert cli(capsys, "export", "walk", "--format", "csv", "-o", str(path))[0] == 0
    code, out, err = cli(capsys, "export", "walk", "--format", "csv", "-o", "-")
    assert code == 0 and out == path.read_text() and "standard output" in err
    code, _, err = cli(capsys, "export", "walk", "--format", "gif", "-o", "-")
    assert code == 1 and "only CSV" in err


def test_a_png_export_writes_a_fresh_set_and_leaves_other_files(tmp_path, capsys) -> None:
    frames = tmp_path / "frames"
    args = ["--format", "png", "-o", str(frames), "--size", "64x48"]
    assert cli(capsys, "export", "long-jump", *args, "--fps", "4")[0] == 0
    long_count = len(list(frames.glob("frame_*.png")))
    Image.new("RGB", (4, 4)).save(frames / "frame_99999.png")  # the user's, not an export's
    (frames / "notes.txt").write_text("mine")
    assert cli(capsys, "export", "walk", *args, "--fps", "1")[0] == 0
    walk_count = int(SHORT.duration) + 1
    assert walk_count < long_count
    names = sorted(p.name for p in frames.iterdir())
    assert names == [f"frame_{k:05d}.png" for k in range(walk_count)] + [
        "frame_99999.png",
        "notes.txt",
    ]


def test_two_exports_to_one_path_at_once_leave_one_whole_file(tmp_path: Path) -> None:
    out = tmp_path / "same.gif"
    cmd = [sys.executable, "-m", "penpuppet", "export", "--format", "gif", "-o", str(out),
           "--fps", "8", "--size", "96x64"]  # fmt: skip
    procs = [
        subprocess.Popen([*cmd[:3], "export", show, *cmd[4:]], stderr=subprocess.PIPE, text=True)
        for show in ("walk", "long-jump")
    ]
    results = [(p.wait(), p.stderr.read() if p.stderr else "") for p in procs]
    for code, err in results:
        assert "Traceback" not in err
        assert code == 0 or str(out) in err
    assert any(code == 0 for code, _ in results)
    with Image.open(out) as img:  # whole: one of the two exports, all its time there
        lasts = 0
        for k in range(img.n_frames):  # (Pillow merges identical frames: count the time)
            img.seek(k)
            lasts += img.info["duration"]
    expected = [
        1000 * len(export.frame_times(load_show(name), 8.0)) / 8.0 for name in ("walk", "long-jump")
    ]
    assert any(abs(lasts - e) <= 10 for e in expected), (lasts, expected)
    assert [p.name for p in tmp_path.iterdir()] == ["same.gif"]


def test_an_export_of_an_endless_show_is_refused_before_any_work(tmp_path, capsys) -> None:
    # a take may start as late as 10^7 s: 2.5e8 frames at 25 fps, once all held in memory
    data = json.loads(dumps_show(SHORT))
    data["layers"][0]["takes"][0]["start"] = 1e7
    path = tmp_path / "late.json"
    path.write_text(json.dumps(data))
    for fmt in ("gif", "png", "mp4", "csv"):
        out = tmp_path / f"out.{fmt}"
        code, _, err = cli(capsys, "export", str(path), "--format", fmt, "-o", str(out))
        assert code == 1 and str(path) in err and "lower --fps" in err
        assert not out.exists()
    code, _, _ = cli(capsys, "export", str(path), "--format", "csv", "-o", str(tmp_path / "a.csv"),
                     "--fps", "0.01")  # fmt: skip
    assert code == 0


def test_check_of_an_empty_name_says_so(capsys) -> None:
    code, _, err = cli(capsys, "check", "")
    assert code == 1 and "an empty name names no show or rig" in err and "folder" not in err


def test_check_writable_refuses_before_any_work(tmp_path: Path, monkeypatch) -> None:
    from penpuppet.fileio import check_writable

    check_writable(tmp_path / "new.json")  # a new name in a folder: fine
    check_writable(tmp_path / "new.json", probe=True)
    assert list(tmp_path.iterdir()) == []  # the probe leaves nothing behind
    for path, says in (
        ("", "an empty path"),
        (tmp_path / "no" / "x.json", "does not exist"),
        (tmp_path, "is a folder"),
    ):
        with pytest.raises(FileProblem, match=says):
            check_writable(path)

    def full(*args, **kwargs):
        raise OSError(errno.ENOSPC, "No space left on device")

    monkeypatch.setattr("tempfile.mkstemp", full)
    check_writable(tmp_path / "x.json")  # without the probe, the folder is not tried
    with pytest.raises(FileProblem, match=r"x.json: cannot be written there: No space left"):
        check_writable(tmp_path / "x.json", probe=True)
