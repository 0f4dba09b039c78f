"""``play`` of a show of several characters: one transport, each frame every character's pose
for the same show time to its own output; ``--output CHARACTER=SPEC`` picks each one's, the rest
play to sim. On real back-ends' twins: one character on the Feetech emulator (a pty), one on
sACN (a loopback receiver), what each received decoded."""

from __future__ import annotations

import re
import subprocess
from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import dataclass, field, replace
from pathlib import Path

import numpy as np
import pytest

from conftest import CLI, run_cli
from penpuppet.pen.trace import PanelSample
from penpuppet.puppet.feetech.bus import FeetechBus
from penpuppet.puppet.feetech.tables import MODELS
from penpuppet.puppet.figures import Figures
from penpuppet.puppet.sacn.sim import SacnReceiver
from penpuppet.rig import Pose
from penpuppet.show.files import load_ensemble_file, load_show, save_ensemble
from penpuppet.show.model import Character, Ensemble, Placement
from penpuppet.stage.live import live
from penpuppet.stage.play import play_troupe
from penpuppet.stage.troupe import Troupe

pytest.importorskip("scservo_sdk")
CENTRE = MODELS["sts3215"].centre  # where the emulator's servos start


def duet() -> Ensemble:
    shadow = replace(load_show("shadow-play"), name="shadow", audio=())
    skull = replace(load_show("hello"), name="skull", audio=())
    return Ensemble(
        "duet", (Character(shadow, Placement((-3.0, 0.0))), Character(skull, Placement((3.0, 0.0))))
    )


@dataclass
class Recorded:
    """An output that keeps what it is sent (the loop's side of the wire)."""

    sent: list[tuple[Pose, float | None]] = field(default_factory=list)
    lost: str | None = None
    stopped: bool = False

    def send(self, pose: Pose, now: float | None = None) -> None:
        self.sent.append((pose, now))

    def figures(self) -> Figures:
        return Figures("recorded", len(self.sent), 50.0, 0.0)

    def latency_p99_ms(self) -> float | None:
        return None

    def stop(self) -> None:
        self.stopped = True

    def close(self) -> None:
        self.stopped = True


class Ticks:
    """A test's clock: each sleep moves it on, nothing waits."""

    def __init__(self) -> None:
        self.now = 100.0

    def clock(self) -> float:
        return self.now

    def sleep(self, s: float) -> None:
        self.now += s


def test_every_frame_gives_each_character_its_pose_for_the_same_show_time() -> None:
    show = duet()
    outputs = {"shadow": Recorded(), "skull": Recorded()}
    ticks, times = Ticks(), []
    result = play_troupe(
        Troupe.of(show, outputs),  # type: ignore[arg-type]  # Recorded is an Output
        show.duration,
        t_from=1.0,
        t_to=2.0,
        rate=20.0,
        clock=ticks.clock,
        sleep=ticks.sleep,
        on_frame=lambda t, _audio: times.append(t),
    )
    assert result.frames == len(times) > 10 and times[0] == 1.0 and times[-1] == 2.0
    for c in show.characters:
        sent = outputs[c.name].sent
        assert len(sent) == len(times) and outputs[c.name].stopped
        for (pose, _), t in zip(sent, times, strict=True):
            want = c.show.composer.pose_at(t)
            assert np.array_equal(pose.values, want.values)
    # the same frame, the same instant: both sent together
    assert [n for _, n in outputs["shadow"].sent] == [n for _, n in outputs["skull"].sent]
    assert not np.array_equal(
        outputs["skull"].sent[0][0].values, outputs["skull"].sent[-1][0].values
    )  # the skull talks: its poses move over that second


@contextmanager
def feetech_bus(ids: list[int]) -> Iterator[str]:
    """``penpuppet sim feetech`` on its own process (a loaded machine does not starve its
    replies as a thread in this one can be starved): its pty's path."""
    spec = ",".join(str(i) for i in ids)
    proc = subprocess.Popen(
        [*CLI, "sim", "feetech", "--ids", spec], stdout=subprocess.PIPE, text=True
    )
    try:
        assert proc.stdout is not None
        first = proc.stdout.readline().strip()
        assert first.startswith("pty: "), first
        yield first.split(" ", 1)[1]
    finally:
        proc.terminate()
        proc.wait(30)


def test_two_characters_drive_feetech_and_sacn_together(tmp_path: Path) -> None:
    show = duet()
    save_ensemble(show, tmp_path / "duet.json")
    ids = [ch.address for ch in show.characters[0].show.puppet["feetech"].channels]
    with feetech_bus(ids) as pty, SacnReceiver() as twin:
        played = run_cli(
            "play", str(tmp_path / "duet.json"), "--from", "2.0", "--to", "2.6",
            "--output", f"shadow=feetech:{pty}",
            "--output", f"skull=sacn:4@127.0.0.1:{twin.port}",
        )  # fmt: skip
        assert played.returncode == 0, played.stderr
        assert twin.wait(lambda r: r.state(4).terminated)  # the stream ended at the stop
        bus = FeetechBus(pty)
        bus.open()
        try:
            present = bus.read_positions(ids)  # where the show's goals took the servos
        finally:
            bus.close()
    said = re.search(r"skull; sacn (\d+) frames", played.stderr)
    assert said is not None, played.stderr
    assert twin.state(4).frames == int(said[1]) + 3 and twin.state(4).gaps == 0
    assert len(set(twin.state(4).slots)) > 1  # the skull's channels, decoded: not all alike
    assert re.search(r"shadow; feetech \d+ frames", played.stderr), played.stderr
    assert sorted(present) == sorted(ids)
    assert any(v != CENTRE for v in present.values())  # moved from where they started


