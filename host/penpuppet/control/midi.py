"""MIDI ports by spec, for timecode and cues: what comes in is handed to a callback with its
arrival time (this machine's monotonic clock), what goes out is sent at once.

A spec is either a port's name as the MIDI system lists it (ALSA's sequencer through
python-rtmidi: ``penpuppet timecode ports`` lists them; ``virtual:NAME`` makes a port others
connect to), or ``tcp:HOST:PORT``: MIDI 1.0 bytes over TCP (as on a cable, parsed by
``wire.py``), for hosts with no MIDI system or to reach another machine. A ``tcp:`` output
listens at HOST:PORT and sends to every client that connects; a ``tcp:`` input connects to it
(and again, if it goes away).
"""

from __future__ import annotations

import contextlib
import os
import socket
import sys
import threading
import time
from collections.abc import Callable, Collection
from typing import Any

import mido

from penpuppet.control.wire import WireParser

Received = Callable[[Any, float], None]  # a mido.Message and its arrival time
RETRY_S = 0.5  # between attempts to reach a tcp: output
POLL_S = 0.2  # a tcp: input's longest wait for bytes before it looks whether it is closed
ALSA_SEQUENCER = "/dev/snd/seq"


class MidiError(ValueError):
    """A port that cannot be opened: the line says which and why."""


def _tcp(spec: str) -> tuple[str, int] | None:
    if not spec.startswith("tcp:"):
        return None
    host, _, port = spec[4:].rpartition(":")
    if not host or not port.isdigit() or not 0 < int(port) < 65536:
        raise MidiError(f"{spec}: expected tcp:HOST:PORT (a port from 1 to 65535)")
    return host, int(port)


def _no_midi(spec: str) -> MidiError:
    return MidiError(
        f"{spec}: no MIDI system here (ALSA's sequencer, {ALSA_SEQUENCER}, is missing: "
        "modprobe snd-seq, or use tcp:HOST:PORT)"
    )


def _midi_system(spec: str) -> None:
    """MidiError where there is no MIDI system to ask (asked anyway, ALSA prints complaints
    of its own on stderr before failing)."""
    if sys.platform.startswith("linux") and not os.path.exists(ALSA_SEQUENCER):
        raise _no_midi(spec)


def port_names(spec: str = "MIDI") -> tuple[list[str], list[str]]:
    """The MIDI system's (inputs, outputs); MidiError (naming ``spec``) where there is none."""
    _midi_system(spec)
    try:
        return list(mido.get_input_names()), list(mido.get_output_names())
    except Exception as e:  # rtmidi raises its own classes (SystemError among them)
        raise MidiError(f"{spec}: {e}") from None


