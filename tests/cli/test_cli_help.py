"""The command line a maker meets first: help that says what each option does, clear refusals,
and lists a script can read (issue 15)."""

from __future__ import annotations

import argparse
import json
import shlex
from pathlib import Path

import pytest

from conftest import ROOT, run_cli
from penpuppet.cli import COMMANDS, build_parser, main, named


def _options(parser) -> list:
    sub = next(a for a in parser._actions if a.__class__.__name__ == "_SubParsersAction")
    return list(sub.choices.items())


def _tree(parser: argparse.ArgumentParser, name: str = "penpuppet"):
    """Every parser of the command line, the top one, the groups and each command, by name."""
    yield name, parser
    for action in parser._actions:
        if isinstance(action, argparse._SubParsersAction):
            for word, sub in action.choices.items():
                yield from _tree(sub, f"{name} {word}")


TREE = dict(_tree(build_parser()))


def test_the_tree_has_every_command() -> None:
    assert {name.removeprefix("penpuppet ") for name in TREE} - {"penpuppet"} == set(COMMANDS)


@pytest.mark.parametrize("name", list(TREE))
def test_each_command_has_a_description_an_example_and_help_for_each_option(name: str) -> None:
    parser = TREE[name]
    assert parser.description, f"{name}: no description"
    assert parser.epilog and parser.epilog.startswith("example: "), f"{name}: no example line"
    assert name in parser.epilog, f"{name}: the example is of another command"
    for action in parser._actions:
        if action.dest == "help" or isinstance(action, argparse._SubParsersAction):
            continue
        what = "/".join(action.option_strings) or action.dest
        assert action.help, f"{name} {what} has no help"
        assert action.help != argparse.SUPPRESS, f"{name} {what} is hidden"
    shown = parser.format_help()
    assert " ".join(parser.description.split()) in " ".join(shown.split())
    assert shown.rstrip().endswith("\n\n" + parser.epilog)  # the last line, whole


@pytest.mark.parametrize("name", list(TREE))
def test_each_example_line_is_a_command_line_that_parses(name: str) -> None:
    example = TREE[name].epilog.removeprefix("example: ")
    line = example[example.index("penpuppet ") :].rstrip(')"')
    words = shlex.split(line)[1:]
    args = build_parser(named(words)).parse_args(words)
    assert args.func is not None


def test_an_option_several_commands_take_says_one_thing() -> None:
    from penpuppet.cli.args import SHOW_HELP

    def every(parser, prefix=""):
        for name, sub in _options(parser) if parser._subparsers else ():
            yield f"{prefix}{name}", sub
            yield from every(sub, f"{prefix}{name} ")

    seen: dict[str, set[str]] = {}
    for name, parser in every(build_parser()):
        for action in parser._actions:
            if action.option_strings[:1] == ["--output"]:  # the puppet's, not -o FILE
                assert action.metavar == "SPEC", name
                assert action.help.startswith("the puppet's output: "), name
            elif action.dest == "show" and name == "recover":
                continue  # which takes a show file only
            elif action.dest == "show" and action.help.startswith("a show image "):
                continue  # the firmware's --show (sim link, flash): an image, or a show made one
            elif action.dest == "show":
                assert action.help == SHOW_HELP, name
            elif action.dest in ("start", "size", "record", "seconds", *TIMECODE):
                seen.setdefault(action.dest, set()).add(action.help)
    assert {dest: len(helps) for dest, helps in seen.items()} == {
        "size": 1,
        "record": 1,
        "start": 1,
        "seconds": 1,
        **dict.fromkeys(TIMECODE, 1),
    }


TIMECODE = ("chase", "mtc_out", "offset", "rate", "max_drift", "freewheel")  # play, serve, timecode


def test_the_outputs_the_help_lists_are_the_descriptors() -> None:
    from penpuppet.cli.args import OUTPUT_SPECS
    from penpuppet.cli.puppet import GUIDED, READ_BACK
    from penpuppet.puppet import OUTPUTS, descriptors

    assert list(OUTPUT_SPECS) == list(OUTPUTS)
    for d in descriptors():
        assert OUTPUT_SPECS[d.name].startswith(d.usage), d.name
        assert OUTPUTS[d.name].package == f"penpuppet.puppet.{d.name}"
    assert tuple(d.name for d in descriptors() if d.calibrate is not None) == GUIDED
    assert tuple(d.name for d in descriptors() if d.readable is not None) == READ_BACK


