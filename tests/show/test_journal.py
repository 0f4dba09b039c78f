"""Recording loses nothing: journals, explicit recovery, one recorder at a time, failed saves.

Each test here is one of the ways issue #11 found to lose a take, or a promise of the journal.
"""

from __future__ import annotations

import errno
import hashlib
import itertools
import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from conftest import ManualClock
from penpuppet.cli import main
from penpuppet.fileio import FileProblem
from penpuppet.show.codec import dumps_show
from penpuppet.show.files import load_show, load_show_file, save_show
from penpuppet.show.journal import JournalBusy, JournalError, journal_path, read_journal
from penpuppet.show.recording import NotSaved, Recorder
from penpuppet.show.recovery import inspect, recover


def cli(capsys: pytest.CaptureFixture[str], *args: str) -> tuple[int, str, str]:
    code = main(list(args))
    out, err = capsys.readouterr()
    assert "Traceback" not in err
    return code, out, err


def digest(*paths: Path) -> list[str | None]:
    return [hashlib.sha256(p.read_bytes()).hexdigest() if p.exists() else None for p in paths]


def cut_off(tmp_path: Path, samples: int = 120, torn: str | None = "[1.21, 0.5, 0.") -> Path:
    """A walk show whose recording was cut off: its journal holds ``samples`` whole samples
    (and a torn last line)."""
    show = load_show("walk")
    path = tmp_path / "walk.json"
    rec = Recorder(
        show, path, show.layer("limbs"), start=1.0, key_set="stride", clock=ManualClock()
    )
    for k in range(samples):
        rec.add(k / 100, 0.5, 0.5, 0.5, 1)
    rec.journal.close()  # the process dies here: no finish
    if torn is not None:
        with open(journal_path(path), "a") as f:
            f.write(torn)
    return path


def test_every_sample_is_in_the_journal_as_it_is_added(tmp_path: Path) -> None:
    show = load_show("walk")
    path = tmp_path / "walk.json"
    rec = Recorder(show, path, show.layer("limbs"), start=4.0, key_set="stride")
    # the show is on disk before any sample, and opening it meanwhile leaves the journal alone
    assert load_show_file(path).duration == 4.0 and journal_path(path).exists()
    for k in range(300):
        rec.add(k / 100, 0.2 + k / 1000, 0.5, 0.7, 1)
        if k % 50 == 0:  # a kill now would find every sample so far (the OS has them)
            assert read_journal(journal_path(path)).kept == k + 1
    assert not rec.add(1.0, 0.5, 0.5, 0.5, 1)  # a sample going back in time is dropped
    assert not rec.add(3.5, float("nan"), 0.5, 0.5, 1)  # and one that is not a number
    finished = rec.finish()
    assert not journal_path(path).exists()
    assert load_show(path).duration == pytest.approx(4.0 + 2.99)
    assert len(finished.layer("limbs").takes) == 2


def test_the_journal_is_synced_to_disk_by_a_background_thread(tmp_path: Path) -> None:
    show = load_show("walk")
    rec = Recorder(show, tmp_path / "w.json", show.layer("limbs"), start=4.0, key_set="stride")
    journal = rec.journal
    rec.add(0.0, 0.5, 0.5, 0.5, 1)
    before = journal.synced_at
    deadline = time.monotonic() + 30  # no sample comes: the thread alone must sync
    while journal.synced_at == before and time.monotonic() < deadline:
        time.sleep(0.01)
    assert journal.synced_at > before and not journal._dirty
    rec.finish()


def test_check_reads_and_never_writes_a_show_with_a_journal(tmp_path, capsys) -> None:
    path = cut_off(tmp_path)
    before = digest(path, journal_path(path))
    code, out, _ = cli(capsys, "check", str(path))
    assert code == 0
    assert "holds a take cut off: 120 samples" in out and "penpuppet recover" in out
    assert "1 line dropped (line 122: torn)" in out
    code, _, err = cli(
        capsys, "export", str(path), "--format", "csv", "-o", str(tmp_path / "a.csv")
    )
    assert code == 0 and "penpuppet recover" in err
    assert digest(path, journal_path(path)) == before


