"""The puppet a calibration starts from, wherever it is written: a puppet file, a show's
puppet settings, or a rig's default puppet.

Here and not in ``puppet/``, because a show may be the source and ``puppet/`` comes before
``show/`` in the layer order.
"""

from __future__ import annotations

import os
from dataclasses import dataclass

from penpuppet.fileio import read_json
from penpuppet.puppet.files import PUPPET_FORMAT, load_puppet, puppet_for
from penpuppet.puppet.model import Puppet
from penpuppet.rig import Rig, load_rig
from penpuppet.rig.files import library_names as rig_names
from penpuppet.show.codec import is_show_file
from penpuppet.show.files import load_show


@dataclass(frozen=True)
class CalibrationSource:
    puppet: Puppet  # the puppet as it is before this calibration
    rig: Rig
    rig_ref: str  # how the puppet file written names its rig
    file: str  # the puppet file to write by default: the one given, else RIG-BACKEND.puppet.json


def calibration_source(source: str, backend: str) -> CalibrationSource:
    """The puppet for ``backend`` that ``source`` names: a puppet file, a show (a file or a
    bundled name), or a rig (a file or a bundled name, with its default puppet). A puppet
    file keeps its own back-end: the caller checks it is ``backend``."""
    data = None
    if os.path.isfile(source):
        data = read_json(source)
    is_puppet = isinstance(data, dict) and data.get("format") == PUPPET_FORMAT
    if is_puppet and isinstance(data, dict):
        puppet, rig = load_puppet(source)
        rig_ref = data["rig"]
    elif is_show_file(data) or (
        data is None and not os.path.exists(source) and source not in rig_names()
    ):
        show = load_show(source)
        rig, rig_ref = show.rig, show.rig.name
        puppet = puppet_for(rig, backend, show.puppet)
    else:
        rig = load_rig(source)
        rig_ref = source
        puppet = puppet_for(rig, backend, None)
    file = source if is_puppet else f"{rig.name}-{backend}.puppet.json"
    return CalibrationSource(puppet, rig, rig_ref, file)
