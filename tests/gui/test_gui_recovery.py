"""Nothing lost in the app: Save / Discard / Cancel before unsaved work is replaced, the title
and its modified marker, takes journaled as they are performed, a recovery copy offered after
a crash (the app killed with SIGKILL while recording), and a CLI recording cut off beside a
show offered for recovery when it is opened."""

from __future__ import annotations

import os
import select
import signal
import subprocess
import sys
import textwrap
import time
from collections.abc import Iterator
from pathlib import Path

import pytest

os.environ.setdefault("QT_QPA_PLATFORM", "offscreen")
pytest.importorskip("PySide6")
pytest.importorskip("pytestqt")

from penpuppet.gui.recovery import pending_entries, recovery_dir
from penpuppet.gui.window import MainWindow, make_window
from penpuppet.show.files import load_show, load_show_file, save_show
from penpuppet.show.journal import journal_path, read_journal
from penpuppet.show.recording import Recorder


class Answers:
    """Answers the window's questions in order; records what was asked."""

    def __init__(self) -> None:
        self.queue: list[str] = []
        self.asked: list[tuple[str, tuple[str, ...]]] = []
        self.unexpected: list[str] = []

    def __call__(self, window: MainWindow, title: str, text: str, buttons: tuple[str, ...]):
        """(Never raises: it runs inside Qt's event handlers.)"""
        self.asked.append((text, buttons))
        if not self.queue or self.queue[0] not in buttons:
            self.unexpected.append(f"{text!r} {buttons} (queued: {self.queue})")
            return "Discard" if "Discard" in buttons else buttons[-1]
        return self.queue.pop(0)


@pytest.fixture
def answers(monkeypatch, tmp_path) -> Iterator[Answers]:
    monkeypatch.setenv("XDG_STATE_HOME", str(tmp_path / "state"))
    a = Answers()
    monkeypatch.setattr(
        MainWindow, "ask", lambda w, title, text, buttons: a(w, title, text, buttons)
    )
    yield a
    assert not a.unexpected


@pytest.fixture
def walk(tmp_path) -> Path:
    path = tmp_path / "walk.json"
    save_show(load_show("walk"), path)
    return path


def opened(qtbot, path: Path | None = None) -> MainWindow:
    w = make_window(load_show_file(path) if path else None, path=path)
    qtbot.addWidget(w)
    w.show()
    return w


def edit(w: MainWindow) -> None:
    w.session.add_layer("extra")
    w.on_changed()


def entry_files() -> list[str]:
    folder = recovery_dir()
    return sorted(p.name for p in folder.iterdir()) if folder.is_dir() else []


def test_the_title_names_the_file_and_marks_unsaved_changes(qtbot, answers, walk) -> None:
    w = opened(qtbot, walk)
    assert w.windowTitle() == "walk.json[*] — penpuppet" and not w.isWindowModified()
    edit(w)
    assert w.isWindowModified() and w.session.modified
    w.undo()  # back to what the file holds
    assert not w.isWindowModified()
    w.redo()
    assert w.save() and not w.isWindowModified()
    assert [x.name for x in load_show_file(walk).layers][-1] == "extra"
    w2 = opened(qtbot)
    assert w2.windowTitle() == "untitled[*] — penpuppet"
    w.close()
    w2.close()
    assert not answers.asked  # nothing unsaved: nothing asked


