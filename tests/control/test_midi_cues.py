"""MIDI notes fire cues through ``serve``: the notes sent by a MIDI output on a tcp: port
(mido's socket ports, as ``control/midi.py`` opens them: this machine has no MIDI system),
read by ``serve --midi``'s reader."""

from __future__ import annotations

import math
import socket
import threading

import mido
import pytest

from conftest import run_cli, wait_for
from penpuppet.control.midi import Output
from penpuppet.control.midi_cues import MidiCues, parse_fader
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
            "controls": 0,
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


def test_a_controller_is_a_fader_on_its_channel_and_a_stream_of_it_waits_once() -> None:
    show = load_show("shadow-play")
    spec = f"tcp:127.0.0.1:{free_port()}"
    desk = Output(spec)
    server = OscServer(("127.0.0.1", 0))
    faders = {7: parse_fader("7=elbow_f:-40:80")[1], 1: parse_fader("1=root_x:0:5")[1]}
    midi = MidiCues(spec, server.submit, faders)
    output, got, halt = SimOutput(show.rig), [], threading.Event()
    thread = threading.Thread(
        target=serve,
        args=(show, [output], server),
        kwargs={"halt": halt, "ready": got.append, "midi": midi},
    )
    thread.start()
    elbow = 2 + show.rig.index["elbow_f"]
    try:

        def connected() -> bool:
            desk.send(mido.Message("clock"))
            return bool(got) and desk.clients == 1

        assert wait_for(connected, 10.0)
        control: Controller = got[0]
        for value in range(0, 128):  # a fader pushed all the way up in one sweep, on channel 2
            desk.send(mido.Message("control_change", control=7, value=value, channel=2))
        desk.send(mido.Message("control_change", control=1, value=127))
        desk.send(mido.Message("control_change", control=9, value=50))  # no fader: passed over
        c = midi.counts
        assert wait_for(lambda: c.controls == 129, 5.0)

        def live() -> dict[int, float]:
            return dict(control.state.live)

        assert wait_for(lambda: live().get(elbow) == pytest.approx(math.radians(80)), 5.0)
        assert wait_for(lambda: live().get(0) == pytest.approx(5.0), 5.0)
        assert server.counts.dropped == 0  # the sweep waited once at a time, never filled it
        assert c.ignored >= 1 and c.notes == 0
        # the puppet's elbow goes there, within its limits (the sim output shows what it took)
        assert wait_for(lambda: abs(output.last.values[elbow] - math.radians(80)) < 1e-6, 10.0)
    finally:
        halt.set()
        thread.join(10.0)
        desk.close()


def test_fader_specs_are_checked_before_anything_opens() -> None:
    for bad, said in (
        ("7=jaw", "expected CC=CHANNEL:LOW:HIGH"),
        ("120=elbow_f:0:1", "a controller is a number from 0 to 119"),
        ("7=elbow_f:0:0", "two different numbers within 1e+06"),
        ("7=root_x:-1e300:1e300", "within 1e+06"),
        ("7=elbow_f:a:1", "LOW and HIGH are numbers"),
        ("7=tail:0:1", "no channel 'tail' in rig"),
    ):
        result = run_cli("serve", "shadow-play", "--midi", "tcp:127.0.0.1:9", "--midi-cc", bad)
        assert result.returncode == 1 and "Traceback" not in result.stderr, result.stderr
        assert said in result.stderr and result.stderr.count("\n") == 1, result.stderr
    twice = run_cli("serve", "shadow-play", "--midi", "tcp:127.0.0.1:9",
                    "--midi-cc", "7=elbow_f:0:1", "--midi-cc", "7=root_x:0:1")  # fmt: skip
    assert twice.returncode == 1 and "controller 7 given twice" in twice.stderr
    alone = run_cli("serve", "shadow-play", "--midi-cc", "7=elbow_f:0:1")
    assert alone.returncode == 1 and "--midi-cc needs --midi" in alone.stderr


def test_an_empty_port_is_one_line_and_a_sender_not_there_is_said() -> None:
    empty = run_cli("serve", "shadow-play", "--midi", "")
    assert empty.returncode == 1 and empty.stderr.count("\n") == 1, empty.stderr
    assert empty.stderr.startswith("penpuppet: --midi: expected a MIDI port"), empty.stderr
    spec = f"tcp:127.0.0.1:{free_port()}"  # nothing listens there
    waited = run_cli("serve", "shadow-play", "--midi", spec, "--osc", "0", "--seconds", "1")
    assert waited.returncode == 0, waited.stderr
    assert f"penpuppet: {spec}: waiting for the sender" in waited.stderr
