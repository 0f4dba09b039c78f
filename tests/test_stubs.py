"""The C extensions' type stubs (``rig/_ccd.pyi``, ``perform/_rbf.pyi``) against the compiled
modules: mypy's stubtest finds a name, a parameter or a class the binding and its stub disagree
on (the bindings' docstrings carry their signatures), so that what the type checker is told of
the C code stays what the C code is."""

from __future__ import annotations

import importlib
import os
import subprocess
import sys
from pathlib import Path

import pytest

import penpuppet

pytest.importorskip("mypy")

# where mypy finds the package and its stubs: an editable install's import hook is no path mypy
# follows, and stubtest passes a private module (``_ccd``) whose stub it cannot find
HOST = Path(penpuppet.__file__).resolve().parent.parent


@pytest.mark.parametrize("module", ["penpuppet.rig._ccd", "penpuppet.perform._rbf"])
def test_the_stub_matches_the_compiled_module(module: str, tmp_path: Path) -> None:
    compiled = Path(str(importlib.import_module(module).__file__))
    assert compiled.with_name(module.rsplit(".", 1)[1] + ".pyi").exists()  # beside the module
    result = subprocess.run(
        [sys.executable, "-m", "mypy.stubtest", module],
        cwd=tmp_path,  # its cache there
        env={**os.environ, "MYPYPATH": str(HOST)},
        capture_output=True,
        text=True,
        timeout=300,
        check=False,
    )
    assert result.returncode == 0, result.stdout + result.stderr
