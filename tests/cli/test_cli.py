"""The ``penpuppet`` command as a user runs it: output, exit codes, clear errors, no tracebacks."""

from __future__ import annotations

import importlib
import json
import math
import re
import subprocess
import sys
from pathlib import Path

import pytest
from PIL import Image

from conftest import ROOT, run_cli
from penpuppet import __version__
from penpuppet.cli import COMMANDS
from penpuppet.rig import joint_positions, load_rig


def fails(result: subprocess.CompletedProcess[str], code: int, *needles: str) -> None:
    assert result.returncode == code, (result.stdout, result.stderr)
    assert "Traceback" not in result.stderr
    for needle in needles:
        assert needle in result.stderr


def test_version_and_help() -> None:
    assert run_cli("--version").stdout.strip() == f"penpuppet {__version__}"
    helped = run_cli("--help")
    assert helped.returncode == 0
    for command in ("ik", "demo", "check", "rigs", "bench"):
        assert command in helped.stdout
    bare = run_cli()
    assert bare.returncode == 2 and "COMMAND" in bare.stdout


def test_help_and_version_load_nothing_heavy() -> None:
    # flash's --board choices are puppet/link/firmware.BOARDS, and puppet/ brings numpy
    light = [name.split() for name, c in COMMANDS.items() if name != "flash"]
    probe = (
        "import json, sys\n"
        "from penpuppet.cli import main\n"
        f"for argv in [['--help'], ['--version'], *[[*c, '--help'] for c in {light!r}]]:\n"
        "    try:\n"
        "        main(argv)\n"
        "    except SystemExit:\n"
        "        pass\n"
        "heavy = sorted(m for m in ('numpy', 'PIL', 'penpuppet.rig') if m in sys.modules)\n"
        "print('HEAVY', heavy)\n"
    )
    out = subprocess.run([sys.executable, "-c", probe], capture_output=True, text=True, check=True)
    assert out.stdout.strip().endswith("HEAVY []")


def test_a_commands_module_is_imported_only_for_it() -> None:
    probe = (
        "import sys\n"
        "from penpuppet.cli import main\n"
        "for argv in (['--help'], ['sim', '--help'], ['pen', 'decode', '--help']):\n"
        "    try:\n"
        "        main(argv)\n"
        "    except SystemExit:\n"
        "        pass\n"
        "    print('LOADED', sorted(m for m in sys.modules if m.startswith('penpuppet.cli.')))\n"
    )
    out = subprocess.run([sys.executable, "-c", probe], capture_output=True, text=True, check=True)
    loaded = [line for line in out.stdout.splitlines() if line.startswith("LOADED")]
    shared = "'penpuppet.cli.args', 'penpuppet.cli.completion'"  # options, and their completers
    assert loaded == [
        f"LOADED [{shared}]",
        f"LOADED [{shared}]",  # a group's help lists its commands, loads none
        f"LOADED [{shared}, 'penpuppet.cli.pen']",
    ]
    helped = run_cli("sim", "--help")
    assert helped.returncode == 0
    assert "a bus of Feetech servos" in helped.stdout and "run behind a pty" in helped.stdout
    for name, command in COMMANDS.items():  # each in the module the table names
        if command.module is not None:
            module = importlib.import_module(f"penpuppet.cli.{command.module}")
            assert hasattr(module, "setup_" + name.replace(" ", "_")), name
            assert hasattr(module, "cmd_" + name.replace(" ", "_")), name


def ik(*args: str) -> dict:
    result = run_cli("ik", *args)
    assert result.returncode == 0, result.stderr
    return json.loads(result.stdout)


def test_ik_without_a_target_prints_the_rest_pose() -> None:
    out = ik("child")
    rig = load_rig("child")
    assert out["iterations"] == 0 and out["residual"] == 0.0
    for joint in rig.joints:
        assert out["joints"][joint.name] == pytest.approx([joint.x, joint.y], abs=1e-9)
    assert out["pose"]["format"] == "penpuppet-pose"
    assert set(out["pose"]["angles_deg"]) == set(rig.joint_names)