@pytest.mark.parametrize(
    ("change", "said"),
    [
        ({"take": {"kind": "pen", "key_set": "nope", "start": 1.0}}, "key set 'nope'"),
        ({"take": {"kind": "direct", "joint": "tail", "start": 1.0}}, "'tail', not a joint"),
        ({"take": {"kind": "pen", "key_set": "stride", "start": -1}}, "$.take.start"),
        ({"take": {"kind": "pen", "key_set": "stride", "start": 1e300}}, "$.take.start"),
        ({"take": {"kind": "pen", "key_set": "stride", "start": float("nan")}}, "line 1"),
        ({"layer": {"name": None}}, "$.layer.name"),
        ({"layer": {"name": ["a"]}}, "$.layer.name"),
        ({"layer": {"name": "x", "mask": ["wing"]}}, "channel 'wing'"),
        ({"version": 99}, "$.version"),
    ],
)
def test_a_bad_journal_header_is_reported_and_nothing_is_touched(
    tmp_path, capsys, change, said
) -> None:
    path = cut_off(tmp_path, torn=None)
    jpath = journal_path(path)
    lines = jpath.read_text().split("\n")
    header = json.loads(lines[0])
    header.update(change)
    jpath.write_text("\n".join([json.dumps(header), *lines[1:]]))
    before = digest(path, jpath)
    code, out, _ = cli(capsys, "check", str(path))
    assert code == 0 and "cannot be recovered" in out and said in out
    code, _, err = cli(capsys, "recover", str(path))
    assert code == 1 and said in err and str(jpath) in err
    code, _, err = cli(capsys, "play", str(path), "--speed", "1000", "--to", "0.1")
    assert code == 0 and "cannot be recovered" in err
    assert digest(path, jpath) == before  # the show and its journal, as they were


def test_recover_adds_the_take_validated_and_read_back(tmp_path, capsys) -> None:
    path = cut_off(tmp_path)
    code, out, _ = cli(capsys, "recover", str(path))
    assert code == 0 and "recovered 120 samples" in out and "(line 122: torn)" in out
    assert not journal_path(path).exists()
    takes = load_show(path).layer("limbs").takes
    assert len(takes) == 2 and takes[-1].start == 1.0 and len(takes[-1].samples) == 120
    code, out, _ = cli(capsys, "recover", str(path))  # and it stays recovered
    assert code == 0 and "nothing to recover" in out


def test_recover_to_another_file_leaves_the_show_and_its_journal(tmp_path, capsys) -> None:
    path = cut_off(tmp_path)
    before = digest(path, journal_path(path))
    other = tmp_path / "saved.json"
    code, out, _ = cli(capsys, "recover", str(path), "--to", str(other))
    assert code == 0 and "into" in out and "journal is kept" in out
    assert digest(path, journal_path(path)) == before
    assert len(load_show(other).layer("limbs").takes[-1].samples) == 120


def test_a_second_recorder_is_refused_before_it_touches_anything(tmp_path, capsys) -> None:
    show = load_show("walk")
    path = tmp_path / "walk.json"
    first = Recorder(show, path, show.layer("limbs"), start=4.0, key_set="stride")
    for k in range(50):
        first.add(k / 100, 0.5, 0.5, 0.5, 1)
    before = digest(path, journal_path(path))
    with pytest.raises(JournalBusy, match=f"process {os.getpid()}"):
        Recorder(show, path, show.layer("limbs"), start=9.0, key_set="stride")
    trace = tmp_path / "pen.jsonl"
    trace.write_text('{"t": 0, "x": 0.5, "y": 0.5}\n')
    code, _, err = cli(
        capsys, "live", "--pen", f"trace:{trace}", "--show", str(path), "--record", str(path)
    )
    assert code == 1 and "being recorded by process" in err and str(path) in err
    assert digest(path, journal_path(path)) == before  # the first take, untouched
    first.finish()
    assert len(load_show(path).layer("limbs").takes[-1].samples) == 50


def test_a_failed_final_save_keeps_the_whole_take_in_the_journal(tmp_path, monkeypatch) -> None:
    show = load_show("walk")
    path = tmp_path / "walk.json"
    rec = Recorder(show, path, show.layer("limbs"), start=4.0, key_set="stride")
    for k in range(200):
        rec.add(k / 100, 0.5, 0.5, 0.5, 1)
    before = path.read_bytes()

    def full(*_args: object) -> None:
        raise OSError(errno.ENOSPC, "No space left on device")

    monkeypatch.setattr("penpuppet.fileio.atomic.os.replace", full)
    with pytest.raises(NotSaved, match=r"No space left on device.*penpuppet recover"):
        rec.finish()
    monkeypatch.undo()
    assert path.read_bytes() == before  # the old show, whole
    assert not list(tmp_path.glob(".*.tmp"))  # no temporary file left behind
    assert read_journal(journal_path(path)).kept == 200
    done = recover(path)
    assert done is not None and done.samples == 200
    assert len(load_show(path).layer("limbs").takes[-1].samples) == 200


