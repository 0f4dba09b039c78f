"""Shell completion: the script ``penpuppet completion`` prints, sourced by a real bash and
asked as a TAB asks (COMP_WORDS, COMP_LINE), answers commands, subcommands, options, choices,
the bundled shows and characters, outputs, pen sources and files; zsh loads its script."""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

from conftest import run_cli

BIN = Path(sys.executable).parent  # where the console script `penpuppet` is

# c LINE: what one TAB at the end of LINE offers, one candidate a line
ASK = r"""
source <(penpuppet completion bash) || exit 3
c() {
  COMP_LINE="$1"; COMP_POINT=${#COMP_LINE}
  read -ra COMP_WORDS <<< "$COMP_LINE"
  [[ "$COMP_LINE" == *" " ]] && COMP_WORDS+=("")
  COMP_CWORD=$(( ${#COMP_WORDS[@]} - 1 )); COMPREPLY=()
  _python_argcomplete penpuppet
  printf '%s\n' "${COMPREPLY[@]}"
}
c "$LINE"
"""


def tab(line: str, cwd: Path) -> list[str]:
    env = {**os.environ, "PATH": f"{BIN}{os.pathsep}{os.environ.get('PATH', '')}", "LINE": line}
    done = subprocess.run(
        ["bash", "-c", ASK],
        capture_output=True,
        text=True,
        env=env,
        cwd=cwd,
        timeout=120,
        check=False,
    )
    assert done.returncode == 0, done.stderr
    return [w.strip() for w in done.stdout.splitlines() if w.strip()]


@pytest.mark.skipif(shutil.which("bash") is None, reason="no bash")
@pytest.mark.parametrize(
    ("line", "offered"),
    [
        ("penpuppet pl", ["play"]),  # a command
        ("penpuppet do", ["doctor"]),
        ("penpuppet sim ", ["feetech", "link", "sacn", "artnet"]),  # a group's commands
        ("penpuppet pen d", ["decode"]),
        ("penpuppet play --sp", ["--speed"]),  # an option
        ("penpuppet pen decode --d", ["--device"]),  # a subcommand's option
        ("penpuppet export walk --format ", ["csv", "gif", "mp4", "png"]),  # choices
        ("penpuppet completion ", ["bash", "zsh"]),
        ("penpuppet flash --port x --board nano", ["nano", "nano-old"]),
        ("penpuppet play w", ["walk"]),  # a bundled show
        ("penpuppet export sl", ["slither"]),
        ("penpuppet gui do", ["dog"]),  # a character, for its show
        ("penpuppet ik sn", ["snake"]),  # a rig
        ("penpuppet play walk --output fe", ["feetech:"]),  # an output
        # bash breaks words at ":" (COMP_WORDBREAKS): what follows the colon is offered
        ("penpuppet play walk --output pca9685:s", ["sim"]),
        ("penpuppet live --pen hidr", ["hidrec:"]),  # a pen source
    ],
)
def test_a_tab_offers(line: str, offered: list[str], tmp_path: Path) -> None:
    assert tab(line, tmp_path) == offered


def test_files_complete_where_a_file_goes(tmp_path: Path) -> None:
    (tmp_path / "my-show.json").write_text("{}")
    (tmp_path / "takes").mkdir()
    assert tab("penpuppet check my-", tmp_path) == ["my-show.json"]
    assert tab("penpuppet play ta", tmp_path) == ["takes/"]
    assert tab("penpuppet pen decode my", tmp_path) == ["my-show.json"]
    assert tab("penpuppet live --pen trace:my", tmp_path) == ["my-show.json"]  # after the ":"
    # a show, with the bundled names beside the files
    offered = tab("penpuppet play ", tmp_path)
    assert {"walk", "trot", "child", "dog", "my-show.json", "takes/"} <= set(offered)
    assert not [w for w in offered if w.startswith("-")]  # options wait for a -


@pytest.mark.skipif(shutil.which("zsh") is None, reason="zsh is not installed")
def test_zsh_loads_the_script_and_gets_answers(tmp_path: Path) -> None:
    script = run_cli("completion", "zsh")
    assert script.returncode == 0 and script.stdout.startswith("#compdef penpuppet")
    (tmp_path / "penpuppet.zsh").write_text(script.stdout)
    done = subprocess.run(
        ["zsh", "-f", "-c", "autoload -U compinit && compinit -u -D && "
         "source ./penpuppet.zsh && print -r -- $_comps[penpuppet]"],
        capture_output=True, text=True, cwd=tmp_path, timeout=120, check=False,
    )  # fmt: skip
    assert done.returncode == 0, done.stderr
    assert done.stdout.strip() == "_python_argcomplete"
    # what the script's function asks the command, as zsh asks it (the answer in a file, as
    # the script has it with ARGCOMPLETE_USE_TEMPFILES)
    answer = tmp_path / "answer"
    env = {
        **os.environ,
        "_ARGCOMPLETE": "1",
        "_ARGCOMPLETE_SHELL": "zsh",
        "_ARGCOMPLETE_STDOUT_FILENAME": str(answer),
        "COMP_LINE": "penpuppet export walk --format ",
        "COMP_POINT": "31",
    }
    subprocess.run(
        [str(BIN / "penpuppet")], env=env, stdin=subprocess.DEVNULL, capture_output=True,
        timeout=120, check=True,
    )  # fmt: skip
    words = answer.read_text().split("\x0b")
    assert [w.split(":")[0] for w in words] == ["csv", "gif", "mp4", "png"]


def test_an_unknown_shell_is_refused() -> None:
    result = run_cli("completion", "fish")
    assert result.returncode == 2 and "invalid choice: 'fish'" in result.stderr
