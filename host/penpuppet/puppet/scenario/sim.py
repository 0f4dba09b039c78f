"""The random runs of ``sim``: it must take every finite pose as sent, and nothing else."""

from __future__ import annotations

import random

from penpuppet.puppet.contract import Violation
from penpuppet.puppet.model import Puppet
from penpuppet.puppet.scenario.drive import Result, pose_for, schedule, targets
from penpuppet.puppet.sim.output import SimOutput
from penpuppet.rig import Rig


def run_sim(rng: random.Random, rig: Rig, puppet: Puppet, frames: int, result: Result) -> None:
    """``sim`` has no channels: it must take every finite pose as sent, and nothing else."""
    out = SimOutput(rig)
    result.runs = 1
    for what, units in zip(schedule(rng, frames), targets(rng, puppet, frames), strict=True):
        pose = pose_for(rig, puppet, units)
        if what == "stop":
            out.stop()
            try:
                out.send(pose)
                result.violations.append(Violation(0, result.frames, "took a pose after STOP"))
            except RuntimeError:
                pass
            out = SimOutput(rig)
            result.runs += 1
            continue
        if what != "send":
            continue
        try:
            out.send(pose, result.frames * 0.02)
        except ValueError:
            if pose.is_finite():
                result.violations.append(Violation(0, result.frames, "refused a finite pose"))
        else:
            if not pose.is_finite() or out.last is not pose:
                result.violations.append(Violation(0, result.frames, "took a bad pose"))
        result.commands += 1
        result.frames += 1
