"""The pure C solver (host/penpuppet/rig/ccd.h) without Python, as the firmware core is tested:
its C tests (tests/rig/ccd/test_ccd.c) built warning-free under AddressSanitizer and UBSan, and its
libFuzzer target (tests/rig/ccd/fuzz_ccd.c) run for a fixed number of runs.

By hand, from the repository (RIG = host/penpuppet/rig, SRC = $RIG/ccd.c $RIG/ccd_sweep.c
$RIG/ccd_lsq.c); FLAGS = -std=c11 -g -O0 -Wall -Wextra -Werror -fno-sanitize-recover=all -I$RIG:
    gcc $FLAGS -fsanitize=address,undefined -o test_ccd tests/rig/ccd/test_ccd.c $SRC -lm
    clang $FLAGS -fsanitize=fuzzer,address,undefined -o fuzz_ccd tests/rig/ccd/fuzz_ccd.c $SRC -lm
    ./fuzz_ccd -max_len=400 -len_control=0 -max_total_time=60 CORPUS_DIR
"""

from __future__ import annotations

import platform
import shutil
import subprocess
from pathlib import Path

import pytest

from conftest import ROOT

RIG = ROOT / "host" / "penpuppet" / "rig"
HERE = ROOT / "tests" / "rig" / "ccd"
SOLVER = [str(RIG / f"{name}.c") for name in ("ccd", "ccd_sweep", "ccd_lsq")]
# -O0: a quarter of -O1's build time under the sanitizers; the extension's own build (setup.py)
# compiles the same files with -O2 -Wall -Wextra -Werror
FLAGS = ["-std=c11", "-g", "-O0", "-Wall", "-Wextra", "-Werror", "-fno-sanitize-recover=all"]
FUZZ_RUNS = 4000  # about a second; from an empty corpus with a fixed seed: reproducible


def build(compiler: str, sanitize: str, main: Path, out: Path) -> subprocess.CompletedProcess:
    sources = [str(main), *SOLVER]
    return subprocess.run(
        [compiler, *FLAGS, f"-fsanitize={sanitize}", f"-I{RIG}", "-o", str(out), *sources, "-lm"],
        capture_output=True,
        text=True,
        check=False,
    )


def test_the_solver_builds_without_python_and_passes_its_c_tests(tmp_path: Path) -> None:
    built = build("gcc", "address,undefined", HERE / "test_ccd.c", tmp_path / "test_ccd")
    assert built.returncode == 0, built.stderr  # no Python.h on the include path: pure C
    run = subprocess.run(
        [str(tmp_path / "test_ccd")], capture_output=True, text=True, timeout=120, check=False
    )
    assert run.returncode == 0, run.stdout[-3000:] + run.stderr[-3000:]
    lines = run.stdout.splitlines()
    assert lines[-1] == "ok" and not any(line.startswith("FAIL") for line in lines)
    assert "reachable goals on limited chains: 300 of 300 reached" in lines, lines


def test_the_solver_fuzz_target_finds_nothing_in_a_short_run(tmp_path: Path) -> None:
    if shutil.which("clang") is None:
        pytest.skip("clang is missing (Debian package clang)")
    runtime = subprocess.run(
        ["clang", f"-print-file-name=libclang_rt.fuzzer-{platform.machine()}.a"],
        capture_output=True,
        text=True,
        check=False,
    ).stdout.strip()
    if not Path(runtime).is_absolute():  # clang names a library it cannot find as given
        pytest.skip("clang has no libFuzzer here")
    fuzz = tmp_path / "fuzz_ccd"
    built = build("clang", "fuzzer,address,undefined", HERE / "fuzz_ccd.c", fuzz)
    assert built.returncode == 0, built.stderr
    corpus = tmp_path / "corpus"
    corpus.mkdir()
    run = subprocess.run(
        [str(fuzz), f"-runs={FUZZ_RUNS}", "-seed=1", "-max_len=400", "-len_control=0", str(corpus)],
        capture_output=True,
        text=True,
        timeout=300,
        check=False,
        cwd=tmp_path,  # a crash writes its input here
    )
    assert run.returncode == 0, run.stderr[-3000:]
    assert f"Done {FUZZ_RUNS} runs" in run.stderr and "ERROR" not in run.stderr
