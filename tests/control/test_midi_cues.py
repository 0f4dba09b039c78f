"""MIDI notes fire cues through ``serve``: the notes sent by a MIDI output on a tcp: port
(mido's socket ports, as ``control/midi.py`` opens them: this machine has no MIDI system),
read by ``serve --midi``'s reader."""

from __future__ import annotations

import socket
import threading

import mido

from conftest import run_cli, wait_for
from penpuppet.control.midi import Output
from penpuppet.control.midi_cues import MidiCues
from penpuppet.control.osc import OscServer
from penpuppet.control.serve import Controller, serve
from penpuppet.puppet.sim.output import SimOutput
from penpuppet.show.files import load_show


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def test_a_cue_s_note_fires_it_and_other_messages_are_passed_over() -> None:
    show = load_show("shadow-play")  # stand 60, wave 62, bow 64
    spec = f"tcp:127.0.0.1:{free_port()}"
    keyboard = Output(spec)
    server = OscServer(("127.0.0.1", 0))
    midi = MidiCues(spec, server.submit)
    output, got, halt = SimOutput(show.rig), [], threading.Event()
    thread = threading.Thread(
        target=serve,
        args=(show, [output], server),
        kwargs={"halt": halt, "ready": got.append, "midi": midi},
    )
    thread.start()
    try:

        def connected() -> bool:  # the output takes a client as it sends: a clock tick
            keyboard.send(mido.Message("clock"))
            return bool(got) and keyboard.clients == 1

        assert wait_for(connected, 10.0)
        control: Controller = got[0]
        keyboard.send(mido.Message("note_on", note=62, velocity=90, channel=3))
        assert wait_for(lambda: [p.cue for p in control.state.layers] == ["wave"], 5.0)
        keyboard.send(mido.Message("note_on", note=64, velocity=0))  # a note-off: nothing
        keyboard.send(mido.Message("control_change", control=7, value=100))
        keyboard.send(mido.Message("note_off", note=62))
        keyboard.send(mido.Message("note_on", note=61, velocity=20))  # no cue's note
        keyboard.send(mido.Message("note_on", note=64, velocity=20))

        def base() -> str | None:
            return control.state.base.cue if control.state.base else None

        assert wait_for(lambda: base() == "bow", 5.0)
        c = midi.counts  # the clock ticks that came (how many, the connection's timing) too
        assert wait_for(lambda: c.notes == 3 and c.received == c.notes + c.ignored, 5.0)
        assert c.ignored >= 3  # the note-off as a zero velocity, the controller, the note-off
        assert control.status()["midi"] == {
            "received": c.received,
            "notes": 3,
            "ignored": c.ignored,
        }
    finally:
        halt.set()
        thread.join(10.0)
        keyboard.close()


def test_a_midi_input_that_cannot_be_opened_is_one_line() -> None:
    result = run_cli("serve", "shadow-play", "--midi", "no such keyboard")
    assert result.returncode == 1 and "Traceback" not in result.stderr
    assert result.stderr.startswith("penpuppet: no such keyboard: "), result.stderr
    assert result.stderr.count("\n") == 1
    bad = run_cli("serve", "shadow-play", "--midi", "tcp:nowhere")
    assert bad.returncode == 1 and "expected tcp:HOST:PORT" in bad.stderr
