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

from penpuppet.fileio import FileProblem, read_json, shown_path, write_atomic
from penpuppet.puppet.model import (
    BACKENDS,
    Puppet,
    limit_problems,
    puppet_from_dict,
    puppet_to_dict,
)
from penpuppet.rig import Rig, load_rig
from penpuppet.rig.files import _check_header, _shown, dumps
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
    write_atomic(path, dumps(data), kind=PUPPET_FORMAT)


def load_puppet(
    path: str | os.PathLike[str], rig: Rig | None = None, *, limits: bool = True
) -> tuple[Puppet, Rig]:
    """A puppet file and the rig it belongs to (``rig``, if given, must have its joints). With
    ``limits``, its ranges must also be able to become the rig's joint limits (as ``--puppet``
    attaches them); a show's own puppet is not held to that when the show loads."""
    p = Path(path)
    source = shown_path(p)
    try:
        data: Any = read_json(p)
    except FileProblem as e:
        raise RigError([Problem(e.where or "", e.message)], e.path) from None
    problems: list[Problem] = []
    if not _check_header(data, PUPPET_FORMAT, problems) or problems:
        raise RigError(problems, source)
    if rig is None:
        ref = data.get("rig")
        if not isinstance(ref, str) or not ref or "\0" in ref or len(ref) > 4096:
            raise RigError([Problem("$.rig", "expected a rig name or path")], source)
        local = p.parent / ref
        try:
            here = ref.endswith(".json") and local.exists()
        except OSError:  # a name too long for the file system
            here = False
        try:
            rig = load_rig(local if here else ref)
        except RigError as e:
            raise RigError(
                [Problem("$.rig", f"{e.source or ref}: {q}") for q in e.problems], source
            ) from None
    backend = data.get("backend")
    if not isinstance(backend, str) or backend not in BACKENDS:
        raise RigError(
            [Problem("$.backend", f"expected one of {', '.join(BACKENDS)}, got {_shown(backend)}")],
            source,
        )
    body = {k: v for k, v in data.items() if k not in ("format", "version", "rig", "backend")}
    try:
        puppet = puppet_from_dict(rig, backend, body)
    except RigError as e:
        raise RigError(e.problems, source) from None
    problems = limit_problems(rig, puppet) if limits else []
    if problems:
        raise RigError(problems, source)
    return puppet, rig