def test_the_cli_gives_each_character_its_output_and_the_rest_play_to_sim(tmp_path: Path) -> None:
    save_ensemble(duet(), tmp_path / "duet.json")
    with SacnReceiver() as twin:
        played = run_cli(
            "play", str(tmp_path / "duet.json"), "--to", "0.3",
            "--output", f"skull=sacn:2@127.0.0.1:{twin.port}",
        )  # fmt: skip
        assert played.returncode == 0, played.stderr
        assert twin.wait(lambda r: r.state(2).terminated and r.state(2).frames > 3)
    assert "penpuppet: shadow plays to sim (no --output shadow=SPEC)" in played.stderr
    assert "duet: played to 0.30 s:" in played.stderr
    assert "  shadow; sim " in played.stderr and "  skull; sacn " in played.stderr


@pytest.mark.parametrize(
    ("outputs", "said"),
    [
        (["sim"], "--output sim: show {f} has 2 characters (shadow, skull): give each its "
         "output as --output CHARACTER=SPEC"),
        (["dog=sim"], "--output dog=sim: show {f} has no character 'dog' (its characters: "
         "shadow, skull)"),
        (["skull=sim", "skull=pca9685:sim"], "--output skull=pca9685:sim: skull has its output "
         "already (sim)"),
    ],
)  # fmt: skip
def test_outputs_that_name_no_character_are_one_line(
    tmp_path: Path, outputs: list[str], said: str
) -> None:
    f = tmp_path / "duet.json"
    save_ensemble(duet(), f)
    played = run_cli("play", str(f), *(a for o in outputs for a in ("--output", o)))
    assert played.returncode == 1 and played.stderr.strip().endswith(said.format(f=f))
    assert played.stderr.count("\n") == 1


def test_a_show_of_one_character_takes_a_bare_spec_or_its_name(tmp_path: Path) -> None:
    for given in ("pca9685:sim", "walk=pca9685:sim"):
        played = run_cli("play", "walk", "--to", "0.1", "--output", given)
        assert played.returncode == 0, played.stderr
        assert "walk: played to 0.10 s; pca9685 " in played.stderr


def test_live_performs_one_character_and_the_others_play_along_at_its_times() -> None:
    show = duet()
    shadow = show.character("shadow").show
    samples = [PanelSample(50 + k / 100, 0.2 + k / 100, 0.5) for k in range(40)]
    performed, skull = Recorded(), Recorded()
    layer = shadow.layers[0]
    result = live(
        shadow,
        samples,
        performed,  # type: ignore[arg-type]  # Recorded is an Output
        layer=layer,
        key_set=shadow.key_sets[0].name,
        start=1.0,
        realtime=False,
        along=Troupe.of(show, {"skull": skull}),  # type: ignore[dict-item]
    )
    assert result.samples == 40 and performed.stopped and skull.stopped
    assert len(skull.sent) == len(performed.sent) == 40
    composer = show.character("skull").show.composer
    for k, (pose, _) in enumerate(skull.sent):
        at = 1.0 + (samples[k].t - samples[0].t)  # the show time the sample was performed at
        assert np.array_equal(pose.values, composer.pose_at(at).values)


def test_live_on_a_show_of_several_names_the_character_it_performs(tmp_path: Path) -> None:
    f = tmp_path / "duet.json"
    save_ensemble(duet(), f)
    trace = tmp_path / "pen.jsonl"
    trace.write_text("".join(f'{{"t": {k / 100}, "x": 0.3, "y": 0.5}}\n' for k in range(30)))
    # in real time (0.3 s): a DMX stream begins with its first pose, and --fast could end the
    # run before the stream's first tick
    base = ("live", "--pen", f"trace:{trace}", "--show", str(f))
    with SacnReceiver() as twin:
        done = run_cli(
            *base, "--character", "shadow", "--output", f"skull=sacn:3@127.0.0.1:{twin.port}"
        )
        assert done.returncode == 0, done.stderr
        assert twin.wait(lambda r: r.state(3).terminated and r.state(3).frames > 3)
    assert "shadow plays to sim" in done.stderr and "skull along; sacn " in done.stderr
    unnamed = run_cli(*base)
    assert unnamed.returncode == 1 and unnamed.stderr.strip().endswith(
        f"show {f} has 2 characters (shadow, skull): say which the pen performs with "
        "--character NAME"
    )
    recorded = run_cli(*base, "--character", "skull", "--record", str(f))
    assert recorded.returncode == 1 and "--record: show" in recorded.stderr
    assert load_ensemble_file(f).names == ("shadow", "skull")  # untouched


def test_the_bundled_duet_plays_with_no_output_given_every_character_to_sim() -> None:
    played = run_cli("play", "duet", "--to", "0.2", "--audio-device", "null")
    assert played.returncode == 0, played.stderr
    assert "penpuppet: shadow, skull play to sim (no --output shadow=SPEC)" in played.stderr
    assert "  shadow; sim " in played.stderr and "  skull; sim " in played.stderr
