"""The firmware's Linux build under AddressSanitizer and UBSan, driven hard through its pty."""

from __future__ import annotations

import os
import random
import signal
import subprocess
import time
from pathlib import Path

from penpuppet.puppet.link import firmware
from penpuppet.puppet.link import protocol as p
from penpuppet.puppet.link.driver import LinkBus


def test_the_firmware_survives_garbage_and_traffic_under_sanitizers(tmp_path: Path) -> None:
    pulses = tmp_path / "pulses.jsonl"
    with firmware.running("asan", str(pulses), stderr=subprocess.PIPE) as (path, proc):
        bus = LinkBus(path)
        bus.open()
        bus.handshake()
        for ch in range(12):
            bus.command(p.config_channel(ch, ch + 2, 600, 2400, 0, 1500))
        rng = random.Random(7)
        raw = os.open(path, os.O_WRONLY | os.O_NOCTTY)
        try:
            for i in range(300):
                kind = i % 4
                if kind == 0:  # noise, sync bytes and false length fields included
                    os.write(raw, bytes(rng.getrandbits(8) for _ in range(rng.randint(1, 80))))
                elif kind == 1:  # a real frame cut short, or with one bit flipped
                    f = bytearray(p.frame(rng.randint(0, 15), p.set_targets([3000] * 12)))
                    if rng.random() < 0.5:
                        f = f[: rng.randint(1, len(f) - 1)]
                    else:
                        f[rng.randrange(len(f))] ^= 1 << rng.randrange(8)
                    os.write(raw, bytes(f))
                elif kind == 2:  # a well-formed frame with an out-of-range payload
                    os.write(raw, p.frame(rng.randint(0, 15), bytes([rng.getrandbits(8)] * 30)))
                else:
                    bus.targets([1200 + rng.randint(0, 3600) for _ in range(12)])
        finally:
            os.close(raw)
        time.sleep(0.1)
        bus.targets([3000] * 12)
        status = bus.command(p.status())  # still answering after all of it
        assert status.bad > 0 and status.good > 0
        bus.close()
        proc.send_signal(signal.SIGTERM)
        _, err = proc.communicate(timeout=10)
    assert proc.returncode == 0, err
    assert "runtime error" not in err and "Sanitizer" not in err, err
    widths = [float(r.split('"width_us": ')[1].rstrip("}\n")) for r in pulses.open()]
    assert widths and min(widths) >= 600 and max(widths) <= 2400
