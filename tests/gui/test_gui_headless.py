"""The headless fallback, in fresh processes: a display that does not answer is no display,
the app's stand-in plays the show given to the output given, and bad arguments are one line."""

from __future__ import annotations

import os
import socket
import subprocess
from pathlib import Path

import pytest

from conftest import CLI
from penpuppet.gui.app import display_problem, x_answers


def silent_display() -> str:
    """An X display number that nothing serves here."""
    for n in range(150, 400):
        path = f"/tmp/.X11-unix/X{n}"
        if os.path.exists(path):
            continue
        with socket.socket(socket.AF_UNIX) as s:
            try:
                s.connect("\0" + path)
            except OSError:
                return f":{n}"
    pytest.skip("every display number answers")


def test_a_display_that_does_not_answer_is_no_display(tmp_path, monkeypatch) -> None:
    monkeypatch.delenv("QT_QPA_PLATFORM", raising=False)
    monkeypatch.delenv("WAYLAND_DISPLAY", raising=False)
    silent = silent_display()
    monkeypatch.setenv("DISPLAY", silent)
    assert display_problem() == f"no display (DISPLAY {silent} does not answer)"
    server = socket.socket(socket.AF_UNIX)  # a listening socket, XQuartz's way of naming it
    server.bind(str(tmp_path / "x"))
    server.listen(1)
    try:
        assert x_answers(f"{tmp_path / 'x'}:0")
        monkeypatch.setenv("DISPLAY", f"{tmp_path / 'x'}:0")
        assert display_problem() is None
    finally:
        server.close()
    assert not x_answers("not a display")
    monkeypatch.setenv("QT_QPA_PLATFORM", "offscreen")
    assert display_problem() is None


def run_headless(*args: str, display: str | None) -> subprocess.CompletedProcess[str]:
    env = {
        k: v
        for k, v in os.environ.items()
        if k not in ("DISPLAY", "WAYLAND_DISPLAY", "QT_QPA_PLATFORM")
    }
    if display is not None:
        env["DISPLAY"] = display
    return subprocess.run(
        [*CLI, "gui", *args], env=env, capture_output=True, text=True, timeout=300, check=False
    )


def test_headless_plays_the_show_given_to_the_output_given(tmp_path: Path) -> None:
    out = tmp_path / "out"
    result = run_headless(
        "long-jump", "--output", "pca9685:sim", "--demo-folder", str(out), display=silent_display()
    )
    assert result.returncode == 0, result.stderr  # not Qt's abort (134)
    assert result.stderr.splitlines()[0].endswith("running the headless demo instead")
    assert "does not answer" in result.stderr.splitlines()[0]
    assert (out / "child-ik.png").exists() and (out / "long-jump.gif").exists()
    last = result.stderr.strip().splitlines()[-1]
    assert last.startswith("long-jump: played to 3.20 s") and "pca9685" in last


def test_headless_with_a_bad_show_or_output_says_so_in_one_line(tmp_path: Path) -> None:
    out = tmp_path / "out"
    bad = run_headless("nosuch", "--demo-folder", str(out), display=None)
    assert bad.returncode == 1 and len(bad.stderr.splitlines()) == 1
    assert "nosuch" in bad.stderr and "Traceback" not in bad.stderr
    wrong = run_headless("walk", "--output", "bad:x", "--demo-folder", str(out), display=None)
    assert wrong.returncode == 1 and len(wrong.stderr.splitlines()) == 1
    assert "bad:x" in wrong.stderr
    assert not out.exists()  # nothing written


def test_a_window_smaller_than_the_minimum_is_refused_in_one_line(tmp_path: Path) -> None:
    png = tmp_path / "small.png"
    result = run_headless("walk", "--window", "800x600", "--screenshot", str(png), display=None)
    assert result.returncode == 1 and len(result.stderr.splitlines()) == 1
    assert "--window 800x600" in result.stderr and "1024x640" in result.stderr
    assert not png.exists()
