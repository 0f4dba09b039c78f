"""Standalone playback on the simulated chip (simavr, the real ELF with a show image in its
flash): the walk played on its own matches the host's own playback of it, over a whole lap and
across the loop; a trigger pin starts its cue; a broken image plays nothing and STATUS says
why; a host takes the channels over and, when it leaves, the show resumes softly."""

from __future__ import annotations

import json
import subprocess
import sys
import time
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

import numpy as np
import pytest

from conftest import ROOT, sim_link
from penpuppet.bench.output import NullBackend
from penpuppet.puppet.files import puppet_for
from penpuppet.puppet.link import firmware
from penpuppet.puppet.link import protocol as p
from penpuppet.puppet.link.driver import LinkBus
from penpuppet.puppet.output import PuppetOutput
from penpuppet.show.files import load_show
from penpuppet.stage.play import play
from penpuppet.standalone.build import build_image
from penpuppet.standalone.image import ChannelConfig, Cue, Keys, ShowImage, encode

FRAME_US = 20_000


def read(path: Path) -> list[dict]:
    lines = path.read_text().split("\n")[:-1] if path.exists() else []
    return [json.loads(x) for x in lines if x.strip()]


def wait_until_simulated(pulses: Path, t_us: float, timeout: float = 120.0) -> list[dict]:
    """The pulses once the chip's own clock has passed ``t_us`` (its time runs free of ours)."""
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        got = read(pulses)
        if got and got[-1]["t_us"] >= t_us:
            return got
        time.sleep(0.1)
    raise AssertionError(f"the simulated chip did not reach {t_us / 1e6:.1f} s")


def by_channel(pulses: list[dict]) -> dict[int, np.ndarray]:
    out: dict[int, list[tuple[float, float]]] = {}
    for r in pulses:
        out.setdefault(r["channel"], []).append((r["t_us"], r["width_us"]))
    return {ch: np.array(v) for ch, v in out.items()}


class Ticked(PuppetOutput):
    """The host's own output, ticked at each pose ``play`` sends (its clock the test's)."""

    def __init__(self, *args: object, **kwargs: object) -> None:
        super().__init__(*args, **kwargs)  # type: ignore[arg-type]
        self.commands: list[np.ndarray] = []

    def send(self, pose, now=None) -> None:  # type: ignore[no-untyped-def]
        super().send(pose, now)
        self.commands.append(self.tick(now))


def host_playback(show, puppet, laps: int) -> np.ndarray:  # type: ignore[no-untyped-def]
    """``play --loop`` of the show at 50 Hz through the host's output loop, on a clock that
    steps a frame at a time: the commands it sends, a row a frame."""
    now = [0.0]

    def sleep(dt: float) -> None:
        now[0] += dt

    out = Ticked(
        show.rig,
        puppet,
        NullBackend(),
        rate_hz=50.0,
        threaded=False,
        clock=lambda: now[0],
        report=lambda s: None,
    )
    out.start()
    play(
        show,
        out,
        loop=True,
        clock=lambda: now[0],
        sleep=sleep,
        max_seconds=laps * show.duration - 1e-9,
    )
    return np.array(out.commands)


def test_the_walk_on_its_own_matches_the_hosts_playback_over_a_lap_and_its_loop(
    tmp_path: Path,
) -> None:
    show = load_show("walk")
    puppet = puppet_for(show.rig, "link", show.puppet)
    report = build_image(show, puppet, 0.5, loop=True)
    lap = report.image.duration  # ticks: a lap is the show's length (its end is its start)
    host = host_playback(show, puppet, 4)
    assert len(host) >= 4 * lap
    pulses = tmp_path / "pulses.jsonl"
    with sim_link(pulses, "simavr", "--show", "walk", "--loop"):
        got = by_channel(wait_until_simulated(pulses, (4 * lap + 10) * FRAME_US))
    for n, c in enumerate(sorted(puppet.channels, key=lambda c: c.address)):
        k = list(puppet.channels).index(c)
        t, width = got[c.address][:, 0], got[c.address][:, 1]
        frame = np.rint((t - t[0]) / FRAME_US).astype(int)
        steps = np.abs(np.diff(host[lap:, k]))
        bound = report.channels[n].error_us + steps.max() + 1.0  # the reducer's, a tick, 1 us
        # laps 2 and 3 of each (the first starts from rest: the chip's slew, the host's soft
        # start): compared frame by frame at the one offset that lines their laps up
        errors = []
        for shift in range(lap):
            chip = width[np.searchsorted(frame, lap + shift + np.arange(2 * lap))]
            errors.append(np.abs(chip - host[lap : 3 * lap, k]).max())
        assert min(errors) <= bound, (c.drive, min(errors), bound)
        assert width.min() >= c.minimum - 0.5 and width.max() <= c.maximum + 0.5