@pytest.mark.parametrize("how", ["new", "open", "library", "quit"])
def test_unsaved_work_is_saved_discarded_or_kept_before_it_is_replaced(
    qtbot, answers, walk, tmp_path, how
) -> None:
    other = tmp_path / "other.json"
    save_show(load_show("long-jump"), other)
    original = walk.read_bytes()

    def replace(w: MainWindow) -> None:
        if how == "new":
            w.new_character()
        elif how == "open":
            w.open_path(str(other))
        elif how == "library":
            w._on_library(w.library.findText("character: dog"))
        else:
            w.close()

    def replaced(w: MainWindow) -> bool:
        if how == "quit":
            return not w.isVisible()
        return w.session.path != walk and "extra" not in [x.name for x in w.session.state.layers]

    w = opened(qtbot, walk)
    edit(w)
    answers.queue = ["Cancel"]
    replace(w)
    assert not replaced(w) and w.session.modified and walk.read_bytes() == original
    assert "Save" in answers.asked[-1][1] and "Discard" in answers.asked[-1][1]
    answers.queue = ["Discard"]
    replace(w)
    assert replaced(w) and walk.read_bytes() == original
    assert not entry_files()  # given up: no recovery copy

    w = opened(qtbot, walk)
    edit(w)
    answers.queue = ["Save"]
    replace(w)
    assert replaced(w) and "extra" in [x.name for x in load_show_file(walk).layers]
    assert not answers.queue
    w.close()
    assert not entry_files()


def test_a_take_is_on_disk_while_it_is_recorded_and_a_clean_quit_leaves_nothing(
    qtbot, answers, walk
) -> None:
    original = walk.read_bytes()
    w = opened(qtbot, walk)
    s = w.session
    s.mode = "perform"
    w.timeline.record.setChecked(True)
    t0 = time.monotonic()
    for i in range(20):
        s.perform(0.1 + 0.04 * i, 0.5, 0.7, 1, at=t0 + 0.01 * i)
    assert w.recovery is not None
    journal = w.recovery.journal_file
    contents = read_journal(journal)  # while still recording
    assert contents.kept == 20 and contents.header["take"]["key_set"] == "stride"
    assert contents.samples.x[-1] == pytest.approx(0.1 + 0.04 * 19)
    assert walk.read_bytes() == original  # the user's file is not saved behind their back
    assert w.isWindowModified()
    w.timeline.record.setChecked(False)
    assert not journal.exists()  # the take is in the recovery copy now
    copy = load_show_file(w.recovery.copy)
    assert len(copy.layer("limbs").takes) == 2
    answers.queue = ["Save"]
    w.close()
    assert len(load_show_file(walk).layer("limbs").takes) == 2
    assert not entry_files()


def test_a_signal_keeps_the_recovery_copy_and_the_next_start_offers_it(
    qtbot, answers, walk
) -> None:
    w = opened(qtbot, walk)
    edit(w)
    w.quit_without_asking = True  # as the signal handler does: no question
    w.close()
    assert not answers.asked and not w.isVisible()
    (found,) = pending_entries()
    assert found.original == walk.absolute() and "walk" in found.describe()

    later = opened(qtbot)
    answers.queue = ["Later"]
    assert not later.offer_recovery()
    assert len(pending_entries()) == 1  # kept
    answers.queue = ["Restore"]
    assert later.offer_recovery()
    s = later.session
    assert s.path == walk.absolute() and s.modified and later.isWindowModified()
    assert "extra" in [x.name for x in s.state.layers]
    assert later.windowTitle() == "walk.json[*] — penpuppet"
    assert not pending_entries()  # the window's own entry now (locked: not offered)
    later.quit_without_asking = True
    later.close()
    (again,) = pending_entries()
    third = opened(qtbot)
    answers.queue = ["Discard"]
    assert not third.offer_recovery()
    assert not pending_entries() and not (again.folder / f"{again.ident}.json").exists()
    third.close()


@pytest.mark.parametrize("answer", ["Recover", "Open without it", "Cancel"])
def test_a_show_with_a_cli_recording_cut_off_beside_it_offers_it(
    qtbot, answers, walk, answer
) -> None:
    show = load_show_file(walk)
    rec = Recorder(show, walk, show.layer("limbs"), start=0.0, key_set="stride")
    for i in range(30):
        rec.add(0.02 * i, 0.2 + 0.02 * i, 0.5, 1.0, 1)
    rec.journal.close()  # cut off: the journal stays, its lock free
    w = opened(qtbot)
    answers.queue = [answer]
    assert w.open_path(str(walk)) == (answer != "Cancel")
    assert "30 samples" in answers.asked[0][0]
    takes = len(w.session.state.layers[0].takes) if w.session.path == walk else None
    if answer == "Recover":
        assert takes == 2 and not journal_path(walk).exists()
        assert len(load_show_file(walk).layer("limbs").takes) == 2  # recovered into the file
        assert not w.session.modified
    elif answer == "Open without it":
        assert takes == 1 and journal_path(walk).exists()
    else:
        assert w.session.path is None and journal_path(walk).exists()
    w.close()


