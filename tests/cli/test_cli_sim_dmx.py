"""``sim sacn`` and ``sim artnet``: a DMX node run as a user runs it, fed by ``play`` over
loopback; its log is what the node decoded, checked against the puppet and what play says it
sent. Every wait bounded."""

from __future__ import annotations

import json
import re
import signal
import subprocess

import pytest

from conftest import CLI, run_cli
from penpuppet.puppet import default_puppet
from penpuppet.puppet.files import save_puppet
from penpuppet.rig import load_rig

pytest.importorskip("sacn")
pytest.importorskip("stupidArtnet")


def node(kind: str, *args: str) -> tuple[subprocess.Popen[str], int]:
    proc = subprocess.Popen(
        [*CLI, "sim", kind, "--listen", "127.0.0.1:0", *args],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    assert proc.stdout is not None
    first = proc.stdout.readline()
    found = re.fullmatch(r"listening: 127\.0\.0\.1:(\d+)\n", first)
    assert found, first + proc.stderr.read() if proc.stderr else first
    return proc, int(found.group(1))


@pytest.mark.parametrize(
    ("kind", "output"), [("sacn", "sacn:1@127.0.0.1:{}"), ("artnet", "artnet:127.0.0.1:0:{}")]
)
def test_the_node_decodes_what_play_sends(tmp_path, kind: str, output: str) -> None:
    log = tmp_path / "frames.jsonl"
    proc, port = node(kind, "--show", "walk", "--log", str(log))
    try:
        played = run_cli("play", "walk", "--to", "1", "--output", output.format(port))
        assert played.returncode == 0, played.stderr
    finally:
        proc.send_signal(signal.SIGTERM)  # stops it as Ctrl-C does: with its summary
        out, err = proc.communicate(timeout=30)
    assert proc.returncode == 0, err
    sent = int(re.search(rf"played to .*{kind} (\d+) frames", played.stderr).group(1))  # type: ignore[union-attr]
    rows = [json.loads(line) for line in log.read_text().splitlines()]
    # E1.31 ends a stream with three terminated packets; Art-Net's stop sends the last once more
    ends = 3 if kind == "sacn" else 1
    assert len(rows) == sent + ends, (len(rows), sent)
    assert [r["sequence"] for r in rows][:5] == (
        [0, 1, 2, 3, 4] if kind == "sacn" else [1, 2, 3, 4, 5]
    )
    assert sum(bool(r.get("terminated")) for r in rows) == (ends if kind == "sacn" else 0)
    puppet = default_puppet(load_rig("child"), kind)
    for row in rows:
        got = row["channels"]
        assert [(g["address"], g["drive"]) for g in got] == [
            (c.address, c.drive) for c in puppet.channels
        ]
        for c, g in zip(puppet.channels, got, strict=True):
            assert c.minimum <= g["value"] <= c.maximum
    assert len({json.dumps(r["channels"]) for r in rows}) > 10  # the walk moves in them
    lines = out.splitlines()
    assert any(line.startswith(f"{kind} ") and "0 lost, 0 late" in line for line in lines), out
    assert "hand_l " in out and "°)" in out  # each channel, in its units and degrees
    assert f"{len(rows)} frames taken" in err and "Traceback" not in err


def test_without_a_puppet_the_slots_in_use_are_shown(tmp_path) -> None:
    proc, port = node("sacn", "--seconds", "30")
    try:
        played = run_cli("play", "walk", "--to", "0.5", "--output", f"sacn:7@127.0.0.1:{port}")
        assert played.returncode == 0, played.stderr
    finally:
        proc.send_signal(signal.SIGINT)
        out, err = proc.communicate(timeout=30)
    assert proc.returncode == 0, err
    line = next(x for x in out.splitlines() if x.startswith("sacn 7: "))
    # a whole universe; 12 channels of 2 slots, the fine byte of a centred one 0
    assert re.search(r"; 512 slots, \d+ not 0: 1=128 3=128 ", line), line
    assert "(+" in line  # more than a line shows


def test_bad_arguments_are_one_line_and_touch_nothing(tmp_path) -> None:
    kept = tmp_path / "kept.jsonl"
    kept.write_text("mine\n")
    puppet = tmp_path / "feetech.json"
    save_puppet(default_puppet(load_rig("child"), "feetech"), "child", puppet)
    for args, said in [
        (["--listen", "localhost"], "expected an IPv4 address"),
        (["--listen", "127.0.0.1:70000"], "the port is 0 to 65535"),
        (["--faults", "drop=2"], "drop is a share from 0 to 1"),
        (["--faults", "lose=0.1"], "expected drop=P,reorder=P,seed=N"),
        (["--log", str(kept)], "File exists"),
        (["--puppet", str(puppet)], "is a puppet for feetech, not for sacn"),
        (["--faults", "drop=0.1,drop=0.2"], "drop is given twice"),
        (["--show", "nothing-like-it"], "nothing-like-it"),
    ]:
        result = run_cli("sim", "sacn", "--listen", "127.0.0.1:0", "--seconds", "1", *args)
        assert result.returncode == 1, (args, result.stderr)
        assert said in result.stderr and "Traceback" not in result.stderr, result.stderr
        assert result.stderr.count("\n") == 1, result.stderr
    assert kept.read_text() == "mine\n"
