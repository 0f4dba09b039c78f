"""Every compiled module's stub (the ``.pyi`` beside it) against the binding itself, by mypy's
stubtest, all in one run: a C function whose signature, name or class changed without its stub
is found here, for every binding there is now or will be."""

from __future__ import annotations

from pathlib import Path

from conftest import ROOT, stubtest

PACKAGE = ROOT / "host" / "penpuppet"


def compiled_modules() -> list[str]:
    """Each ``.pyi`` with a compiled module of its name beside it, as a module name."""
    found = []
    for stub in sorted(PACKAGE.rglob("*.pyi")):
        if any(stub.parent.glob(stub.stem + ".*.so")) or any(stub.parent.glob(stub.stem + ".so")):
            found.append(".".join(stub.relative_to(ROOT / "host").with_suffix("").parts))
    return found


def test_every_compiled_module_has_its_stub_and_they_agree(tmp_path: Path) -> None:
    modules = compiled_modules()
    # the bindings there are: the IK core, the RBF, the live pose's arithmetic, the raster,
    # the safety step
    assert {"penpuppet.rig._ccd", "penpuppet.perform._rbf", "penpuppet.perform._compose",
            "penpuppet.render._raster", "penpuppet.puppet._limit"} <= set(modules)  # fmt: skip
    for so in PACKAGE.rglob("_*.so"):  # and no binding without a stub
        assert (so.parent / (so.name.split(".")[0] + ".pyi")).exists(), so
    result = stubtest(modules, tmp_path)
    assert result.returncode == 0, result.stdout + result.stderr
