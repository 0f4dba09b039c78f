"""LTC read by libltc's decoder from the sound of libltc's own encoder (the library we bind is
also the client we did not write), at every rate, cut into any blocks, quiet or noisy; and the
chase on LTC: lock, a jump, silence (freewheel, then held), a deck rewinding. On a clock of
the test's: the capture times are given, nothing waits."""

from __future__ import annotations

import ctypes
import time

import numpy as np
import pytest

from penpuppet.control import ltc
from penpuppet.control.mtc import FPS, Chase, parse_position

pytestmark = pytest.mark.skipif(not ltc.available(), reason="libltc is not installed")
RATE = 48000


def decoded(sound: np.ndarray, block: int) -> list[ltc.LtcFrame]:
    with ltc.LtcDecoder(RATE) as d:
        return [f for k in range(0, sound.size, block) for f in d.write(sound[k : k + block])]


def test_the_binding_has_libltcs_layout() -> None:
    assert ctypes.sizeof(ltc._Frame) == 368  # LTCFrameExt of libltc 1.3 on this ABI (gcc's)
    assert ctypes.sizeof(ltc._Timecode) == 13


@pytest.mark.parametrize("rate", [0, 1, 2, 3])
def test_every_rate_reads_back_frame_for_frame_in_any_blocks(rate: int) -> None:
    start = parse_position("00:00:59;20" if rate == 2 else "23:59:59:20", rate)
    sound = ltc.encode(start, 90, RATE)  # across a minute (dropped labels), or midnight
    want = ltc.positions(start, 90)
    for block in (1, 441, 4096, sound.size):
        got = decoded(sound, block)
        assert [f.position for f in got] == want[: len(got)] and len(got) >= 89, (block, len(got))
        assert not any(f.reverse for f in got)
        starts = np.diff([f.start for f in got[1:]])  # a frame's worth of samples apart (the
        # first frame's start is the decoder's guess: it had no sync word before it)
        assert np.allclose(starts, RATE / FPS[rate], atol=RATE / FPS[rate] * 0.01)
    if rate == 2:
        labels = [str(p) for p in want]
        assert "00:01:00;00" not in labels and "00:01:00;02" in labels  # as drop-frame has it


def test_a_quiet_and_noisy_track_still_reads() -> None:
    start = parse_position("01:00:00:00", 1)
    rng = np.random.default_rng(4)
    quiet = ltc.encode(start, 50, RATE, volume_dbfs=-30.0)
    noisy = quiet + rng.normal(0.0, 0.003, quiet.size).astype(np.float32)
    got = decoded(noisy, 960)
    assert [f.position for f in got] == ltc.positions(start, 50)[: len(got)] and len(got) >= 48
    assert all(f.volume_dbfs == pytest.approx(-30.0, abs=3.0) for f in got)  # noise in it


@pytest.mark.parametrize("level", [-3.0, -18.0, -48.0, -60.0])
def test_a_track_has_its_level_without_an_offset_and_reads_at_any_level(level: float) -> None:
    """libltc's own samples are 8-bit (at -48 dBFS and below, no step at all): the encoder
    scales a loud track to the level, and the decoder brings a quiet one up for libltc."""
    start = parse_position("01:00:00:00", 1)
    sound = ltc.encode(start, 30, RATE, volume_dbfs=level)
    assert 20 * np.log10(np.abs(sound).max()) == pytest.approx(level, abs=0.01)
    assert abs(float(sound.mean())) < 1e-3 * 10 ** (level / 20)  # no DC: about its middle
    got = decoded(sound, 480)
    assert [f.position for f in got] == ltc.positions(start, 30)[: len(got)] and len(got) >= 28
    assert all(f.volume_dbfs == pytest.approx(level, abs=1.5) for f in got)


def test_noise_alone_is_no_timecode() -> None:
    rng = np.random.default_rng(5)
    for scale in (0.3, 1e-4):  # loud, and quiet enough for the decoder's gain to be at its most
        assert decoded(rng.normal(0.0, scale, RATE * 2).astype(np.float32), 960) == []


def chase_blocks(
    chase: ltc.LtcChase, sound: np.ndarray, first: float, block: int = 480, latency: float = 0.004
) -> float:
    """Feeds ``sound`` as a capture device would: each block when its last sample is in, plus
    a driver's latency; returns the clock after the last."""
    at = first
    for k in range(0, sound.size, block):
        piece = sound[k : k + block]
        at = first + (k + piece.size) / RATE
        chase.block(piece, at + latency)
    return at


