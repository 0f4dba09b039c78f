"""MIDI ports by spec, for timecode and cues: what comes in is handed to a callback with its
arrival time (this machine's monotonic clock), what goes out is sent at once.

A spec is either a port's name as the MIDI system lists it (ALSA's sequencer through
python-rtmidi: ``penpuppet timecode ports`` lists them; ``virtual:NAME`` makes a port others
connect to), or ``tcp:HOST:PORT``: MIDI bytes over TCP (mido's socket ports), for hosts with no
MIDI system or to reach another machine. A ``tcp:`` output listens at HOST:PORT and sends to
every client that connects; a ``tcp:`` input connects to it (and again, if it goes away).
"""

from __future__ import annotations

import contextlib
import socket
import threading
import time
from collections.abc import Callable
from typing import Any

import mido
import mido.sockets

Received = Callable[[Any, float], None]  # a mido.Message and its arrival time
RETRY_S = 0.5  # between attempts to reach a tcp: output


class MidiError(ValueError):
    """A port that cannot be opened: the line says which and why."""


def _tcp(spec: str) -> tuple[str, int] | None:
    if not spec.startswith("tcp:"):
        return None
    host, _, port = spec[4:].rpartition(":")
    if not host or not port.isdigit() or not 0 < int(port) < 65536:
        raise MidiError(f"{spec}: expected tcp:HOST:PORT (a port from 1 to 65535)")
    return host, int(port)


def _no_midi(spec: str, e: Exception) -> MidiError:
    text = str(e)
    if "ALSA" in text or "sequencer" in text:
        return MidiError(
            f"{spec}: no MIDI system here (ALSA's sequencer, /dev/snd/seq, is missing: "
            "modprobe snd-seq, or use tcp:HOST:PORT)"
        )
    return MidiError(f"{spec}: {text}")


def port_names(spec: str = "MIDI") -> tuple[list[str], list[str]]:
    """The MIDI system's (inputs, outputs); MidiError (naming ``spec``) where there is none."""
    try:
        return list(mido.get_input_names()), list(mido.get_output_names())
    except Exception as e:  # rtmidi raises its own classes (SystemError among them)
        raise _no_midi(spec, e) from None


class Input:
    """An open input: ``callback(message, arrival)`` for each message, on the port's thread,
    until ``close``. ``problems`` says what went wrong on the way (one line each)."""

    def __init__(
        self, spec: str, callback: Received, say: Callable[[str], None] | None = None
    ) -> None:
        self.spec, self.callback = spec, callback
        self.say = say or (lambda line: None)
        self.received = 0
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
        name, virtual = (spec[8:], True) if spec.startswith("virtual:") else (spec, False)
        try:
            self._port = mido.open_input(name, virtual=virtual, callback=self._take)
        except OSError as e:  # an unknown name
            known = ", ".join(port_names(spec)[0]) or "none"
            raise MidiError(f"{spec}: no such MIDI input ({e}); inputs: {known}") from None
        except Exception as e:
            raise _no_midi(spec, e) from None

    def _take(self, message: Any) -> None:
        self.received += 1
        self.callback(message, time.monotonic())

    def _from_tcp(self, host: str, port: int) -> None:
        told = False
        while not self._closed.is_set():
            try:
                conn = mido.sockets.connect(host, port)
            except OSError as e:
                if not told:
                    self.say(f"{self.spec}: waiting for the sender ({e.strerror or e})")
                    told = True
                self._closed.wait(RETRY_S)
                continue
            told = False
            self._port = conn
            try:
                while not self._closed.is_set():
                    message = conn.receive(block=True)
                    if message is None:
                        break
                    self._take(message)
            except (OSError, EOFError, ValueError):
                pass  # the sender went away: connect again
            finally:
                with contextlib.suppress(Exception):
                    conn.close()
            if not self._closed.is_set():
                self.say(f"{self.spec}: the sender went away; waiting for it")
                told = True

    def close(self) -> None:
        self._closed.set()
        if self._port is not None:
            with contextlib.suppress(Exception):
                if isinstance(self._port, mido.sockets.SocketPort):
                    self._port._socket.shutdown(socket.SHUT_RDWR)  # wakes its receive
                self._port.close()
        if self._thread is not None:
            self._thread.join(timeout=2.0)


class Output:
    """An open output: ``send(message)``; a ``tcp:`` one also takes clients as they come."""

    def __init__(self, spec: str) -> None:
        self.spec = spec
        address = _tcp(spec)
        try:
            if address is not None:
                self._port: Any = mido.sockets.PortServer(*address, backlog=8)
            elif spec.startswith("virtual:"):
                self._port = mido.open_output(spec[8:], virtual=True)
            else:
                self._port = mido.open_output(spec)
        except OSError as e:
            if address is not None:
                raise MidiError(f"{spec}: cannot listen there ({e.strerror or e})") from None
            known = ", ".join(port_names(spec)[1]) or "none"
            raise MidiError(f"{spec}: no such MIDI output ({e}); outputs: {known}") from None
        except Exception as e:
            raise _no_midi(spec, e) from None

    @property
    def clients(self) -> int:
        """Clients connected to a ``tcp:`` output (0 for others)."""
        return len(getattr(self._port, "ports", []))

    def send(self, message: Any) -> None:
        server = self._port
        if not isinstance(server, mido.sockets.PortServer):
            self._port.send(message)
            return
        while (client := server.accept(block=False)) is not None:  # those who came meanwhile
            server.ports.append(client)
        for client in list(server.ports):
            try:
                client.send(message)
            except OSError:  # gone: the others still get theirs
                with contextlib.suppress(Exception):
                    client.close()
                server.ports.remove(client)

    def close(self) -> None:
        with contextlib.suppress(Exception):
            self._port.close()
