"""Puppet files (``penpuppet-puppet``): one puppet's channels and calibration, for a named rig.

``{"format": "penpuppet-puppet", "version": 1, "rig": "child", "backend": "feetech",
"model": "sts3215", "rate_hz": 100, "channels": [...]}``; ``rig`` is a bundled rig's name or a
rig file's path (relative to the puppet file). ``penpuppet calibrate`` writes them; ``play`` and
``live`` take one with ``--puppet``.
"""

from __future__ import annotations

import os
from pathlib import Path
from typing import Any

from penpuppet.fileio import FileProblem, read_json, write_atomic
from penpuppet.puppet.model import Puppet, puppet_from_dict, puppet_to_dict
from penpuppet.rig import Rig, load_rig
from penpuppet.rig.files import dumps
from penpuppet.rig.model import Problem, RigError

PUPPET_FORMAT = "penpuppet-puppet"


def save_puppet(puppet: Puppet, rig_ref: str, path: str | os.PathLike[str]) -> None:
    data = {
        "format": PUPPET_FORMAT,
        "version": 1,
        "rig": rig_ref,
        "backend": puppet.backend,
        **puppet_to_dict(puppet),
    }
    write_atomic(path, dumps(data))


def load_puppet(path: str | os.PathLike[str], rig: Rig | None = None) -> tuple[Puppet, Rig]:
    """A puppet file and the rig it belongs to (``rig``, if given, must have its joints)."""
    p = Path(path)
    try:
        data: Any = read_json(p)
    except FileProblem as e:
        raise RigError([Problem(e.where or "$", e.message)], str(p)) from None
    if not isinstance(data, dict) or data.get("format") != PUPPET_FORMAT:
        raise RigError([Problem("$.format", f"expected {PUPPET_FORMAT!r}")], str(p))
    if rig is None:
        ref = data.get("rig")
        if not isinstance(ref, str):
            raise RigError([Problem("$.rig", "expected a rig name or path")], str(p))
        local = p.parent / ref
        rig = load_rig(local if ref.endswith(".json") and local.exists() else ref)
    body = {k: v for k, v in data.items() if k not in ("format", "version", "rig", "backend")}
    try:
        return puppet_from_dict(rig, str(data.get("backend")), body), rig
    except RigError as e:
        raise RigError(e.problems, str(p)) from None