def one_channel_image(cues: tuple[Cue, ...]) -> bytes:
    """Channel 0 on pin 2 (no speed limit): 1000 us from tick 0 to 100, 2000 us from 101 to
    200."""
    return encode(
        ShowImage(
            (ChannelConfig(0, 2, 500, 2500, 0, 1500),),
            (Keys((0, 100, 101, 200), (2000, 2000, 4000, 4000)),),
            cues,
            200,
        )
    )


def test_a_trigger_pin_starts_its_cue(tmp_path: Path) -> None:
    image = tmp_path / "cues.ppsi"
    image.write_bytes(
        one_channel_image((Cue("a", 0, 100, power_up=True), Cue("b", 101, 200, trigger=14)))
    )
    pulses = tmp_path / "pulses.jsonl"
    with sim_link(pulses, "simavr", "--show", str(image), "--trigger", "14@3000"):
        got = by_channel(wait_until_simulated(pulses, 5_000_000))[0]
    before = got[got[:, 0] < 3_000_000]
    after = got[got[:, 0] > 3_200_000]
    assert len(before) > 100 and np.all(np.abs(before[:, 1] - 1000) <= 1.0)
    assert len(after) > 50 and np.all(np.abs(after[:, 1] - 2000) <= 1.0)
    first = got[np.abs(got[:, 1] - 2000) <= 1.0][0, 0]
    # debounced: low at two frames in a row, then its first frame
    assert 3_000_000 + 20_000 <= first <= 3_000_000 + 100_000, first


@contextmanager
def chip_with(image: bytes, folder: Path, pulses: Path) -> Iterator[str]:
    """The ELF built with ``image`` in its flash as it is (no host check), behind a pty."""
    show = folder / "raw.ppsi"
    show.write_bytes(image)
    built = firmware.build_avr(folder, show)
    assert built.returncode == 0, built.stderr
    assert firmware.build("simavr").returncode == 0
    proc = subprocess.Popen(
        firmware.argv("simavr", str(pulses), elf=folder / "penpuppet.elf"),
        stdout=subprocess.PIPE,
        stderr=subprocess.DEVNULL,
        text=True,
    )
    try:
        line = proc.stdout.readline().strip()
        assert line.startswith("pty: "), line
        yield line.split(" ", 1)[1]
    finally:
        proc.terminate()
        proc.wait(timeout=10)


@pytest.mark.parametrize(
    ("damage", "status"),
    [("crc", 5), ("truncated", 4), ("version", 3)],
)
def test_a_broken_image_plays_nothing_and_status_says_why(
    tmp_path: Path, damage: str, status: int
) -> None:
    good = bytearray(one_channel_image((Cue("a", 0, 200, loop=True, power_up=True),)))
    if damage == "crc":
        good[-1] ^= 1
    elif damage == "truncated":
        good = good[:-5]
    else:
        good[4] = 2
    pulses = tmp_path / "pulses.jsonl"
    with chip_with(bytes(good), tmp_path, pulses) as path:
        bus = LinkBus(path)
        bus.open()
        bus.handshake()
        report = bus.status()
        time.sleep(0.5)
        report = bus.status()
        bus.close()
    assert report.show == status and report.cue == 255 and report.show_flags == 0
    assert not report.configured and read(pulses) == []


def test_a_host_takes_over_and_the_show_resumes_softly_when_it_leaves(tmp_path: Path) -> None:
    image = tmp_path / "show.ppsi"
    image.write_bytes(
        encode(
            ShowImage(
                (ChannelConfig(0, 2, 500, 2500, 500, 1500),),  # 500 us/s: 10 us a frame
                (Keys((0, 100, 200), (2000, 4000, 2000)),),
                (Cue("swing", 0, 200, loop=True, power_up=True),),
                200,
            )
        )
    )
    pulses = tmp_path / "pulses.jsonl"
    with sim_link(pulses, "simavr", "--show", str(image)) as path:
        wait_until_simulated(pulses, 1_000_000)
        bus = LinkBus(path)
        bus.open()
        bus.handshake()
        assert bus.status().show_flags & 1  # it plays
        deadline = time.monotonic() + 60  # the chip's time runs free of ours
        while time.monotonic() < deadline:  # the host holds 2400 us until the chip is there
            bus.targets([4800])
            time.sleep(0.02)
            last = [r["width_us"] for r in read(pulses)[-36:] if r["channel"] == 0]
            if len(last) >= 3 and all(abs(w - 2400) <= 1.0 for w in last):
                break
        held = bus.status()
        assert held.show_flags & 2 and held.show == 0  # paused: the host has the channel
        bus.command(p.relax())
        bus.close()
        t_left = read(pulses)[-1]["t_us"]
        got = by_channel(wait_until_simulated(pulses, t_left + 3_000_000))[0]
    hosted = got[got[:, 0] <= t_left][-3:]
    assert np.all(np.abs(hosted[:, 1] - 2400) <= 1.0), hosted[:, 1]  # the host's target won
    resumed = got[got[:, 0] > t_left]
    assert len(resumed) > 50
    steps = np.abs(np.diff(resumed[:, 1]))
    assert steps.max() <= 10.0 + 0.5, steps.max()  # softly, at the channel's speed
    assert resumed[:, 1].min() < 2300  # and the show goes on


