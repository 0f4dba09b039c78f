"""``--output sim``: the simulated puppet, which takes every pose as it is (no puppet, no
calibration) and reports what it got."""

from __future__ import annotations

from penpuppet.puppet.backend import BackendDescriptor
from penpuppet.puppet.sim.output import SimOutput

DESCRIPTOR = BackendDescriptor(
    name="sim",
    usage="sim",
    direct=lambda spec, rig: SimOutput(rig),
)