def test_a_journal_write_failing_stops_the_recording_loudly(tmp_path, monkeypatch, capsys) -> None:
    trace = tmp_path / "pen.jsonl"
    trace.write_text("".join(f'{{"t": {k / 100}, "x": 0.5, "y": 0.5}}\n' for k in range(400)))
    out = tmp_path / "take.json"
    real_write = os.write
    writes = {"n": 0}

    def filling(fd: int, data: bytes) -> int:
        writes["n"] += 1
        if writes["n"] > 100:  # the header, then 99 samples: the disk is full
            raise OSError(errno.ENOSPC, "No space left on device")
        return real_write(fd, data)

    monkeypatch.setattr("penpuppet.show.journal.os.write", filling)
    code, _, err = cli(
        capsys, "live", "--pen", f"trace:{trace}", "--show", "walk", "--record", str(out), "--fast"
    )
    assert code == 1
    assert "No space left on device" in err and "stopped after 99 samples" in err
    take = load_show(out).layer("limbs").takes[-1]
    assert len(take.samples) == 99  # what was recorded before the disk filled is saved


def test_live_record_cannot_replace_another_show(tmp_path, capsys) -> None:
    trace = tmp_path / "pen.jsonl"
    trace.write_text('{"t": 0, "x": 0.5, "y": 0.5}\n{"t": 0.1, "x": 0.6, "y": 0.5}\n')
    out = tmp_path / "mine.json"
    args = ["live", "--pen", f"trace:{trace}", "--fast", "--record", str(out)]
    assert cli(capsys, *args, "--show", "walk")[0] == 0
    before = digest(out)
    code, _, err = cli(capsys, *args, "--show", "walk")  # the same command again
    assert code == 1 and "its takes would be lost" in err
    assert digest(out) == before
    assert cli(capsys, *args, "--show", str(out))[0] == 0  # adding to it is the way
    assert len(load_show(out).layer("limbs").takes) == 3


def test_live_record_recovers_its_journal_before_appending(tmp_path, capsys) -> None:
    path = cut_off(tmp_path)
    trace = tmp_path / "pen.jsonl"
    trace.write_text('{"t": 0, "x": 0.5, "y": 0.5}\n{"t": 0.1, "x": 0.6, "y": 0.5}\n')
    code, _, err = cli(
        capsys, "live", "--pen", f"trace:{trace}", "--fast", "--show", str(path),
        "--record", str(path),
    )  # fmt: skip
    assert code == 0 and "recovered 120 samples" in err
    takes = load_show(path).layer("limbs").takes
    assert [len(t.samples) for t in takes[1:]] == [120, 2]


@pytest.mark.parametrize(
    "line",
    [
        '{"t": 0.1, "x": 1e39, "y": 0.5}',  # beyond float32
        '{"t": 0.1, "x": -3.5e38, "y": 1e300}',
    ],
)
def test_live_record_always_saves_a_show_that_loads(tmp_path, capsys, line) -> None:
    trace = tmp_path / "pen.jsonl"
    trace.write_text('{"t": 0, "x": 0.5, "y": 0.5}\n' + line + "\n")
    out = tmp_path / "take.json"
    code, _, err = cli(
        capsys, "live", "--pen", f"trace:{trace}", "--show", "walk", "--record", str(out), "--fast"
    )
    if code == 0:
        assert np.isfinite(load_show(out).layer("limbs").takes[-1].samples.x).all()
    else:  # the trace reader may refuse the line: then nothing is written
        assert str(trace) in err and not out.exists()


def test_live_refuses_a_start_the_format_cannot_hold(tmp_path, capsys) -> None:
    trace = tmp_path / "pen.jsonl"
    trace.write_text('{"t": 0, "x": 0.5, "y": 0.5}\n')
    out = tmp_path / "take.json"
    with pytest.raises(SystemExit) as exit_:
        main(["live", "--pen", f"trace:{trace}", "--show", "walk", "--record", str(out),
              "--start", "20000000"])  # fmt: skip
    assert exit_.value.code == 2 and "10000000 s at the latest" in capsys.readouterr().err
    assert not out.exists()


@pytest.mark.parametrize("kind", ["folder", "missing"])
def test_live_record_into_a_folder_or_nowhere_is_refused(tmp_path, capsys, kind) -> None:
    trace = tmp_path / "pen.jsonl"
    trace.write_text('{"t": 0, "x": 0.5, "y": 0.5}\n')
    target = tmp_path if kind == "folder" else tmp_path / "no" / "take.json"
    code, _, err = cli(
        capsys, "live", "--pen", f"trace:{trace}", "--show", "walk", "--record", str(target)
    )
    assert code == 1 and str(target) in err
    assert ("is a folder" if kind == "folder" else "does not exist") in err


def test_a_show_the_loader_would_refuse_is_never_saved(tmp_path: Path) -> None:
    from dataclasses import replace

    from penpuppet.fileio import FormatError

    show = load_show("walk")
    path = tmp_path / "walk.json"
    save_show(show, path)
    before = path.read_bytes()
    bad = replace(show, name="")  # a show needs a name
    with pytest.raises(FormatError, match="as it would be saved"):
        save_show(bad, path)
    assert path.read_bytes() == before and len(list(tmp_path.iterdir())) == 1