def test_ik_moves_the_target_and_pins_the_other_effectors() -> None:
    rig = load_rig("child")
    rest = joint_positions(rig, rig.rest)
    out = ik("child", "--target", "hand_r=30,-20")
    assert out["converged"]
    assert math.dist(out["joints"]["hand_r"], (30, -20)) <= out["residual"] + 1e-9
    assert out["residual"] < 1e-3 * rig.mean_link_length
    assert out["pinned"] == ["hand_l", "foot_l", "foot_r"]
    for name in out["pinned"]:
        assert math.dist(out["joints"][name], rest[name]) < 1e-3 * rig.mean_link_length


def test_pin_and_free_choose_the_pins() -> None:
    assert ik("child", "--target", "hand_r=30,-20", "--free", "hand_l")["pinned"] == [
        "foot_l",
        "foot_r",
    ]
    assert ik("child", "--target", "hand_r=30,-20", "--pin", "foot_l")["pinned"] == ["foot_l"]
    both = ik("child", "--target", "hand_r=30,-20", "--target", "foot_l=-20,-120")
    assert both["pinned"] == ["hand_l", "foot_r"]
    assert math.dist(both["joints"]["foot_l"], (-20, -120)) < 0.1


def test_ik_starts_from_a_pose_file_and_reads_rig_files(tmp_path: Path) -> None:
    first = ik("child", "--target", "hand_l=-40,-30")
    pose = tmp_path / "pose.json"
    pose.write_text(json.dumps(first["pose"]))
    again = ik("child", "--pose", str(pose))
    assert again["joints"]["hand_l"] == pytest.approx(first["joints"]["hand_l"], abs=1e-9)
    rig_file = ROOT / "host/penpuppet/rig/library/dog.json"
    assert ik(str(rig_file))["rig"] == "dog"


def test_ik_draws_a_picture(tmp_path: Path) -> None:
    png = tmp_path / "ik.png"
    result = run_cli("ik", "snake", "--target", "tail=-100,40", "--png", str(png))
    assert result.returncode == 0
    assert Image.open(png).size == (640, 640)


def test_bad_arguments_are_explained() -> None:
    fails(run_cli("ik", "child", "--target", "hand_r=abc"), 2, "expected X,Y")
    fails(run_cli("ik", "child", "--target", "hand_r"), 2, "expected JOINT=X,Y")
    fails(run_cli("ik", "child", "--target", "hand_r=1,nan"), 2, "finite")
    fails(run_cli("ik", "child", "--target", "paw=1,2"), 1, "'paw' is not a joint of rig 'child'")
    fails(run_cli("ik", "child", "--target", "neck=1,2"), 1, "the root translates")
    fails(run_cli("ik", "child", "--target", "hand_r=1,2", "--target", "hand_r=3,4"), 1, "twice")
    fails(run_cli("ik", "child", "--free", "nobody"), 1, "'nobody' is not a joint")
    fails(run_cli("ik", "unicorn"), 1, "no bundled rig of that name")
    fails(run_cli("ik", "child", "--max-iterations", "-3"), 2, "expected 0 to 1000000 iterations")
    fails(run_cli("ik", "child", "--max-iterations", "1e23"), 2, "expected a whole number")
    fails(run_cli("ik", "child", "--max-iterations", "9" * 30), 2, "expected 0 to 1000000")
    fails(run_cli("ik", "child", "--tolerance", "0"), 2, "positive")
    fails(run_cli("ik", "child", "--pose", "/nonexistent/pose.json"), 1, "no such file")
    fails(run_cli("frobnicate"), 2, "invalid choice")


def test_check_prints_every_problem(tmp_path: Path) -> None:
    broken = tmp_path / "broken.json"
    broken.write_text(
        json.dumps(
            {
                "format": "penpuppet-rig",
                "version": 1,
                "name": "broken",
                "root": "z",
                "joints": [
                    {"name": "a", "x": 0, "y": 0},
                    {"name": "b", "x": 0, "y": 0},
                    {"name": "c", "x": 2, "y": 0},
                    {"name": "d", "x": 9, "y": 9},
                ],
                "links": [["a", "b"], ["b", "c"], ["c", "a"]],
            }
        )
    )
    result = run_cli("check", str(broken))
    fails(
        result,
        1,
        f"{broken}: $.links[0]: zero-length link",
        f"{broken}: $.links[2]: closes a cycle",
        "disconnected parts: {a, b, c}; {d}",
        "$.root: the root 'z' is not a joint",
    )
    ok = run_cli("check", "shadow")
    assert ok.returncode == 0 and "rig 'shadow'" in ok.stdout
    fails(run_cli("check", str(tmp_path)), 1, "is a folder")


