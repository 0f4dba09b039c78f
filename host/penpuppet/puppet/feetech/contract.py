"""The safety contract on a Feetech bus: the emulator's log of instruction packets replayed into
control tables of our own, every goal checked against the registers as they were when it came."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from penpuppet.puppet.contract import ContractChecker
from penpuppet.puppet.feetech import protocol as p
from penpuppet.puppet.feetech.sim import Servo
from penpuppet.puppet.feetech.tables import MODELS, magnitude


def check_feetech(
    checker: ContractChecker,
    packets: Sequence[p.Packet],
    model_name: str,
    present: Sequence[float] | None = None,
) -> None:
    """Replay the instruction packets one run sent (from its opening) and check every goal.

    ``present`` is where each servo stood when the run opened (the emulator knows); goals are
    checked against the servo's registers as they were when each goal arrived.
    """
    model = MODELS[model_name]
    ids = [int(a) for a in checker.addresses]
    shadow = {i: Servo(i, model) for i in ids}
    index = {i: k for k, i in enumerate(ids)}
    goal_at = model.address("goal_position")
    checker.begin(None if present is None else np.asarray(present, dtype=np.float64))
    for pk in packets:
        touched: list[int] = []
        if pk.code == p.SYNC_WRITE and pk.ident == p.BROADCAST and len(pk.params) >= 2:
            address, size = pk.params[0], pk.params[1]
            for k in range(2, len(pk.params) - size, size + 1):
                ident = pk.params[k]
                if ident in shadow:
                    shadow[ident].write(address, pk.params[k + 1 : k + 1 + size])
                    if address <= goal_at + 1 < address + size:
                        touched.append(ident)
        elif pk.code == p.WRITE and pk.params:
            targets = ids if pk.ident == p.BROADCAST else [pk.ident] if pk.ident in shadow else []
            for ident in targets:
                shadow[ident].write(pk.params[0], pk.params[1:])
                if pk.params[0] <= goal_at + 1 < pk.params[0] + len(pk.params) - 1:
                    touched.append(ident)
        if not touched:
            continue
        values = np.zeros(len(ids))
        normal: list[int] = []
        for ident in touched:
            k, servo = index[ident], shadow[ident]
            goal = float(magnitude(servo.get("goal_position")))
            speed = magnitude(servo.get("goal_speed"))
            accel = servo.get("acceleration") * 100.0
            values[k] = goal
            if goal < checker.lo[k] - 0.5 or goal > checker.hi[k] + 0.5:
                checker.bad(k, f"goal {goal:.0f} outside {checker.lo[k]:g}..{checker.hi[k]:g}")
            soft = checker.soft_start * checker.vmax[k]
            limited = 0 < speed <= soft + 1 and 0 < accel <= checker.amax[k]
            if limited:
                checker.commands += 1
                checker.settle(k, goal)  # the servo moves itself there, slowly
                continue
            if servo.get("torque_enable") and not 0 < speed <= checker.vmax[k] + 1:
                checker.bad(
                    k,
                    f"goal speed register {speed} ({'full speed' if not speed else 'too fast'}) "
                    f"where the calibration allows {checker.vmax[k]:g}",
                )
            normal.append(k)
        if normal:
            checker.command(values, normal)