def test_inspect_of_a_live_recording_names_its_process(tmp_path: Path) -> None:
    show = load_show("walk")
    path = tmp_path / "walk.json"
    rec = Recorder(show, path, show.layer("limbs"), start=4.0, key_set="stride")
    pending = inspect(path)
    assert pending is not None and pending.holder == f"process {os.getpid()} on " + os.uname()[1]
    with pytest.raises(JournalBusy):
        recover(path)
    rec.finish()
    assert inspect(path) is None


def test_a_journal_path_that_is_a_link_is_not_followed(tmp_path: Path) -> None:
    show = load_show("walk")
    path = tmp_path / "walk.json"
    victim = tmp_path / "victim.txt"
    victim.write_text("precious")
    journal_path(path).symlink_to(victim)
    with pytest.raises(JournalError, match="symbolic link"):
        Recorder(show, path, show.layer("limbs"), start=4.0, key_set="stride")
    assert victim.read_text() == "precious" and not path.exists()


def _last_status_count(err: bytes) -> int:
    counts = [0]
    for line in err.decode().splitlines():
        words = line.split()
        counts += [int(w) for a, w in itertools.pairwise(words) if a == "rec" and w.isdigit()]
    return counts[-1]


def test_kill_9_loses_nothing_the_recorder_had_counted(tmp_path: Path) -> None:
    trace = tmp_path / "pen.jsonl"
    with open(trace, "w") as f:
        for k in range(6000):  # 30 s at 200 Hz: far longer than the test waits
            f.write(json.dumps({"t": k / 200, "x": 0.5 + 0.3 * np.sin(k / 40), "y": 0.5}) + "\n")
    out = tmp_path / "take.json"
    err_path = tmp_path / "err.txt"
    with open(err_path, "wb") as err:
        proc = subprocess.Popen(
            [sys.executable, "-m", "penpuppet", "live", "--pen", f"trace:{trace}",
             "--show", "walk", "--record", str(out)],
            stdout=subprocess.DEVNULL, stderr=err,
        )  # fmt: skip
        try:
            deadline = time.monotonic() + 120
            while time.monotonic() < deadline and _last_status_count(err_path.read_bytes()) < 200:
                time.sleep(0.05)
        finally:
            counted = _last_status_count(err_path.read_bytes())
            proc.send_signal(signal.SIGKILL)
            proc.wait()
    assert counted >= 200, "the recording never got going"
    assert inspect(out) is not None and inspect(out).holder is None  # the lock died with it
    done = recover(out)
    assert done is not None and done.samples >= counted
    assert len(load_show(out).layer("limbs").takes[-1].samples) == done.samples


def test_fileproblem_names_the_show_when_the_folder_is_gone(tmp_path: Path) -> None:
    show = load_show("walk")
    with pytest.raises(FileProblem, match="does not exist"):
        Recorder(show, tmp_path / "gone" / "w.json", show.layer("limbs"), start=0, key_set="stride")


def test_a_kill_between_saving_and_removing_the_journal_never_doubles_the_take(
    tmp_path, capsys
) -> None:
    show = load_show("walk")
    path = tmp_path / "walk.json"
    rec = Recorder(show, path, show.layer("limbs"), start=4.0, key_set="stride")
    for k in range(80):
        rec.add(k / 100, 0.3 + k / 500, 0.5, 0.6, 1, 3.0, -2.0)
    rec.journal.sync()
    left = journal_path(path).read_bytes()
    rec.finish()
    journal_path(path).write_bytes(left)  # as if the process died before it removed it
    takes = len(load_show(path).layer("limbs").takes)
    code, out, _ = cli(capsys, "recover", str(path))
    assert code == 0 and "already holds the journal's take" in out
    assert len(load_show(path).layer("limbs").takes) == takes
    assert not journal_path(path).exists()


def test_a_kill_before_the_show_was_first_saved_leaves_nothing_in_the_way(tmp_path, capsys):
    out = tmp_path / "new.json"
    journal_path(out).write_text(  # the header alone: killed before the show was saved
        json.dumps({"format": "penpuppet-journal", "version": 1,
                    "layer": {"name": "limbs"},
                    "take": {"kind": "pen", "key_set": "stride", "start": 4.0}}) + "\n"
    )  # fmt: skip
    trace = tmp_path / "pen.jsonl"
    trace.write_text('{"t": 0, "x": 0.5, "y": 0.5}\n{"t": 0.1, "x": 0.6, "y": 0.5}\n')
    args = ["live", "--pen", f"trace:{trace}", "--fast", "--show", "walk", "--record", str(out)]
    code, _, err = cli(capsys, *args)
    assert code == 0 and "held no sample" in err
    assert len(load_show(out).layer("limbs").takes[-1].samples) == 2