def test_the_native_build_plays_an_image_too(tmp_path: Path) -> None:
    image = tmp_path / "cues.ppsi"
    image.write_bytes(one_channel_image((Cue("a", 0, 200, loop=True, power_up=True),)))
    pulses = tmp_path / "pulses.jsonl"
    with sim_link(pulses, "native", "--show", str(image)):
        got = by_channel(wait_until_simulated(pulses, 5_000_000, timeout=20))[0]
    widths = set(np.round(got[:, 1]).astype(int))
    assert widths == {1000, 2000}, widths


def test_the_firmware_with_the_walk_fits_the_uno_and_flash_says_so(tmp_path: Path) -> None:
    from conftest import run_cli

    made = run_cli("flash", "--port", "/dev/null", "--show", "walk", "--dry-run")
    assert made.returncode == 0, made.stderr
    assert "of 32256 bytes of flash" in made.stderr  # standard output: the command alone
    hex_file = ROOT / "firmware" / "build" / "with-show" / "penpuppet.hex"
    assert made.stdout.split()[0] == "avrdude" and len(made.stdout.splitlines()) == 1
    assert str(hex_file) in made.stdout and hex_file.exists()
    # too big: an image near the format's limit does not fit beside the firmware
    keys = tuple(range(0, 8_001))  # 3 bytes a key: 24 KB, where 21 KB are free
    big = ShowImage(
        (ChannelConfig(0, 2, 500, 2500, 0, 1500),),
        (Keys(keys, tuple(2000 + 900 * (i % 2) for i in keys)),),
        (Cue("a", 0, 8_000, power_up=True),),
        8_000,
    )
    path = tmp_path / "big.ppsi"
    path.write_bytes(encode(big))
    refused = run_cli("flash", "--port", "/dev/null", "--show", str(path), "--dry-run")
    assert refused.returncode == 1 and "bytes too few" in refused.stderr, refused.stderr
    assert "Traceback" not in refused.stderr


def test_a_killed_sim_link_leaves_no_firmware_and_no_folder_behind(tmp_path: Path) -> None:
    import os
    import signal

    proc = subprocess.Popen(
        [sys.executable, "-m", "penpuppet", "sim", "link", "--engine", "native", "--show", "walk"],
        stdout=subprocess.PIPE,
        stderr=subprocess.DEVNULL,
        text=True,
    )
    line = proc.stdout.readline()
    assert line.startswith("pty: "), line
    children = [int(p) for p in os.listdir("/proc") if p.isdigit() and _parent(int(p)) == proc.pid]
    folders = [_image_folder(c) for c in children]
    assert children and all(f is not None for f in folders)
    deadline = time.monotonic() + 10
    while any(Path(f).exists() for f in folders) and time.monotonic() < deadline:
        time.sleep(0.05)  # removed once the firmware has read its image
    assert not any(Path(f).exists() for f in folders)
    os.kill(proc.pid, signal.SIGKILL)
    proc.wait(timeout=10)
    deadline = time.monotonic() + 10
    while any(Path(f"/proc/{c}").exists() for c in children) and time.monotonic() < deadline:
        time.sleep(0.05)
    assert not any(Path(f"/proc/{c}").exists() for c in children)  # it died with its parent


def _parent(pid: int) -> int | None:
    try:
        return int(Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[1])
    except (OSError, IndexError, ValueError):
        return None


def _image_folder(pid: int) -> str | None:
    try:
        argv = Path(f"/proc/{pid}/cmdline").read_bytes().split(b"\0")
    except OSError:
        return None
    for i, a in enumerate(argv):
        if a == b"--image":
            return str(Path(argv[i + 1].decode()).parent)
    return None
