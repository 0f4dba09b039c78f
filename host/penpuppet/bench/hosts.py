"""Hosts on one timecode (issue 18's scale-out): ``penpuppet timecode send`` over ``tcp:`` and
two ``penpuppet serve`` processes chasing it, each on its own OSC port, as two props' Raspberry
Pis would. Once both are locked one cue goes to both, back to back from one sender, and each
host's status says where in show time the cue started (its clock less the cue's own time): the
hosts are aligned when those starts agree. Between two of the first host's status replies the
second's clock is read, so the chased clocks can be compared at one moment too (bracketed: no
wall-clock timing enters either figure).

``hosts_aligned_ms``: the largest difference between the hosts' starts of the cue (target at
most one output frame, 20 ms at serve's 50 Hz).
"""

from __future__ import annotations

import contextlib
import json
import os
import re
import signal
import socket
import subprocess
import sys
import tempfile
import time
from dataclasses import dataclass
from typing import Any

from penpuppet.bench.timing import Figures

SHOW = "shadow-play"
CUE = "bow"  # a queue cue: it plays from its start at once when only the idle cue plays
OFFSET = "01:00:00:00"
FRAME_S = 1 / 50  # serve's output period
WAIT_S = 30.0  # the longest wait for a process to say or do what is asked (a bound, not a target)


@dataclass(frozen=True)
class Alignment:
    starts: list[float]  # each host's start of the cue, in show time
    bracket: tuple[float, float, float]  # clocks: the first host, the second, the first again
    states: list[str]  # each host's timecode state when asked


class Host:
    """One ``serve`` process and an OSC client that asks it."""

    def __init__(self, spec: str, index: int) -> None:
        from pythonosc.udp_client import SimpleUDPClient  # the control extra

        fd, self.log = tempfile.mkstemp(prefix=f"penpuppet-host{index}-", suffix=".log")
        command = [sys.executable, "-m", "penpuppet", "serve", SHOW, "--osc", "0"]
        command += ["--chase", spec, "--offset", OFFSET, "--seconds", str(2 * WAIT_S)]
        self.proc = subprocess.Popen(command, stdout=subprocess.DEVNULL, stderr=fd)
        os.close(fd)
        port = self._osc_port()
        self.client = SimpleUDPClient("127.0.0.1", port)

    def _osc_port(self) -> int:
        deadline = time.monotonic() + WAIT_S
        while time.monotonic() < deadline:
            with open(self.log, encoding="utf-8", errors="replace") as f:
                found = re.search(r"OSC on 127\.0\.0\.1:(\d+)", f.read())
            if found:
                return int(found.group(1))
            if self.proc.poll() is not None:
                break
            time.sleep(0.05)
        raise RuntimeError(f"serve did not say its OSC port: {self.said()}")

    def said(self) -> str:
        with open(self.log, encoding="utf-8", errors="replace") as f:
            return f.read()[-2000:]

    def send(self, address: str, *args: Any) -> None:
        self.client.send_message(address, list(args))

    def status(self) -> dict[str, Any]:
        self.send("/penpuppet/status")
        for _ in range(5):
            for m in self.client.get_messages(2.0):
                if m.address == "/reply/penpuppet/status":
                    return dict(json.loads(m.params[0])["data"])
        raise RuntimeError(f"serve did not reply to /penpuppet/status: {self.said()}")

    def close(self) -> None:
        if self.proc.poll() is None:
            self.proc.send_signal(signal.SIGTERM)
        try:
            self.proc.wait(timeout=WAIT_S)
        except subprocess.TimeoutExpired:
            self.proc.kill()
            self.proc.wait()
        with contextlib.suppress(OSError):
            self.client._sock.close()
        with contextlib.suppress(OSError):
            os.unlink(self.log)


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def _listening(port: int) -> bool:
    try:
        socket.create_connection(("127.0.0.1", port), timeout=0.5).close()
    except OSError:
        return False
    return True


def align_hosts(hosts: int = 2) -> Alignment:
    """Run the sender and ``hosts`` serve processes, one cue to all, and read where it started."""
    port = _free_port()
    spec = f"tcp:127.0.0.1:{port}"
    send = [sys.executable, "-m", "penpuppet", "timecode", "send", spec, "--offset", OFFSET]
    sender = subprocess.Popen(
        [*send, "--for", str(3 * WAIT_S)], stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL
    )
    served: list[Host] = []
    try:
        deadline = time.monotonic() + WAIT_S
        while not _listening(port):
            if time.monotonic() > deadline or sender.poll() is not None:
                raise RuntimeError(f"timecode send did not listen on {spec}")
            time.sleep(0.05)
        served = [Host(spec, i) for i in range(hosts)]
        deadline = time.monotonic() + WAIT_S
        while not all(h.status().get("timecode", {}).get("state") == "locked" for h in served):
            if time.monotonic() > deadline:
                raise RuntimeError(f"the hosts did not lock: {served[-1].said()}")
            time.sleep(0.1)
        for h in served:  # one cue, to each host, back to back
            h.send("/penpuppet/go", CUE)
        replies = [served[0].status(), *(h.status() for h in served[1:]), served[0].status()]
        for r in replies:
            if r.get("cue") != CUE:
                raise RuntimeError(f"a host is not playing {CUE}: {r}")
        starts = [r["clock"] - r["cue_time"] for r in replies[:-1]]
        bracket = (replies[0]["clock"], replies[1]["clock"], replies[-1]["clock"])
        return Alignment(starts, bracket, [r["timecode"]["state"] for r in replies[:-1]])
    finally:
        for h in served:
            h.close()
        sender.terminate()
        sender.wait(timeout=WAIT_S)


def bench_hosts(quick: bool = False) -> Figures:
    a = align_hosts()
    spread = max(a.starts) - min(a.starts)
    return {"hosts_aligned_ms": round(spread * 1000.0, 2)}