@pytest.fixture
def small_disk(tmp_path: Path):
    """A real 256 KiB file system (tmpfs), where this machine lets the tests mount one."""
    mount = tmp_path / "disk"
    mount.mkdir()
    made = subprocess.run(
        ["mount", "-t", "tmpfs", "-o", "size=256k", "tmpfs", str(mount)],
        capture_output=True,
        check=False,
    )
    if made.returncode != 0:
        pytest.skip("cannot mount a tmpfs here (not root?): the injected-error tests cover it")
    try:
        yield mount
    finally:
        subprocess.run(["umount", "-l", str(mount)], check=False)


def test_a_disk_filling_during_a_take_keeps_it_for_recovery(small_disk, tmp_path, capsys):
    filler = small_disk / "filler.bin"
    filler.write_bytes(b"\0" * 160 * 1024)  # what the user frees afterwards
    trace = tmp_path / "pen.jsonl"
    trace.write_text(
        "".join(f'{{"t": {k / 200}, "x": {0.5 + k % 7 / 100}, "y": 0.5}}\n' for k in range(6000))
    )
    out = small_disk / "take.json"
    args = ["live", "--pen", f"trace:{trace}", "--fast", "--show", "walk", "--record", str(out)]
    code, _, err = cli(capsys, *args)
    assert code == 1 and "No space left on device" in err and str(out) in err
    assert "penpuppet recover" in err
    kept = read_journal(journal_path(out)).kept
    assert kept > 500  # most of the disk's worth of samples
    assert dumps_show(load_show_file(out)) == dumps_show(load_show("walk"))  # as first saved
    filler.unlink()  # room again
    code, out_text, _ = cli(capsys, "recover", str(out))
    assert code == 0 and f"recovered {kept} samples" in out_text
    assert len(load_show(out).layer("limbs").takes[-1].samples) == kept
    assert not journal_path(out).exists()


# -- from the outside attack on recording and recovery ------------------------------------------


def _trace(tmp_path: Path, n: int = 20) -> Path:
    trace = tmp_path / f"pen{n}.jsonl"
    trace.write_text("".join(f'{{"t": {k / 100}, "x": 0.5, "y": 0.5}}\n' for k in range(n)))
    return trace


def test_a_second_recorder_through_a_link_to_the_show_is_refused(tmp_path, capsys) -> None:
    show = load_show("walk")
    mine, alias = tmp_path / "mine.json", tmp_path / "alias.json"
    first = Recorder(show, mine, show.layer("limbs"), start=4.0, key_set="stride")
    alias.symlink_to(mine)
    code, _, err = cli(
        capsys, "live", "--pen", f"trace:{_trace(tmp_path)}", "--fast",
        "--show", str(alias), "--record", str(alias),
    )  # fmt: skip
    assert code == 1 and "being recorded by process" in err
    assert journal_path(alias) == journal_path(mine)  # one show, one journal, one lock
    first.finish()


def test_the_show_is_read_only_while_its_journal_is_locked(tmp_path, capsys, monkeypatch) -> None:
    # two recorders raced: one read the show before the other saved it, then saved over it
    import penpuppet.show.recovery as recovery

    out = tmp_path / "x.json"
    seen = []
    real = recovery.open_ensemble  # how live opens a show (of one character or several)

    def watching(spec):
        pending = inspect(out)
        seen.append(pending is not None and pending.holder is not None)
        return real(spec)

    monkeypatch.setattr(recovery, "open_ensemble", watching)
    args = ["live", "--pen", f"trace:{_trace(tmp_path)}", "--fast", "--record", str(out)]
    assert cli(capsys, *args, "--show", "walk")[0] == 0
    assert cli(capsys, *args, "--show", str(out))[0] == 0
    assert seen == [True, True]


@pytest.mark.parametrize("content", [b"", b'{"format": "penpuppet-jour'])
def test_a_journal_cut_off_in_its_header_is_in_no_ones_way(tmp_path, capsys, content) -> None:
    out = tmp_path / "s.json"
    save_show(load_show("walk"), out)
    journal_path(out).write_bytes(content)
    code, text, _ = cli(capsys, "check", str(out))
    assert code == 0 and "holds no sample" in text
    args = ["live", "--pen", f"trace:{_trace(tmp_path)}", "--fast", "--show", str(out)]
    assert cli(capsys, *args, "--record", str(out))[0] == 0
    assert not journal_path(out).exists()
    assert len(load_show(out).layer("limbs").takes) == 2


