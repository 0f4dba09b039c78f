"""MIDI timecode chased in real time: a sender's thread puts each quarter frame on a port's
queue at its due time (as a MIDI port's callback would), the chase takes them as they come, and
the show time it gives is compared with the sender's at each output frame (50 Hz). The chase
joins a sender already running, three quarter frames into a position (13 to wait for a lock)."""

from __future__ import annotations

import queue
import threading
import time

import mido

from penpuppet.bench.timing import Figures
from penpuppet.control.mtc import Chase, Sender

RATE_BITS = 1  # 25 fps


def bench_timecode(quick: bool = False) -> Figures:
    seconds = 2.0 if quick else 10.0
    port: queue.Queue[tuple[float, mido.Message] | None] = queue.Queue()
    sender = Sender(RATE_BITS, start=3600.0)
    t0 = time.monotonic() + 0.05

    def send() -> None:
        for due, data in [*sender.messages(0.0), *sender.messages(seconds)]:
            delay = t0 + due - time.monotonic()
            if delay > 0:
                time.sleep(delay)
            port.put((time.monotonic(), mido.Message.from_bytes([0xF1, data])))
        port.put(None)

    chase = Chase(start=3600.0)
    thread = threading.Thread(target=send, name="mtc-sender", daemon=True)
    thread.start()
    drift: list[float] = []
    next_frame = time.monotonic()
    joined = 3
    while True:
        try:
            item = port.get(timeout=max(0.0, next_frame - time.monotonic()))
        except queue.Empty:  # an output frame is due: how far is the chase from the sender?
            now = time.monotonic()
            shown = chase.time(now)
            if chase.state == "locked" and shown is not None:
                drift.append(abs(shown - (now - t0)))
            next_frame += 0.02
            continue
        if item is None:
            break
        if joined:  # sent before the chase listened
            joined -= 1
            continue
        chase.feed(item[1], item[0])
    thread.join()
    lock = (
        None
        if chase.locked_at is None or chase.first_at is None
        else round((chase.locked_at - chase.first_at) * 1000.0, 1)
    )
    return {
        "mtc_lock_ms": lock,
        "chase_drift_ms": round(max(drift) * 1000.0, 2) if drift else None,
    }
