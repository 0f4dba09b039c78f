"""The table of outputs: each output is a folder exporting one descriptor, found by name and
imported only when used; a new output is a folder and a line in the table."""

from __future__ import annotations

import subprocess
import sys
import time
import types
from collections.abc import Mapping
from typing import Any

import numpy as np
import pytest

from penpuppet.fileio import FormatError
from penpuppet.puppet import OUTPUTS, default_puppet, descriptor, open_output, puppet_backends
from penpuppet.puppet.backend import HOBBY_SERVO, BackendDescriptor, Bad
from penpuppet.puppet.files import puppet_from_dict, puppet_to_dict
from penpuppet.puppet.names import Entry
from penpuppet.puppet.output import PuppetOutput
from penpuppet.rig import load_rig


def test_every_output_is_a_folder_with_one_descriptor() -> None:
    for name, entry in OUTPUTS.items():
        package = entry.package
        d = descriptor(name)
        assert isinstance(d, BackendDescriptor) and d.name == name
        assert package == f"penpuppet.puppet.{name}"
        # a puppet output opens a back-end and has channels; a direct one has neither
        assert (d.open is None) == (d.direct is not None) == (not d.addresses)
    assert puppet_backends() == ["pca9685", "feetech", "link", "sacn", "artnet"]
    with pytest.raises(ValueError, match="unknown output 'dmx'"):
        descriptor("dmx")


def test_an_output_is_imported_only_when_it_is_used() -> None:
    code = (
        "import sys; import penpuppet.puppet as p; p.open_output('sim', __import__("
        "'penpuppet.rig', fromlist=['load_rig']).load_rig('child')); "
        "print(sorted(m for m in sys.modules if m.startswith('penpuppet.puppet.')))"
    )
    loaded = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, check=True
    ).stdout
    assert "penpuppet.puppet.sim" in loaded
    for other in ("feetech", "pca9685", "link", "sacn", "artnet", "dmx"):
        assert f"penpuppet.puppet.{other}" not in loaded, loaded


def test_every_back_end_says_its_telemetry_events_and_safe_state() -> None:
    # the output loop asks these of every back-end, without probing for them
    from penpuppet.puppet.artnet.driver import ArtnetBackend
    from penpuppet.puppet.feetech.backend import FeetechBackend
    from penpuppet.puppet.feetech.bus import FeetechBus
    from penpuppet.puppet.link.driver import LinkBackend, LinkBus
    from penpuppet.puppet.pca9685.driver import PCA9685Backend
    from penpuppet.puppet.pca9685.sim import SimBus
    from penpuppet.puppet.sacn.driver import SacnBackend

    rig = load_rig("child")
    channels = default_puppet(rig, "link").channels
    for backend in (
        PCA9685Backend(SimBus(), [0x40], [0, 1]),
        FeetechBackend(FeetechBus("/dev/null"), [1, 2]),
        LinkBackend(LinkBus("/dev/null"), channels),
        SacnBackend(1, None, 5568, [1, 3], 16, [0, 0], [65535, 65535]),
        ArtnetBackend("127.0.0.1", 0, 6454, [1, 2], 8, [0, 0], [255, 255]),
    ):
        assert isinstance(backend.present_is_hint, bool)
        assert backend.events == [] and dict(backend.safe_state) == {}
        assert backend.faults() == [] and backend.readings() == []
    assert PCA9685Backend(SimBus(), [0x40], [0]).telemetry() == {}
    assert LinkBackend(LinkBus("/dev/null"), channels).telemetry() == {}


class ToyBackend:
    """A back-end that keeps what it was sent."""

    name = "toy"
    can_read = False
    unit = 0.0
    present_is_hint = False

    def __init__(self, sent: list[np.ndarray]) -> None:
        self.sent = sent
        self.events: list[str] = []
        self.safe_state: dict[int, str] = {}
        self.stopped = False

    def open(self) -> None:
        self.events.append("opened")

    def read_present(self) -> np.ndarray | None:
        return None

    def write(self, units: np.ndarray) -> None:
        self.sent.append(units.copy())

    def stop(self) -> None:
        self.stopped = True

    def close(self) -> None:
        pass

    def telemetry(self) -> dict[int, dict[str, float]]:
        return {0: {"frames": float(len(self.sent))}}

    def faults(self) -> list[str]:
        return []

    def readings(self) -> list[str]:
        return [f"{len(self.sent)} frames kept"]


def toy_options(data: Mapping[str, Any], where: str, bad: Bad) -> dict[str, Any]:
    gain = data.get("gain")
    if gain is None:
        return {}
    if not isinstance(gain, int | float) or not 0 < gain <= 10:
        bad(f"{where}.gain", "expected 0 to 10")
        return {}
    return {"gain": float(gain)}


def test_a_new_output_is_a_folder_and_a_line_in_the_table(monkeypatch) -> None:
    sent: list[np.ndarray] = []
    backends: list[ToyBackend] = []

    def open_toy(spec: str, puppet: Any) -> ToyBackend:
        backends.append(ToyBackend(sent))
        return backends[-1]

    folder = types.ModuleType("toy_output")  # what penpuppet/puppet/toy/__init__.py would be
    folder.DESCRIPTOR = BackendDescriptor(  # type: ignore[attr-defined]
        name="toy",
        usage="toy:PORT",
        open=open_toy,
        addresses=range(8),
        first_address=2,
        defaults=lambda options: HOBBY_SERVO,
        options={"gain": "only toy puppets have one"},
        check_options=toy_options,
    )
    monkeypatch.setitem(sys.modules, "toy_output", folder)
    monkeypatch.setitem(OUTPUTS, "toy", Entry("toy_output", "toy[:GAIN]"))  # the one line

    rig = load_rig("child")
    puppet = default_puppet(rig, "toy")
    assert [c.address for c in puppet.channels][:2] == [2, 3]
    assert puppet.rate_hz == HOBBY_SERVO.rate
    # its puppets: its addresses and its own field, checked where the others are
    data = puppet_to_dict(puppet)
    data["channels"] = data["channels"][:3]
    assert puppet_from_dict(rig, "toy", {**data, "gain": 2}).options == {"gain": 2.0}
    with pytest.raises(FormatError) as e:
        puppet_from_dict(rig, "toy", {**data, "gain": 20, "frequency_hz": 50})
    assert [(p.where, p.message) for p in e.value.problems] == [
        ("$.gain", "expected 0 to 10"),
        ("$.frequency_hz", "only PCA9685 puppets have one"),
    ]
    pwm = puppet_to_dict(default_puppet(rig, "pca9685"))
    with pytest.raises(FormatError, match=r"\$\.gain: only toy puppets have one"):
        puppet_from_dict(rig, "pca9685", {**pwm, "gain": 2})
    far = {**data, "channels": [{**data["channels"][0], "address": 8}]}
    with pytest.raises(FormatError, match="from 0 to 7, got 8"):
        puppet_from_dict(rig, "toy", far)
    # and it plays, through the calibration and the safety layer like any other
    out = open_output("toy:somewhere", rig, {"toy": puppet})
    assert isinstance(out, PuppetOutput)
    try:
        out.send(rig.rest)
        deadline = time.monotonic() + 10
        while len(sent) < 3 and time.monotonic() < deadline:
            time.sleep(0.01)
        assert len(sent) >= 3 and sent[-1].shape == (len(puppet.channels),)
        assert "toy: opened" in out.reported
    finally:
        out.stop()
    assert backends[-1].stopped