def test_a_gif_named_png_is_refused_and_nothing_written(tmp_path: Path) -> None:
    out = tmp_path / "x.png"
    result = run_cli("export", "walk", "--format", "gif", "-o", str(out))
    assert result.returncode == 1 and "the name says png and --format is gif" in result.stderr
    assert not out.exists()


def test_an_odd_mp4_size_is_said(tmp_path: Path) -> None:
    pytest.importorskip("imageio_ffmpeg")
    out = tmp_path / "x.mp4"
    result = run_cli(
        "export", "walk", "--format", "mp4", "-o", str(out), "--size", "65x49", "--fps", "2"
    )
    assert result.returncode == 0, result.stderr
    assert "--size 65x49: MP4 (H.264) needs even sizes: writing 64x48" in result.stderr


def test_demo_makes_its_folder_as_gui_does(tmp_path: Path) -> None:
    folder = tmp_path / "new" / "pictures"
    result = run_cli("demo", "-o", str(folder), "--no-play", "--size", "64x48")
    assert result.returncode == 0, result.stderr
    assert (folder / "walk.gif").is_file() and (folder / "child-ik.png").is_file()


def test_devices_has_headings_and_json(monkeypatch, capsys) -> None:
    import penpuppet.pen.hid.device as device_module
    from penpuppet.pen.hid.builder import standard_pen
    from penpuppet.pen.hid.sim import SimHid, SimTablet

    hid = SimHid([SimTablet(b"/dev/null", 0x256C, 0x006D, standard_pen(), [], name="Sim Tablet")])
    monkeypatch.setattr(device_module, "hid_module", lambda: hid)
    assert main(["devices"]) == 0
    out = capsys.readouterr().out
    assert "id         product     path" in out and "256c:006d  Sim Tablet  /dev/null" in out
    assert main(["devices", "--json"]) == 0
    data = json.loads(capsys.readouterr().out)
    assert data["tablets"][0]["id"] == "256c:006d" and data["tablets"][0]["access"] is True
    assert isinstance(data["serial_ports"], list)


def test_dev_shell_runs_piped_commands_in_the_environment() -> None:
    import subprocess

    root = ROOT
    result = subprocess.run(
        [str(root / "dev"), "shell"],
        input="echo $VIRTUAL_ENV; penpuppet --version\n",
        capture_output=True,
        text=True,
        timeout=600,
        check=False,
    )
    assert result.returncode == 0, result.stderr
    assert str(root / ".venv") in result.stdout and "penpuppet" in result.stdout


def test_a_pose_of_another_character_is_said_in_one_line(tmp_path: Path) -> None:
    pose = tmp_path / "child-pose.json"
    pose.write_text(json.dumps(json.loads(run_cli("ik", "child").stdout)["pose"]))
    result = run_cli("ik", "dog", "--pose", str(pose))
    assert result.returncode == 1
    lines = result.stderr.strip().splitlines()
    assert len(lines) == 1 and "this pose is for rig 'child', not 'dog'" in lines[0], lines


def test_the_status_line_fits_an_80_column_terminal_and_shows_no_minus_zero(monkeypatch) -> None:
    import io

    from penpuppet.puppet.sim.output import SimOutput
    from penpuppet.rig import load_rig
    from penpuppet.stage.status import StatusLine, live_line

    class Terminal(io.StringIO):
        def isatty(self) -> bool:
            return True

    monkeypatch.setenv("COLUMNS", "80")
    term = Terminal()
    line = StatusLine(term)
    line.update("x" * 135, force=True)
    assert all(len(part) <= 80 for part in term.getvalue().split("\r"))
    rig = load_rig("child")
    out = SimOutput(rig)
    pose = rig.rest
    angles = pose.angles.copy()
    angles[rig.index["hand_l"]] = -0.0001  # -0.0 in degrees, rounded
    out.send(type(pose).from_parts(-0.01, -0.04, angles))
    shown = live_line("walk 0.00/3.00 s", out.figures(), line.width)
    assert "hand_l +0°" in shown and "-0" not in shown and len(shown) <= 79