def test_rigs_lists_the_library() -> None:
    out = run_cli("rigs").stdout.split("\n")
    assert [line.split()[0] for line in out if line] == ["child", "dog", "shadow", "skull", "snake"]


def test_demo_writes_its_pictures_and_says_where(tmp_path: Path) -> None:
    result = run_cli("demo", "-o", str(tmp_path), "--size", "320x240", "--no-play")
    assert result.returncode == 0, result.stderr
    assert str(tmp_path / "child-ik.png") in result.stdout
    assert str(tmp_path / "walk.gif") in result.stdout
    img = Image.open(tmp_path / "child-ik.png").convert("RGB")
    assert img.size == (320, 240)
    colours = {c for _, c in img.getcolors(maxcolors=1 << 20)}
    assert (255, 255, 255) in colours  # the white canvas
    assert any(b > 200 and r < 90 for r, g, b in colours)  # the blue root
    assert any(max(c) < 60 for c in colours)  # the dark links
    gif = Image.open(tmp_path / "walk.gif")
    assert gif.n_frames == 101 and gif.size == (320, 240)
    fails(run_cli("demo", "-o", str(tmp_path / "walk.gif")), 1, "not a folder")  # a file
    fails(run_cli("demo", "--size", "huge"), 2, "WIDTHxHEIGHT")


def test_demo_plays_the_walk_to_the_simulated_puppet(tmp_path: Path) -> None:
    result = run_cli("demo", "-o", str(tmp_path), "--size", "64x64")
    assert result.returncode == 0, result.stderr
    # 4 s at 50 Hz from its first frame: 201 frames, fewer when a busy machine made frames
    # late (play does not catch up in a burst: never more), so how many is the machine's
    played = re.search(r"walk: played to 4\.00 s; sim (\d+) frames at", result.stderr)
    assert played is not None and 100 <= int(played.group(1)) <= 201, result.stderr


def test_bench_prints_one_json_object_of_figures() -> None:
    result = run_cli("bench", "--only", "ik", "--quick")
    assert result.returncode == 0, result.stderr
    figures = json.loads(result.stdout)
    for key in (
        "ik_chain6_us",
        "ikpy_chain6_us",
        "ik_chain6_speedup",
        "ik_child_drag_us",
        "ik_child_drag_p99_us",
        "ik_chain100_us",
    ):
        assert isinstance(figures[key], float) and figures[key] > 0, key
    assert figures["ik_chain6_converged"] == 1.0
    assert all(key.startswith("ik") for key in figures)
    assert json.loads(run_cli("bench", "--only", "nothing-matches").stdout) == {}


def test_bench_covers_keys_pipeline_and_shows() -> None:
    result = run_cli("bench", "--only", "rbf", "--only", "pipeline", "--only", "show", "--quick")
    assert result.returncode == 0, result.stderr
    figures = json.loads(result.stdout)
    for key in (
        "rbf_fit_100keys_ms",
        "rbf_eval_1000keys_us",
        "pipeline_us",
        "pipeline_p99_us",
        "show_load_1min_ms",
        "show_1min_mb",
        "rbf_fit_speedup_vs_scipy",
    ):
        assert isinstance(figures[key], float) and figures[key] > 0, key


def test_ik_says_so_and_exits_3_when_the_goal_is_out_of_reach() -> None:
    result = run_cli("ik", "child", "--target", "hand_r=400,0")
    assert result.returncode == 3 and "Traceback" not in result.stderr
    assert "the goal is not reached: hand_r 333 from its goal" in result.stderr
    assert json.loads(result.stdout)["converged"] is False  # the nearest pose, still printed
    assert run_cli("ik", "child", "--target", "hand_r=40,0").returncode == 0
