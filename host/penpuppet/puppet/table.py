"""The outputs' table at work: finding an output's descriptor, the default puppet for it, and
opening it (see the package's docstring)."""

from __future__ import annotations

import importlib
import math
from collections.abc import Mapping
from typing import Any

from penpuppet.puppet.backend import BackendDescriptor, Output
from penpuppet.puppet.model import Channel, Puppet
from penpuppet.puppet.names import OUTPUTS
from penpuppet.puppet.output import PuppetOutput
from penpuppet.rig import Rig


def descriptor(name: str) -> BackendDescriptor:
    """The descriptor of the output ``name`` (its package imported now, if not yet)."""
    if name not in OUTPUTS:
        raise ValueError(f"unknown output {name!r} ({', '.join(OUTPUTS)})")
    found: BackendDescriptor = importlib.import_module(OUTPUTS[name].package).DESCRIPTOR
    return found


def descriptors() -> list[BackendDescriptor]:
    """Every output's descriptor, in the table's order."""
    return [descriptor(name) for name in OUTPUTS]


def puppet_backends() -> list[str]:
    """The outputs that have puppets (channels and their calibration), in the table's order."""
    return [d.name for d in descriptors() if d.addresses]


def default_puppet(rig: Rig, backend: str, options: Mapping[str, Any] | None = None) -> Puppet:
    """One channel per joint of the rig, neutral at its drawn angle, from the output's first
    address (PWM channels from 0, Feetech IDs from 1, DMX slots from 1, two a channel at 16
    bits), with the output's defaults."""
    kind = descriptor(backend)
    assert kind.defaults is not None, f"{backend} has no puppet"
    chosen = {**kind.default_options, **(options or {})}
    d = kind.defaults(chosen)
    step = kind.address_step(chosen)  # a 16-bit DMX channel takes two slots
    channels = []
    for i, joint in enumerate(rig.joints):
        zero = math.degrees(rig.rest_angles[i]) if rig.parent[i] >= 0 else 0.0
        channels.append(
            Channel(
                kind.first_address + step * i,
                joint.name,
                d.neutral,
                d.per_degree,
                d.minimum,
                d.maximum,
                d.speed,
                d.accel,
                d.neutral,
                round(zero, 6),
            )
        )
    return Puppet(backend, tuple(channels), d.rate, chosen)


def open_output(
    spec: str,
    rig: Rig,
    puppets: Mapping[str, Puppet] | None = None,
    puppet: Puppet | None = None,
) -> Output:
    """The output a spec names, driving ``puppet`` (a calibrated one), else the show's puppet
    for it among ``puppets``, else the default one."""
    name = spec.split(":", 1)[0]
    if puppet is not None and puppet.backend != name:
        raise ValueError(f"the puppet is for {puppet.backend}, the output is {spec}")
    if name not in OUTPUTS:
        raise ValueError(f"unknown output {spec!r}: this version drives {', '.join(OUTPUTS)}")
    kind = descriptor(name)
    if kind.direct is not None:  # poses as they are: no puppet, no calibration
        return kind.direct(spec, rig)
    assert kind.open is not None
    puppet = puppet or (puppets or {}).get(name) or default_puppet(rig, name)
    backend = kind.open(spec, puppet)
    try:
        return PuppetOutput(rig, puppet, backend, steady=kind.steady).start()
    except BaseException:
        backend.close()
        raise
