"""A show saved into another folder takes the files it names with it (its audio tracks' sound,
its skins' images): each one that would not be found from the new folder is copied beside it,
whole or not at all, never over another file, and a save that fails leaves nothing behind. The
bundled ``hello`` names its voice; recorded into a folder of its own, it still plays it."""

from __future__ import annotations

import subprocess
import sys
import textwrap
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
import soundfile
from PIL import Image

from conftest import run_cli
from penpuppet.fileio import FileProblem, copy_new
from penpuppet.show.attached import save_show_as
from penpuppet.show.audio import audio_report
from penpuppet.show.files import load_show, load_show_file
from penpuppet.show.model import AudioTrack, Show, Skin


def sound(path: Path, seconds: float, pitch: float = 220.0) -> Path:
    rate = 16_000
    t = np.arange(int(seconds * rate)) / rate
    soundfile.write(path, 0.3 * np.sin(2 * np.pi * pitch * t), rate, subtype="PCM_16")
    return path


def voiced_walk(folder: Path, *tracks: tuple[str, float]) -> Show:
    for name, seconds in tracks:
        sound(folder / name, seconds)
    audio = tuple(AudioTrack(name, 0.1 * i) for i, (name, _) in enumerate(tracks))
    return replace(load_show("walk"), folder=str(folder), audio=audio)


def files_in(folder: Path) -> list[str]:
    return sorted(p.relative_to(folder).as_posix() for p in folder.rglob("*"))


def test_saved_elsewhere_the_audio_goes_with_the_show_and_plays_from_there(tmp_path) -> None:
    home, away = tmp_path / "home", tmp_path / "away"
    home.mkdir(), away.mkdir()
    (home / "sounds").mkdir()
    show = voiced_walk(home, ("voice.wav", 0.5), ("sounds/bell.wav", 0.2))
    Image.new("RGBA", (40, 10), (200, 30, 30, 255)).save(home / "arm.png")
    show = replace(show, skins=(Skin(("elbow_l", "hand_l"), "arm.png"),))
    saved = save_show_as(show, away / "talk.json")
    assert [a.file for a in saved.audio] == ["talk-audio/voice.wav", "talk-audio/bell.wav"]
    assert saved.skins[0].image == "talk-images/arm.png" and saved.folder == str(away)
    assert (away / "talk-audio" / "voice.wav").read_bytes() == (home / "voice.wav").read_bytes()
    again = load_show_file(away / "talk.json")
    assert again.audio == saved.audio and audio_report(again) == []
    checked = run_cli("check", str(away / "talk.json"))
    assert checked.returncode == 0, checked.stderr
    # saved again where it is, nothing is copied twice; saved back home, it names them there
    save_show_as(again, away / "talk.json")
    assert files_in(away) == [
        "talk-audio",
        "talk-audio/bell.wav",
        "talk-audio/voice.wav",
        "talk-images",
        "talk-images/arm.png",
        "talk.json",
    ]
    home_again = save_show_as(again, home / "talk.json")
    assert [a.file for a in home_again.audio] == ["talk-audio/voice.wav", "talk-audio/bell.wav"]
    # (the copies were away: home had no talk-audio, so they came over)
    assert audio_report(load_show_file(home / "talk.json")) == []


def test_a_file_of_the_same_name_with_other_bytes_is_not_replaced(tmp_path) -> None:
    home, away = tmp_path / "home", tmp_path / "away"
    (away / "talk-audio").mkdir(parents=True), home.mkdir()
    show = voiced_walk(home, ("voice.wav", 0.5))
    theirs = sound(away / "talk-audio" / "voice.wav", 0.3, pitch=500.0).read_bytes()
    saved = save_show_as(show, away / "talk.json")
    assert saved.audio[0].file == "talk-audio/voice-1.wav"
    assert (away / "talk-audio" / "voice.wav").read_bytes() == theirs  # left as it was
    assert (away / "talk-audio" / "voice-1.wav").read_bytes() == (home / "voice.wav").read_bytes()
    # a copy already there with the same bytes is used, not made again
    again = save_show_as(show, away / "talk.json")
    assert again.audio[0].file == "talk-audio/voice-1.wav"
    assert files_in(away / "talk-audio") == ["voice-1.wav", "voice.wav"]


