"""Puppet outputs: where poses go. ``open_output(spec, rig)`` picks one by its spec."""

from __future__ import annotations

from penpuppet.puppet.sim import SimOutput
from penpuppet.rig import Rig

OUTPUTS = ("sim",)


def open_output(spec: str, rig: Rig) -> SimOutput:
    kind = spec.split(":", 1)[0]
    if kind == "sim":
        return SimOutput(rig)
    raise ValueError(
        f"unknown output {spec!r}: this version drives {', '.join(OUTPUTS)} "
        "(feetech:, pca9685: and link: arrive with their back-ends)"
    )