def test_a_full_disk_at_the_start_of_a_take_is_one_line_and_leaves_no_journal(
    tmp_path, capsys, monkeypatch
) -> None:
    def full(fd: int, data: bytes) -> int:
        raise OSError(errno.ENOSPC, "No space left on device")

    monkeypatch.setattr("penpuppet.show.journal.os.write", full)
    out = tmp_path / "s.json"
    args = ["live", "--pen", f"trace:{_trace(tmp_path)}", "--fast", "--show", "walk"]
    code, _, err = cli(capsys, *args, "--record", str(out))
    assert code == 1 and "cannot start the journal: No space left on device" in err
    assert not journal_path(out).exists()
    monkeypatch.undo()
    assert cli(capsys, *args, "--record", str(tmp_path / "t.json"))[0] == 0


def test_one_bad_line_costs_that_line_only_and_the_journal_is_kept(tmp_path, capsys) -> None:
    path = cut_off(tmp_path, samples=200, torn=None)
    jpath = journal_path(path)
    lines = jpath.read_text().split("\n")
    lines[11] = ""  # a hole in the middle
    lines[2] = "[-0.5, 0.5, 0.5, 0.5, 1, 0, 0]"  # the first samples go back in time
    lines[40] = '{"no": "sample"}'
    jpath.write_text("\n".join(lines))
    code, out, _ = cli(capsys, "recover", str(path))
    assert code == 0 and "recovered 197 samples" in out
    assert "3 lines dropped" in out and "kept as" in out
    kept = list(tmp_path.glob("walk.json.journal.kept-*"))
    assert len(kept) == 1 and kept[0].read_text() == "\n".join(lines)  # as it was
    assert not jpath.exists()
    assert len(load_show(path).layer("limbs").takes[-1].samples) == 197
    assert cli(capsys, "recover", str(path))[1].endswith("nothing to recover\n")


def test_the_reason_for_a_first_sample_before_the_take_is_right(tmp_path, capsys) -> None:
    path = cut_off(tmp_path, samples=5, torn=None)
    jpath = journal_path(path)
    lines = jpath.read_text().split("\n")
    lines[1] = "[-0.5" + lines[1][lines[1].index(",") :]
    jpath.write_text("\n".join(lines))
    code, out, _ = cli(capsys, "check", str(path))
    assert code == 0
    assert "line 2: a negative time" in out and "4 samples" in out


def test_recover_to_never_writes_over_another_file(tmp_path, capsys) -> None:
    path = cut_off(tmp_path)
    precious = tmp_path / "precious.json"
    precious.write_text("mine")
    before = digest(path, journal_path(path))
    for target in (precious, journal_path(path)):
        code, _, err = cli(capsys, "recover", str(path), "--to", str(target))
        assert code == 1 and ("the file exists" in err or "a recording's journal" in err)
    assert precious.read_text() == "mine" and digest(path, journal_path(path)) == before


def test_a_finishing_recorder_removes_only_its_own_journal(tmp_path: Path) -> None:
    show = load_show("walk")
    path = tmp_path / "walk.json"
    rec = Recorder(show, path, show.layer("limbs"), start=4.0, key_set="stride")
    rec.add(0.0, 0.5, 0.5, 0.5, 1)
    journal_path(path).rename(tmp_path / "moved")
    journal_path(path).write_text("the user's")  # put there while the take went on
    rec.finish()
    assert journal_path(path).read_text() == "the user's"


def test_a_fifo_at_the_journal_path_hangs_nothing(tmp_path, capsys) -> None:
    path = tmp_path / "f.json"
    save_show(load_show("walk"), path)
    os.mkfifo(journal_path(path))
    code, out, _ = cli(capsys, "check", str(path))
    assert code == 0 and "is not a regular file" in out
    code, _, err = cli(capsys, "export", str(path), "--format", "csv", "-o", "-")
    assert code == 0 and "is not a regular file" in err
    code, _, err = cli(capsys, "recover", str(path))
    assert code == 1 and "not a regular file" in err


def test_no_locks_and_failed_removals_are_one_line(tmp_path, capsys, monkeypatch) -> None:
    path = cut_off(tmp_path)

    def refuse(fd: int, op: int) -> None:
        raise OSError(errno.ENOLCK, "No locks available")

    monkeypatch.setattr("penpuppet.show.journal.fcntl.flock", refuse)
    code, _, err = cli(capsys, "recover", str(path))
    assert code == 1 and "cannot lock the journal: No locks available" in err
    monkeypatch.undo()
    real = os.unlink

    def eio(p, *a, **k):
        if str(p).endswith(".journal"):
            raise OSError(errno.EIO, "Input/output error")
        return real(p, *a, **k)

    monkeypatch.setattr("penpuppet.show.journal.os.unlink", eio)
    code, out, _ = cli(capsys, "recover", str(path))
    assert code == 0 and "recovered 120 samples" in out and "remove it by hand" in out