SCRIPT = textwrap.dedent(
    """
    import sys, time
    from pathlib import Path
    from PySide6.QtWidgets import QApplication
    app = QApplication([])
    from penpuppet.gui.window import make_window
    from penpuppet.show.files import load_show_file
    path = Path(sys.argv[1])
    w = make_window(load_show_file(path), path=path)
    w.show()
    s = w.session
    s.mode = "perform"
    w.timeline.record.setChecked(True)  # as the Record button (R) does
    t0 = time.monotonic()
    for i in range(50):
        s.perform(0.1 + 0.016 * i, 0.5 + 0.004 * i, 0.8, 1, at=t0 + 0.01 * i)
    print("fed", w.recovery.journal_file, flush=True)
    while True:
        app.processEvents()
        time.sleep(0.05)
    """
)


def test_the_app_killed_while_recording_offers_the_take_back(qtbot, answers, walk) -> None:
    original = walk.read_bytes()
    env = {**os.environ, "QT_QPA_PLATFORM": "offscreen"}
    proc = subprocess.Popen(
        [sys.executable, "-c", SCRIPT, str(walk)],
        env=env,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    try:
        ready, _, _ = select.select([proc.stdout], [], [], 60)
        line = proc.stdout.readline() if ready else ""
        assert line.startswith("fed "), proc.stderr.read() if proc.poll() is not None else line
        journal = Path(line.split(" ", 1)[1].strip())
        on_disk = read_journal(journal)  # what the process had written when it was killed
        assert on_disk.kept == 50
        # while it runs, its entry is not offered to anyone else
        assert not pending_entries()
    finally:
        proc.send_signal(signal.SIGKILL)
        proc.wait(timeout=30)
    assert walk.read_bytes() == original

    w = opened(qtbot)
    answers.queue = ["Restore"]
    assert w.offer_recovery()
    assert "50 samples" in answers.asked[0][0]
    s = w.session
    assert s.path == walk.absolute() and s.modified
    takes = s.show.layer("limbs").takes
    assert len(takes) == 2
    got = takes[-1].samples
    assert len(got) == on_disk.kept
    assert list(got.x) == pytest.approx(list(on_disk.samples.x))
    assert list(got.t) == pytest.approx(list(on_disk.samples.t))
    assert not journal.exists()
    answers.queue = ["Save"]
    w.close()
    assert len(load_show_file(walk).layer("limbs").takes) == 2
    assert not pending_entries() and not entry_files()


def test_an_unfinished_drawing_keeps_the_last_valid_copy(qtbot, answers) -> None:
    w = opened(qtbot)
    s = w.session
    s.add_joint(0, 0)
    s.add_joint(10, 0, link_from="root")
    assert w.autosave()
    s.add_joint(50, 50)  # a loose joint: not a rig, not a show
    assert s.show is None and not w.autosave()
    assert len(load_show_file(w.recovery.copy).rig.joints) == 2  # the last valid state
    w.quit_without_asking = True
    w.close()
    (found,) = pending_entries()
    assert found.original is None


def test_layers_made_for_a_take_are_recovered_with_it(qtbot, answers, walk) -> None:
    w = opened(qtbot, walk)
    s = w.session
    s.mode = "perform"
    w.timeline.record.setChecked(True)
    t0 = time.monotonic()
    for i in range(10):  # a drag of a hand: a new layer, with its mask, made for the take
        s.perform(1.0 + i, 2.0, joint="hand_r", at=t0 + 0.01 * i)
    contents = read_journal(w.recovery.journal_file)
    copy = load_show_file(w.recovery.copy)
    assert contents.header["layer"]["name"] in [x.name for x in copy.layers]
    assert copy.layer(contents.header["layer"]["name"]).mask is not None
    w.timeline.record.setChecked(False)
    answers.queue = ["Discard"]
    w.close()
    assert not entry_files()


def test_the_app_offers_on_start_what_a_crash_left(qtbot, answers, walk, monkeypatch) -> None:
    from penpuppet.gui import app

    w = opened(qtbot, walk)
    edit(w)
    w.quit_without_asking = True
    w.close()
    started: list[MainWindow] = []

    def run_loop(application, window) -> int:
        started.append(window)
        qtbot.addWidget(window)
        return 0

    monkeypatch.setattr(app, "exec_until_signalled", run_loop)
    answers.queue = ["Restore"]
    assert app.run(None, output="") == 0
    (window,) = started
    s = window.session
    assert s.path == walk.absolute() and "extra" in [x.name for x in s.state.layers]
    answers.queue = ["Discard"]
    window.close()
    assert not entry_files()


def test_the_app_started_on_a_show_with_a_journal_offers_to_recover_it(
    qtbot, answers, walk, monkeypatch
) -> None:
    from penpuppet.gui import app

    show = load_show_file(walk)
    rec = Recorder(show, walk, show.layer("limbs"), start=0.0, key_set="stride")
    for i in range(5):
        rec.add(0.02 * i, 0.2 + 0.02 * i, 0.5, 1.0, 1)
    rec.journal.close()
    started: list[MainWindow] = []
    monkeypatch.setattr(app, "exec_until_signalled", lambda a, w: started.append(w) or 0)
    answers.queue = ["Recover"]
    assert app.run(str(walk), output="") == 0
    (window,) = started
    qtbot.addWidget(window)
    assert len(window.session.state.layers[0].takes) == 2 and not journal_path(walk).exists()
    window.close()


def test_a_take_that_cannot_be_recovered_is_kept_and_the_document_restored(
    qtbot, answers, walk
) -> None:
    from penpuppet.show.recording import Journal

    w = opened(qtbot, walk)
    edit(w)
    w.quit_without_asking = True
    w.close()
    (found,) = pending_entries()
    header = {"layer": {"name": "limbs"}, "take": {"kind": "pen", "key_set": "nope", "start": 0}}
    journal = Journal(journal_path(found.copy), header)
    for i in range(3):
        journal.add(0.1 * i, 0.5, 0.5, 1.0, 1, 0.0, 0.0)
    journal.close()
    later = opened(qtbot)
    answers.queue = ["Restore", "Later"]
    assert not later.offer_recovery()
    assert "nope" in answers.asked[1][0]
    answers.queue = ["Restore", "Restore without the take"]
    assert later.offer_recovery()
    assert "extra" in [x.name for x in later.session.state.layers]
    (kept,) = pending_entries()  # the take's journal stays, offered again
    assert kept.ident == found.ident and journal_path(kept.copy).exists()
    answers.queue = ["Discard"]
    later.close()


def test_discard_then_a_cancelled_open_keeps_the_work_guarded(
    qtbot, answers, walk, monkeypatch
) -> None:
    # found by an outsider on Xvfb: Discard removed the recovery copy at once; the file
    # dialog was then cancelled, the unsaved layer stayed on screen, and a kill lost it
    from PySide6.QtWidgets import QFileDialog

    w = opened(qtbot, walk)
    edit(w)
    assert w.autosave() and any(n.endswith(".meta.json") for n in entry_files())
    monkeypatch.setattr(QFileDialog, "getOpenFileName", lambda *a, **k: ("", ""))
    answers.queue = ["Discard"]
    w.open_dialog()  # Discard, then Esc in the file chooser
    assert w.session.modified and "extra" in [x.name for x in w.session.state.layers]
    assert any(n.endswith(".meta.json") for n in entry_files())  # still guarded
    answers.queue = ["Discard"]
    w.close()
    assert not any(n.endswith(".json") for n in entry_files())  # given up: now it goes


def test_ctrl_q_quits_asking_first(qtbot, answers, walk) -> None:
    from PySide6.QtGui import QKeySequence

    w = opened(qtbot, walk)
    quits = [a for a in w.menuBar().actions()[0].menu().actions() if a.text() == "Quit"]
    assert quits and quits[0].shortcut() == QKeySequence(QKeySequence.StandardKey.Quit)
    edit(w)
    answers.queue = ["Cancel"]
    quits[0].trigger()
    assert w.isVisible() and answers.asked  # asked, and stayed
    answers.queue = ["Discard"]
    quits[0].trigger()
    assert not w.isVisible()


def message(w: MainWindow) -> str:
    return w.statusBar().currentMessage()


def test_every_entry_left_is_offered_and_what_was_done_is_said(qtbot, answers, walk) -> None:
    # found by outside testers: with several crashed documents only the first was offered,
    # and Restore said nothing of what it had restored
    for layer in ("first", "second", "third"):
        w = opened(qtbot, walk)
        w.session.add_layer(layer)
        w.on_changed()
        w.quit_without_asking = True
        w.close()
    assert len(pending_entries()) == 3
    later = opened(qtbot)
    answers.queue = ["Restore", "Keep for later", "Discard"]
    assert later.offer_recovery()
    titles_seen = [text for text, _ in answers.asked]
    assert len(titles_seen) == 3  # each one offered, the last two after the restore
    assert answers.asked[1][1] == ("Keep for later", "Discard")
    newest = pending_entries()  # the one kept; the restored one is the window's own now
    assert len(newest) == 1
    said = message(later)
    assert said.startswith("restored walk.json as it was at ") and "not saved yet" in said
    assert "1 kept for later" in said and "1 discarded" in said
    restored = {x.name for x in later.session.state.layers} & {"first", "second", "third"}
    assert len(restored) == 1  # the newest entry's document

    answers.queue = ["Later"]
    assert not later.offer_recovery(everything=True)
    assert message(later) == "1 kept for later (File > Recover… offers it)"
    answers.queue = ["Discard"]
    assert not later.offer_recovery(everything=True)
    assert message(later) == "1 discarded"
    assert not later.offer_recovery(everything=True)
    assert message(later).startswith("nothing to recover: the copies in ")  # its own
    assert "belong to a window open now" in message(later)
    answers.queue = ["Discard"]
    later.close()
    third = opened(qtbot)
    assert not third.offer_recovery(everything=True)
    assert message(third).startswith("nothing to recover: no unsaved work was left behind")
    third.close()


def test_a_restored_take_is_named_in_what_is_said(qtbot, answers, walk) -> None:
    from penpuppet.show.recording import Journal

    w = opened(qtbot, walk)
    edit(w)
    w.quit_without_asking = True
    w.close()
    (found,) = pending_entries()
    header = {"layer": {"name": "limbs"}, "take": {"kind": "pen", "key_set": "stride"}}
    journal = Journal(journal_path(found.copy), {**header, "take": {**header["take"], "start": 0}})
    for i in range(7):
        journal.add(0.1 * i, 0.5, 0.5, 1.0, 1, 0.0, 0.0)
    journal.close()
    later = opened(qtbot)
    answers.queue = ["Restore"]
    assert later.offer_recovery()
    assert "with the take that was cut off: 7 samples" in message(later)
    answers.queue = ["Discard"]
    later.close()


def test_the_journal_of_an_opened_show_is_said_once_the_show_is_open(qtbot, answers, walk) -> None:
    show = load_show_file(walk)
    rec = Recorder(show, walk, show.layer("limbs"), start=0.0, key_set="stride")
    for i in range(4):
        rec.add(0.02 * i, 0.2, 0.5, 1.0, 1)
    rec.journal.close()
    w = opened(qtbot)
    answers.queue = ["Recover"]
    assert w.open_path(str(walk))
    assert "recovered 4 samples" in message(w)  # not hidden by what opening says
    w.close()


def test_a_bundled_show_is_named_in_the_title(qtbot, answers) -> None:
    w = make_window(load_show("walk"))
    qtbot.addWidget(w)
    w.show()
    assert w.windowTitle() == "walk[*] — penpuppet"  # (was "untitled")
    w.new_character()
    assert w.windowTitle() == "untitled[*] — penpuppet"
    w.close()