def test_copy_new_picks_a_free_name_and_never_replaces(tmp_path) -> None:
    source = tmp_path / "a.wav"
    source.write_bytes(b"one")
    folder = tmp_path / "into"
    folder.mkdir()
    (folder / "a.wav").write_bytes(b"other")
    (folder / "a-1.wav").symlink_to(source)  # a link is not a copy: not reused
    dest, made = copy_new(source, folder, "a.wav")
    assert (dest.name, made) == ("a-2.wav", True) and dest.read_bytes() == b"one"
    assert (folder / "a.wav").read_bytes() == b"other"
    assert copy_new(source, folder, "a.wav") == (dest, False)
    assert files_in(folder) == ["a-1.wav", "a-2.wav", "a.wav"]  # no temporary file left
    with pytest.raises(FileProblem, match=r"gone\.wav: cannot be read"):
        copy_new(tmp_path / "gone.wav", folder, "gone.wav")


FULL_DISK = """
import resource, signal, sys
from pathlib import Path
from penpuppet.fileio import FileProblem
from penpuppet.show.attached import save_show_as
from penpuppet.show.files import load_show
from dataclasses import replace
from penpuppet.show.model import AudioTrack

signal.signal(signal.SIGXFSZ, signal.SIG_IGN)  # a write past the limit fails (EFBIG)
resource.setrlimit(resource.RLIMIT_FSIZE, ({limit}, resource.RLIM_INFINITY))
tracks = tuple(AudioTrack(name) for name in {names!r})
show = replace(load_show("walk"), folder={home!r}, audio=tracks)
try:
    save_show_as(show, Path({target!r}))
except FileProblem as e:
    print(e)
    sys.exit(1)
"""


def save_with_a_limit(home: Path, target: Path, names: list[str], limit: int) -> str:
    script = FULL_DISK.format(limit=limit, names=names, home=str(home), target=str(target))
    done = subprocess.run(
        [sys.executable, "-c", textwrap.dedent(script)],
        capture_output=True,
        text=True,
        check=False,
        timeout=120,
    )
    assert done.returncode == 1, (done.stdout, done.stderr)
    assert "Traceback" not in done.stderr
    return done.stdout.strip()


def test_a_copy_that_fails_leaves_nothing_half_written(tmp_path) -> None:
    home, away = tmp_path / "home", tmp_path / "away"
    home.mkdir(), away.mkdir()
    sound(home / "short.wav", 0.2)  # 6 kB: copied whole
    sound(home / "long.wav", 4.0)  # 128 kB: past the limit, its copy fails
    said = save_with_a_limit(home, away / "talk.json", ["short.wav", "long.wav"], 64_000)
    assert said.startswith(str(away / "talk-audio" / "long.wav")) and "too large" in said
    assert files_in(away) == []  # the first copy, its folder and the temporary file are gone
    # an earlier show there is left as it was, its own copies too
    old = save_show_as(voiced_walk(home, ("short.wav", 0.2)), away / "talk.json")
    before = {p: (away / p).read_bytes() for p in files_in(away) if (away / p).is_file()}
    save_with_a_limit(home, away / "talk.json", ["short.wav", "long.wav"], 64_000)
    assert {p: (away / p).read_bytes() for p in files_in(away) if (away / p).is_file()} == before
    assert load_show_file(away / "talk.json").audio == old.audio


def test_a_show_that_cannot_be_written_takes_its_copies_back(tmp_path) -> None:
    home, away = tmp_path / "home", tmp_path / "away"
    home.mkdir(), away.mkdir()
    sound(home / "short.wav", 0.2)  # 6 kB copied, then the show (40 kB) does not fit
    said = save_with_a_limit(home, away / "talk.json", ["short.wav"], 20_000)
    assert said.startswith(str(away / "talk.json")) and "cannot write" in said
    assert files_in(away) == []


def test_hello_recorded_into_another_folder_still_says_its_line(tmp_path) -> None:
    pen = tmp_path / "pen.jsonl"
    pen.write_text("".join(f'{{"t": {k / 20}, "x": 0.5, "y": 0.4}}\n' for k in range(5)))
    (tmp_path / "shows").mkdir()
    target = tmp_path / "shows" / "mine.json"
    argv = ["live", "--fast", "--pen", f"trace:{pen}", "--show", "hello", "--record", str(target)]
    done = run_cli(*argv, "--audio-device", "null")
    assert done.returncode == 0, done.stderr
    assert load_show_file(target).audio == (AudioTrack("mine-audio/hello.wav"),)
    assert (tmp_path / "shows" / "mine-audio" / "hello.wav").read_bytes() == (
        Path(str(load_show("hello").folder)) / "hello.wav"
    ).read_bytes()
    checked = run_cli("check", str(target))
    assert checked.returncode == 0, checked.stdout + checked.stderr
