"""A show image uploaded into the firmware's EEPROM over the link (PROTOCOL.md, IMAGE_WRITE,
IMAGE_COMMIT, IMAGE_CLEAR): it plays at once, is kept across a reset (the chip's EEPROM kept in
a file from run to run), a damaged one is refused with the rule it breaks, and --clear erases
it; on the native build and on the simulated chip."""

from __future__ import annotations

import json
import time
from contextlib import AbstractContextManager
from pathlib import Path

import pytest

from conftest import run_cli, sim_link
from penpuppet.puppet.errors import OutputError
from penpuppet.puppet.link.driver import LinkBus


def firmware_with(eeprom: Path, pulses: Path, engine: str) -> AbstractContextManager[str]:
    """``sim link`` keeping its EEPROM in ``eeprom``, from run to run."""
    return sim_link(pulses, engine, "--eeprom", str(eeprom))


def pulses_after(pulses: Path, t_us: float, timeout: float = 60) -> list[dict]:
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        lines = pulses.read_text().split("\n")[:-1] if pulses.exists() else []
        got = [json.loads(x) for x in lines if x.strip()]
        if got and got[-1]["t_us"] >= t_us:
            return got
        time.sleep(0.05)
    raise AssertionError("the firmware's clock did not get there")


@pytest.mark.parametrize("engine", ["native", "simavr"])
def test_an_uploaded_image_plays_and_is_kept_across_a_reset(tmp_path: Path, engine: str) -> None:
    eeprom = tmp_path / "eeprom.bin"
    with firmware_with(eeprom, tmp_path / "a.jsonl", engine) as path:
        up = run_cli("upload", "walk", "--output", f"link:{path}", "--tolerance", "3", "--loop")
        assert up.returncode == 0, up.stderr
        assert "the firmware has an image that plays, cue 0" in up.stdout, up.stdout
    assert eeprom.stat().st_size == 1024
    pulses = tmp_path / "b.jsonl"
    with firmware_with(eeprom, pulses, engine) as path:  # a reset: a new run, the same EEPROM
        got = pulses_after(pulses, 2_000_000)
        bus = LinkBus(path)
        bus.open()
        bus.handshake()
        status = bus.status()
        bus.close()
    assert status.show == 0 and status.cue == 0 and status.show_flags & 1
    assert {r["channel"] for r in got} == set(range(12))  # playing, with no host
    widths = {r["width_us"] for r in got if r["channel"] == 4}
    assert len(widths) > 20  # the hand moves
    with firmware_with(eeprom, tmp_path / "c.jsonl", engine) as path:
        cleared = run_cli("upload", "--clear", "--output", f"link:{path}")
        assert cleared.returncode == 0, cleared.stderr
        assert "no image" in cleared.stdout
    with firmware_with(eeprom, tmp_path / "d.jsonl", engine) as path:
        bus = LinkBus(path)
        bus.open()
        bus.handshake()
        assert bus.status().show == 1  # erased: no image, nothing plays
        bus.close()


def test_a_damaged_upload_is_refused_with_its_rule(tmp_path: Path) -> None:
    image = tmp_path / "walk.ppsi"
    assert run_cli("image", "walk", "-o", str(image), "--tolerance", "3").returncode == 0
    data = bytearray(image.read_bytes())
    data[40] ^= 0x10
    with firmware_with(tmp_path / "ee.bin", tmp_path / "p.jsonl", "native") as path:
        bus = LinkBus(path)
        bus.open()
        bus.handshake()
        with pytest.raises(OutputError, match="refused the image: an image whose CRC"):
            bus.upload_image(bytes(data))
        status = bus.status()
        bus.close()
    assert status.show == 5 and status.cue == 255


def test_what_does_not_fit_the_eeprom_is_refused_before_the_port(tmp_path: Path) -> None:
    got = run_cli("upload", "slither", "--output", "link:/dev/nonexistent")
    assert got.returncode == 1 and "channels 0 to 11" in got.stderr
    got = run_cli("upload", "long-jump", "--output", "link:/dev/nonexistent", "--tolerance", "0.1")
    assert got.returncode == 1 and "the EEPROM holds 1024" in got.stderr, got.stderr
    assert "Traceback" not in got.stderr
    got = run_cli("upload", "--output", "link:/dev/nonexistent")
    assert got.returncode == 1 and "or --clear" in got.stderr


def test_an_upload_cut_short_leaves_no_image_at_boot(tmp_path: Path) -> None:
    """The magic goes last: a host killed mid-upload leaves an EEPROM with no image."""
    from penpuppet.puppet.link import protocol as p

    image = tmp_path / "walk.ppsi"
    assert run_cli("image", "walk", "-o", str(image), "--tolerance", "3").returncode == 0
    data = image.read_bytes()
    eeprom = tmp_path / "ee.bin"
    with firmware_with(eeprom, tmp_path / "a.jsonl", "native") as path:
        up = run_cli("upload", str(image), "--output", f"link:{path}")
        assert up.returncode == 0, up.stderr
        bus = LinkBus(path)
        bus.open()
        bus.handshake()
        sent: list[bytes] = []
        real = bus.command

        def cut(payload: bytes):  # the host dies before its last two writes
            sent.append(payload)
            if payload[0] == p.IMAGE_WRITE and len(sent) >= 8:
                raise KeyboardInterrupt
            return real(payload)

        bus.command = cut  # type: ignore[method-assign]
        with pytest.raises(KeyboardInterrupt):
            bus.upload_image(data)
        bus.close()
    with firmware_with(eeprom, tmp_path / "b.jsonl", "native") as path:
        bus = LinkBus(path)
        bus.open()
        bus.handshake()
        assert bus.status().show == 1  # no image: not a half-written one
        bus.close()
    assert eeprom.read_bytes()[:4] == b"\xff" * 4