def test_check_says_what_recover_would_do_in_the_odd_cases(tmp_path, capsys) -> None:
    show = load_show("walk")
    path = tmp_path / "walk.json"
    rec = Recorder(show, path, show.layer("limbs"), start=4.0, key_set="stride")
    for k in range(10):
        rec.add(k / 100, 0.5, 0.5, 0.5, 1)
    rec.journal.sync()
    left = journal_path(path).read_bytes()
    rec.finish()
    journal_path(path).write_bytes(left)  # its take is in the show already
    assert "holds a take the show has already" in cli(capsys, "check", str(path))[1]
    assert "already holds" in cli(capsys, "recover", str(path))[1]
    journal_path(path).symlink_to(tmp_path / "elsewhere")
    assert "symbolic link" in cli(capsys, "check", str(path))[1]
    code, _, err = cli(capsys, "recover", str(path))
    assert code == 1 and "symbolic link" in err


def test_a_lock_held_by_a_recovery_names_no_dead_recorder(tmp_path: Path) -> None:
    from penpuppet.show.journal import Lock

    path = cut_off(tmp_path)  # its header names this process: make it name a dead one
    jpath = journal_path(path)
    lines = jpath.read_text().split("\n")
    head = json.loads(lines[0])
    head["pid"] = 2**31 - 2
    jpath.write_text("\n".join([json.dumps(head), *lines[1:]]))
    held = Lock(jpath, path, write=False)
    try:
        with pytest.raises(JournalBusy, match="being recorded by another process"):
            recover(path)
    finally:
        held.release()


def test_recover_of_a_show_that_is_gone_says_what_its_journal_needs(tmp_path, capsys) -> None:
    path = cut_off(tmp_path)
    path.rename(tmp_path / "moved.json")
    code, _, err = cli(capsys, "recover", str(path))
    assert code == 1 and "its journal needs it" in err and "120 samples" in err


def test_appending_past_the_latest_start_says_to_give_one(tmp_path, capsys) -> None:
    args = ["live", "--pen", f"trace:{_trace(tmp_path)}", "--fast"]
    out = tmp_path / "late.json"
    assert cli(capsys, *args, "--show", "walk", "--record", str(out), "--start", "10000000")[0] == 0
    code, _, err = cli(capsys, *args, "--show", str(out), "--record", str(out))
    assert code == 1 and "give --start" in err


def test_calibrate_onto_a_read_only_folder_is_refused_before_its_questions(small_disk):
    subprocess.run(["mount", "-o", "remount,ro", str(small_disk)], check=True)
    result = subprocess.run(
        [sys.executable, "-m", "penpuppet", "calibrate", "child", "--output", "pca9685:sim",
         "-o", str(small_disk / "p.json")],
        input="", capture_output=True, text=True, timeout=120, check=False,
    )  # fmt: skip
    assert result.returncode == 1 and "Read-only file system" in result.stderr
    assert "Traceback" not in result.stderr and "channel" not in result.stderr.lower()


# -- from the second outside attack -------------------------------------------------------------


def _damaged(tmp_path: Path) -> tuple[Path, bytes]:
    path = cut_off(tmp_path, samples=60, torn=None)
    jpath = journal_path(path)
    lines = jpath.read_text().split("\n")
    lines[11] = "garbage"
    jpath.write_text("\n".join(lines))
    return path, jpath.read_bytes()


def test_a_kept_journal_is_a_file_of_its_own_whatever_comes_next(
    tmp_path, capsys, monkeypatch
) -> None:
    path, bad = _damaged(tmp_path)
    real = os.unlink

    def eio(p, *a, **k):
        if str(p).endswith(".journal"):
            raise OSError(errno.EIO, "Input/output error")
        return real(p, *a, **k)

    monkeypatch.setattr("penpuppet.show.journal.os.unlink", eio)
    assert cli(capsys, "recover", str(path))[0] == 0  # the journal could not be removed
    monkeypatch.undo()
    args = ["live", "--pen", f"trace:{_trace(tmp_path)}", "--fast", "--show", str(path)]
    assert cli(capsys, *args, "--record", str(path))[0] == 0  # records into that journal
    kept = list(tmp_path.glob("walk.json.journal.kept-*"))
    assert [k.read_bytes() for k in kept] == [bad]  # the copy is as it was, untouched


def test_a_damaged_journal_whose_take_is_in_the_show_already_is_kept_aside(tmp_path, capsys):
    path, bad = _damaged(tmp_path)
    other = tmp_path / "r.json"
    assert cli(capsys, "recover", str(path), "--to", str(other))[0] == 0
    other.replace(path)  # as if the process died between the save and the keeping
    code, out, _ = cli(capsys, "recover", str(path))
    assert code == 0 and "already holds" in out and "kept as" in out
    assert [k.read_bytes() for k in tmp_path.glob("walk.json.journal.kept-*")] == [bad]


