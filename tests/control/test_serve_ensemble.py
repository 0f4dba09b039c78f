"""``serve`` of a show of several characters over OSC on loopback, through python-osc's own
client: each character's idle cue on its own outputs, one clock, cues addressed by the
character's name (``/penpuppet/CHARACTER/go CUE``), the unnamed addresses the first
character's, a MIDI note firing every character's cue of it."""

from __future__ import annotations

import json
import threading
from collections.abc import Iterator
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

import pytest
from pythonosc.udp_client import SimpleUDPClient

from conftest import wait_for
from penpuppet.control.osc import Command, OscServer
from penpuppet.control.serve import Controller, serve
from penpuppet.puppet.sim.output import SimOutput
from penpuppet.show.files import load_show, save_ensemble
from penpuppet.show.model import Character, Ensemble, Placement


def pair() -> Ensemble:
    shadow = replace(load_show("shadow-play"), name="shadow")
    twin = replace(shadow, name="twin")
    return Ensemble("pair", (Character(shadow), Character(twin, Placement((4.0, 0.0)))))


@dataclass
class Served:
    client: SimpleUDPClient
    server: OscServer
    control: Controller
    outputs: dict[str, SimOutput]

    def ask(self, address: str, *args: Any) -> dict[str, Any]:
        self.client.send_message(address, list(args))
        for _ in range(5):
            for m in self.client.get_messages(2.0):
                if m.address == "/reply" + address:
                    return json.loads(m.params[0])
        raise AssertionError(f"no reply to {address}")

    def status(self) -> dict[str, Any]:
        return self.ask("/penpuppet/status")["data"]

    def playing(self) -> dict[str, tuple[str | None, list[str]]]:
        return {c["name"]: (c["cue"], c["layers"]) for c in self.status()["characters"]}


@pytest.fixture
def served() -> Iterator[Served]:
    show = pair()
    outputs = {c.name: SimOutput(c.show.rig) for c in show.characters}
    server = OscServer(("127.0.0.1", 0))
    halt, got = threading.Event(), []
    cast = {name: [o] for name, o in outputs.items()}
    thread = threading.Thread(
        target=serve, args=(show, cast, server), kwargs={"halt": halt, "ready": got.append}
    )
    thread.start()
    assert wait_for(lambda: got and all(o.frames > 0 for o in outputs.values()), 10.0)
    client = SimpleUDPClient("127.0.0.1", server.address[1])
    try:
        yield Served(client, server, got[0], outputs)
    finally:
        halt.set()
        thread.join(10.0)
        client._sock.close()
    # one clock, one loop: every frame went to both characters' outputs
    assert outputs["shadow"].frames == outputs["twin"].frames == got[0].frames


def test_each_character_takes_its_own_cues_by_name(served: Served) -> None:
    assert served.playing() == {"shadow": ("stand", []), "twin": ("stand", [])}
    status = served.status()
    assert status["show"] == "pair" and status["cue"] == "stand"  # the first's, at the top
    assert [o["name"] for o in status["outputs"]] == ["sim", "sim"]
    assert served.ask("/penpuppet/replies", 1)["status"] == "ok"
    assert served.ask("/penpuppet/twin/go", "wave")["status"] == "ok"
    assert served.playing() == {"shadow": ("stand", []), "twin": ("stand", ["wave"])}
    assert served.ask("/penpuppet/go", "bow")["status"] == "ok"  # no name: the first's
    assert served.playing()["shadow"][0] == "bow" and served.playing()["twin"][0] == "stand"
    assert served.ask("/penpuppet/twin/stop", "wave")["status"] == "ok"
    assert wait_for(lambda: served.playing()["twin"] == ("stand", []))
    cues = served.ask("/penpuppet/twin/cues")
    assert cues["address"] == "/penpuppet/twin/cues"
    assert [c["name"] for c in cues["data"]] == ["stand", "wave", "bow"]
    assert served.ask("/penpuppet/nobody/go", "wave") == {
        "address": "/penpuppet/nobody/go",
        "status": "error",
        "data": "no character 'nobody' in show 'pair' (shadow, twin)",
    }
    ignored = served.status()["osc"]["ignored"]
    served.client.send_message("/penpuppet/twin/pause", [])  # the whole show's, not one's
    served.client.send_message("/penpuppet/a/b/go", ["wave"])
    assert wait_for(lambda: served.status()["osc"]["ignored"] == ignored + 2)
    assert served.status()["playing"]


def test_a_midi_note_fires_every_character_s_cue_of_it(served: Served) -> None:
    control = served.control
    wave = next(c.note for c in control.first.deck.cues.values() if c.name == "wave")
    served.server.submit(Command("note", (wave,), ("midi", 0), False))
    assert wait_for(lambda: all(a.state.layers for a in control.actors))
    assert served.playing() == {"shadow": ("stand", ["wave"]), "twin": ("stand", ["wave"])}


def test_serve_gives_each_character_its_outputs(tmp_path: Path) -> None:
    from conftest import run_cli

    f = tmp_path / "pair.json"
    save_ensemble(pair(), f)
    ran = run_cli("serve", str(f), "--osc", "0", "--seconds", "0.3", "--output", "twin=sim")
    assert ran.returncode == 0, ran.stderr
    assert "penpuppet: shadow plays to sim (no --output shadow=SPEC)" in ran.stderr
    assert "cues: shadow: stand, wave, bow; twin: stand, wave, bow" in ran.stderr
    bad = run_cli("serve", str(f), "--osc", "0", "--seconds", "0.3", "--output", "sim")
    assert bad.returncode == 1 and bad.stderr.strip().endswith(
        f"--output sim: show {f} has 2 characters (shadow, twin): give each character's "
        "outputs as --output CHARACTER=SPEC"
    )