def test_the_chase_locks_on_ltc_follows_a_jump_freewheels_and_holds() -> None:
    zero = parse_position("01:00:00:00", 1)
    chase = Chase(start=zero.time, max_drift=0.1, freewheel=0.5)
    follow = ltc.LtcChase(chase, RATE)
    assert chase.time(0.0) is None and chase.state == "waiting"
    run = ltc.encode(zero, 75, RATE)  # three seconds from the show's zero
    end = chase_blocks(follow, run, 10.0)
    assert chase.state == "locked" and chase.locks == 1
    # the show time at the clock's "now" is where the track is now (the latency taken off)
    assert chase.time(end + 0.004) == pytest.approx(end - 10.0, abs=0.002)
    later = parse_position("01:10:00:00", 1)  # the deck jumps ten minutes on
    end = chase_blocks(follow, ltc.encode(later, 50, RATE), end)
    assert chase.jumps == 1
    here = chase.time(end + 0.004)
    assert here is not None and here == pytest.approx(600.0 + 2.0, abs=0.05)
    assert chase.time(end + 0.3) == pytest.approx(here + 0.3 - 0.004, abs=0.002)  # freewheel
    assert chase.state == "freewheel"
    held = chase.time(end + 5.0)  # silent past the freewheel: held where it was last heard
    # (the last frame decoded is the 49th of 50: the last needs the next one's sync word)
    # held where it was last heard: when that frame had come whole (its start, its length)
    assert chase.state == "stopped" and held == pytest.approx(600.0 + 49 / 25, abs=0.015)


def test_a_deck_rewinding_stops_the_chase() -> None:
    zero = parse_position("01:00:00:00", 1)
    chase = Chase(start=zero.time)
    follow = ltc.LtcChase(chase, RATE)
    end = chase_blocks(follow, ltc.encode(zero, 50, RATE), 0.0)
    assert chase.state == "locked"
    chase_blocks(follow, ltc.encode(zero, 50, RATE)[::-1].copy(), end)
    assert follow.reversed > 10 and chase.state == "stopped"


def test_without_libltc_it_is_one_line(monkeypatch) -> None:
    ltc.library.cache_clear()
    monkeypatch.setattr(ltc.ctypes.util, "find_library", lambda name: None)

    def missing(name, *args, **kwargs):
        raise OSError(f"{name}: cannot open shared object file")

    monkeypatch.setattr(ltc.ctypes, "CDLL", missing)
    try:
        with pytest.raises(ltc.LtcError, match=r"^LTC needs libltc, .*apt install libltc11\)$"):
            ltc.LtcDecoder(RATE)
        assert not ltc.available()
    finally:
        ltc.library.cache_clear()


def test_timecode_ltc_writes_a_track_that_reads_back(tmp_path) -> None:
    import soundfile

    from conftest import run_cli

    track = tmp_path / "ltc.wav"
    made = run_cli("timecode", "ltc", "--rate", "29.97", "--offset", "00:09:59;00",
                   "--for", "2", "-o", str(track))  # fmt: skip
    assert made.returncode == 0, made.stderr
    assert (
        made.stderr
        == f"penpuppet: {track}: 60 frames of LTC from 00:09:59;00 at 29.97 fps, 2.002 s\n"
    )
    samples, rate = soundfile.read(track, dtype="float32")
    assert rate == 48000 and soundfile.info(track).subtype == "PCM_16"
    assert 20 * np.log10(np.abs(samples).max()) == pytest.approx(-18.0, abs=1.0)
    with ltc.LtcDecoder(rate, 29.97) as d:
        got = [f.position for f in d.write(samples)]
    start = parse_position("00:09:59;00", 2)
    assert got == ltc.positions(start, 60)[: len(got)] and len(got) == 59
    assert "00:10:00;00" in [str(p) for p in got]  # a tenth minute keeps its frames 0 and 1
    before = track.read_bytes()
    for args, said in [
        (["--for", "0"], "expected a positive number"),
        (["--for", "90000"], "at most a day of timecode"),
        (["--for", "1", "--level", "3"], "--level: expected -60 to 0 dBFS"),
        (["--for", "1", "--offset", "25:00:00:00"], "--offset timecode"),
    ]:
        bad = run_cli("timecode", "ltc", *args, "-o", str(track))
        assert bad.returncode != 0 and said in bad.stderr and "Traceback" not in bad.stderr
        assert said in bad.stderr.splitlines()[-1], bad.stderr  # one line (argparse's: after
        # its usage)
    wrong = run_cli("timecode", "ltc", "--for", "1", "-o", str(tmp_path / "ltc.mp3"))
    assert wrong.returncode == 1 and "written as a .wav file" in wrong.stderr
    assert track.read_bytes() == before and sorted(p.name for p in tmp_path.iterdir()) == [
        "ltc.wav"
    ]


def test_a_full_disk_is_one_line_and_the_old_track_stays(tmp_path) -> None:
    """The file size limit of the process stands in for a full disk (no root needed): the
    write fails part way; the old track is whole, no temporary file is left."""
    import resource
    import signal
    import subprocess

    from conftest import CLI, run_cli

    track = tmp_path / "ltc.wav"
    assert run_cli("timecode", "ltc", "--for", "1", "-o", str(track)).returncode == 0
    before = track.read_bytes()

    def small_files() -> None:
        signal.signal(signal.SIGXFSZ, signal.SIG_IGN)  # a write past it fails, not the process
        resource.setrlimit(resource.RLIMIT_FSIZE, (150_000, 150_000))

    full = subprocess.run([*CLI, "timecode", "ltc", "--for", "3", "-o", str(track)],
                          check=False, capture_output=True, text=True, timeout=60,
                          preexec_fn=small_files)  # fmt: skip
    assert full.returncode == 1 and "Traceback" not in full.stderr, full.stderr
    assert full.stderr.startswith(f"penpuppet: -o {track}: the track could not be written: ")
    assert full.stderr.count("\n") == 1
    assert track.read_bytes() == before and [p.name for p in tmp_path.iterdir()] == ["ltc.wav"]