def test_one_wild_time_costs_one_sample(tmp_path, capsys) -> None:
    path = cut_off(tmp_path, samples=200, torn=None)
    jpath = journal_path(path)
    lines = jpath.read_text().split("\n")
    lines[11] = "[100.0" + lines[11][lines[11].index(",") :]
    jpath.write_text("\n".join(lines))
    code, out, _ = cli(capsys, "recover", str(path))
    assert code == 0 and "recovered 199 samples" in out and "out of order" in out
    assert load_show(path).layer("limbs").takes[-1].samples.duration == pytest.approx(1.99)


@pytest.mark.parametrize("content", [b"hello", b'{"format": "penpuppet-show", "version": 2}'])
def test_a_one_line_file_that_is_no_journal_is_not_cleared(tmp_path, capsys, content) -> None:
    out = tmp_path / "q.json"
    save_show(load_show("walk"), out)
    journal_path(out).write_bytes(content)
    code, _, err = cli(capsys, "recover", str(out))
    assert code == 1 and "not a penpuppet journal header" in err
    args = ["live", "--pen", f"trace:{_trace(tmp_path)}", "--fast", "--show", str(out)]
    assert cli(capsys, *args, "--record", str(out))[0] == 1
    assert journal_path(out).read_bytes() == content


def test_a_show_with_two_names_is_not_recorded_into(tmp_path, capsys) -> None:
    path = tmp_path / "s.json"
    save_show(load_show("walk"), path)
    os.link(path, tmp_path / "h.json")
    args = ["live", "--pen", f"trace:{_trace(tmp_path)}", "--fast", "--show", str(path)]
    code, _, err = cli(capsys, *args, "--record", str(path))
    assert code == 1 and "hard links" in err
    assert not journal_path(path).exists()


def test_a_full_stderr_costs_the_status_not_the_take(tmp_path: Path) -> None:
    out = tmp_path / "f.json"
    with open("/dev/full", "w") as full:
        result = subprocess.run(
            [sys.executable, "-m", "penpuppet", "live", "--pen", f"trace:{_trace(tmp_path, 200)}",
             "--show", "walk", "--record", str(out)],
            stderr=full, stdout=subprocess.DEVNULL, timeout=120, check=False,
        )  # fmt: skip
    assert result.returncode == 0
    assert len(load_show(out).layer("limbs").takes[-1].samples) == 200


def test_recover_to_never_replaces_a_file_that_appears_meanwhile(tmp_path, monkeypatch) -> None:
    import penpuppet.show.recovery as recovery

    path = cut_off(tmp_path)
    target = tmp_path / "new.json"
    real = recovery.save_show

    def and_someone_writes(show, where, *a, **k):
        real(show, where, *a, **k)
        target.write_text("the user's")  # created while recovery saved

    monkeypatch.setattr(recovery, "save_show", and_someone_writes)
    with pytest.raises(JournalError, match="appeared while the show was recovered"):
        recover(path, target)
    assert target.read_text() == "the user's"


def test_calibrate_over_a_show_is_refused_before_its_questions(tmp_path: Path) -> None:
    show = tmp_path / "s.json"
    save_show(load_show("walk"), show)
    result = subprocess.run(
        [sys.executable, "-m", "penpuppet", "calibrate", "child", "--output", "pca9685:sim",
         "-o", str(show)],
        input="", capture_output=True, text=True, timeout=120, check=False,
    )  # fmt: skip
    assert result.returncode == 1 and "is a penpuppet show" in result.stderr
    assert "channel" not in result.stderr.lower()


def test_claiming_a_record_target_recovers_its_journal_or_refuses(tmp_path: Path) -> None:
    from dataclasses import replace

    from penpuppet.show.recording import TargetRefused, append_time, claim_target
    from penpuppet.show.recovery import open_show

    path = cut_off(tmp_path)
    opened = open_show(path)
    assert opened.notice() == opened.pending.describe() and "holds a take cut off" in (
        opened.notice() or ""
    )
    assert open_show("walk").notice() is None
    other = tmp_path / "other.json"
    save_show(load_show("walk"), other)
    with pytest.raises(TargetRefused, match="is not the show performed"):
        claim_target(str(path), str(other), print)
    assert journal_path(path).exists()  # refused: the journal is left as it was
    said: list[str] = []
    lock = claim_target(str(path), str(path), said.append)
    try:
        assert lock.empty() and len(said) == 1 and "120 samples" in said[0]
        assert open_show(path).notice(recording=True) is None  # this recorder holds it
    finally:
        lock.drop()
    show = load_show(path)
    assert append_time(show) == show.duration
    with pytest.raises(ValueError, match="past the latest a take may start"):
        append_time(show.with_take("limbs", replace(show.layer("limbs").takes[0], start=2e7)))