class Input:
    """An open input: ``callback(message, arrival)`` for each message of the ``kinds`` asked
    (mido's type names; every kind when None), on the port's thread, until ``close``.
    ``skipped`` counts the messages of other kinds; ``say`` is told, in one line each, what
    happens to a ``tcp:`` connection."""

    def __init__(
        self,
        spec: str,
        callback: Received,
        say: Callable[[str], None] | None = None,
        kinds: Collection[str] | None = None,
    ) -> None:
        self.spec, self.callback = spec, callback
        self.say = say or (lambda line: None)
        self.kinds = None if kinds is None else frozenset(kinds)
        self.received = 0
        self.skipped = 0
        self._parser: WireParser | None = None
        self._closed = threading.Event()
        self._port: Any = None
        self._thread: threading.Thread | None = None
        address = _tcp(spec)
        if address is not None:
            self._thread = threading.Thread(
                target=self._from_tcp, args=address, name="midi-in", daemon=True
            )
            self._thread.start()
            return
        _midi_system(spec)
        name, virtual = (spec[8:], True) if spec.startswith("virtual:") else (spec, False)
        try:
            self._port = mido.open_input(name, virtual=virtual, callback=self._from_port)
        except OSError as e:  # an unknown name
            known = ", ".join(port_names(spec)[0]) or "none"
            raise MidiError(f"{spec}: no such MIDI input ({e}); inputs: {known}") from None
        except Exception as e:
            raise MidiError(f"{spec}: {e}") from None

    def _from_port(self, message: Any) -> None:
        if self.kinds is not None and message.type not in self.kinds:
            self.skipped += 1
            return
        self.received += 1
        self.callback(message, time.monotonic())

    def _from_tcp(self, host: str, port: int) -> None:
        told = False
        while not self._closed.is_set():
            try:
                conn = socket.create_connection((host, port), timeout=RETRY_S)
            except OSError as e:
                if not told:
                    self.say(f"{self.spec}: waiting for the sender ({e.strerror or e})")
                    told = True
                self._closed.wait(RETRY_S)
                continue
            told = False
            came = time.monotonic()
            self._port = conn
            parser = self._parser = WireParser(self.kinds)
            conn.settimeout(POLL_S)  # to see close() between reads
            try:
                while not self._closed.is_set():
                    try:
                        data = conn.recv(4096)
                    except TimeoutError:
                        continue
                    if not data:
                        break
                    at = time.monotonic()
                    for message in parser.feed(data):
                        self.received += 1
                        self.callback(message, at)
                    self.skipped = parser.skipped
            except OSError:
                pass  # the sender went away: connect again
            finally:
                with contextlib.suppress(OSError):
                    conn.close()
            if not self._closed.is_set():
                self.say(f"{self.spec}: the sender went away; waiting for it")
                told = True
                if time.monotonic() - came < 1.0:  # it went at once: not again at once
                    self._closed.wait(RETRY_S)

    def close(self) -> None:
        self._closed.set()
        if self._thread is not None:
            self._thread.join(timeout=2.0)
        elif self._port is not None:
            with contextlib.suppress(Exception):
                self._port.close()


class Output:
    """An open output: ``send(message)``. A ``tcp:`` one listens and sends to every client
    connected (each new one is first sent ``greeting()``'s messages, such as where the
    timecode stands); a client that stops reading is dropped."""

    def __init__(self, spec: str, greeting: Callable[[], list[Any]] | None = None) -> None:
        self.spec = spec
        self.greeting = greeting
        self._clients: list[socket.socket] = []
        self._server: socket.socket | None = None
        self._port: Any = None
        address = _tcp(spec)
        if address is not None:
            server = socket.socket(socket.AF_INET, socket.SOCK_STREAM)
            try:
                server.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
                server.bind(address)
                server.listen(8)
            except OSError as e:
                server.close()
                raise MidiError(f"{spec}: cannot listen there ({e.strerror or e})") from None
            server.setblocking(False)
            self._server = server
            return
        _midi_system(spec)
        try:
            if spec.startswith("virtual:"):
                self._port = mido.open_output(spec[8:], virtual=True)
            else:
                self._port = mido.open_output(spec)
        except OSError as e:
            known = ", ".join(port_names(spec)[1]) or "none"
            raise MidiError(f"{spec}: no such MIDI output ({e}); outputs: {known}") from None
        except Exception as e:
            raise MidiError(f"{spec}: {e}") from None

    @property
    def clients(self) -> int:
        """Clients connected to a ``tcp:`` output (0 for others)."""
        return len(self._clients)

    def _accept(self) -> None:
        assert self._server is not None
        while True:
            try:
                client, _ = self._server.accept()
            except (BlockingIOError, InterruptedError):
                return
            except OSError:
                return
            client.setblocking(False)
            client.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
            greeting = b"".join(bytes(m.bytes()) for m in self.greeting()) if self.greeting else b""
            if not greeting or self._write(client, greeting):
                self._clients.append(client)

    def _write(self, client: socket.socket, data: bytes) -> bool:
        try:
            if client.send(data) == len(data):
                return True
        except OSError:  # gone, or not reading (its buffer full): the others still get theirs
            pass
        with contextlib.suppress(OSError):
            client.close()
        return False

    def send(self, message: Any) -> None:
        if self._server is None:
            self._port.send(message)
            return
        self._accept()
        data = bytes(message.bytes())
        self._clients = [c for c in self._clients if self._write(c, data)]

    def close(self) -> None:
        if self._server is None:
            with contextlib.suppress(Exception):
                self._port.close()
            return
        for client in self._clients:
            with contextlib.suppress(OSError):
                client.close()
        self._clients = []
        self._server.close()