def test_an_ltc_track_played_as_if_captured_is_chased_to_its_end(tmp_path) -> None:
    """``ltc:FILE``: the track in real time, a block each 10 ms, into the chase. Where it holds
    at the end is sample arithmetic (the last frame's position, and the samples heard since its
    start), whatever the machine's load."""
    import soundfile

    from conftest import wait_for
    from penpuppet.control.ltc_in import LtcInput

    zero = parse_position("01:00:00:00", 1)
    track = tmp_path / "t.wav"
    soundfile.write(track, ltc.encode(zero, 30, RATE, -18.0), RATE, subtype="PCM_16")
    said: list[str] = []
    chase = LtcInput(str(track), start=zero.time, freewheel=0.2, say=said.append)
    try:
        assert wait_for(lambda: chase.read(time.monotonic())[0] == "locked", 10.0)
        assert wait_for(lambda: chase.read(time.monotonic())[0] == "stopped", 10.0)
        _, held, label = chase.read(time.monotonic())
        assert label == "01:00:01:03"  # the 29th frame: the 30th has no sync word after it
        assert held == pytest.approx(28 / 25 + 1 / 25, abs=0.015)  # its start, and its length
        assert said == [f"ltc:{track}: the track ended"]
        assert chase.describe(time.monotonic())["state"] == "stopped" and chase.kind == "LTC"
    finally:
        chase.close()


def test_play_chases_an_ltc_track_end_to_end_and_bad_sources_are_one_line(tmp_path) -> None:
    import signal
    import subprocess

    from conftest import CLI, run_cli

    track = tmp_path / "ltc.wav"
    made = run_cli("timecode", "ltc", "--offset", "01:00:00:00", "--for", "2", "-o", str(track))
    assert made.returncode == 0, made.stderr
    play = subprocess.Popen(
        [*CLI, "play", "walk", "--output", "sim", "--chase", f"ltc:{track}",
         "--offset", "01:00:00:00", "--freewheel", "0.2"],
        stderr=subprocess.PIPE, text=True,
    )  # fmt: skip
    assert play.stderr is not None
    lines = []
    for line in play.stderr:  # (bounded: the track is two seconds)
        lines += [x for x in line.replace("\r", "\n").split("\n") if x.strip()]
        if "holding at" in line:
            break
    play.send_signal(signal.SIGINT)
    rest = play.communicate(timeout=30)[1]
    text = "\n".join(lines) + rest
    assert "penpuppet: timecode locked at 01:00:00:01" in text  # (two frames agreeing)
    assert "LTC 01:00:01:" in text and "locked" in text
    assert f"penpuppet: ltc:{track}: the track ended" in text and "Traceback" not in text
    (tmp_path / "notes.wav").write_text("not sound\n")
    for source, said in [
        (tmp_path / "none.wav", "no such file"),
        (tmp_path, "not a file"),  # a folder
        (tmp_path / "notes.wav", "not a sound file"),  # text, by its name a track
        ("no-such-microphone", "ltc:no-such-microphone: "),
    ]:
        bad = run_cli("play", "walk", "--output", "sim", "--chase", f"ltc:{source}")
        assert bad.returncode == 1 and said in bad.stderr and "Traceback" not in bad.stderr
        assert bad.stderr.count("\n") == 1, bad.stderr


def test_one_misread_frame_moves_nothing_and_a_real_jump_waits_a_frame() -> None:
    zero = parse_position("01:00:00:00", 1)
    per = round(RATE / 25)  # samples a frame at 25 fps
    track = ltc.encode(zero, 60, RATE)
    stray = ltc.encode(parse_position("02:00:00:00", 1), 1, RATE)  # one frame from elsewhere
    track[20 * per : 21 * per] = stray[:per]  # as noise might make one frame read
    chase = Chase(start=zero.time)
    follow = ltc.LtcChase(chase, RATE)
    end = chase_blocks(follow, track, 0.0)
    assert chase.jumps == 0 and follow.doubted >= 2  # the stray, and the frame after it
    assert chase.time(end + 0.004) == pytest.approx(end, abs=0.002)
    moved = ltc.encode(parse_position("01:05:00:00", 1), 30, RATE)  # a real jump: followed
    end = chase_blocks(follow, moved, end)
    assert chase.jumps == 1 and chase.time(end + 0.004) == pytest.approx(300.0 + 29 / 25, abs=0.05)
