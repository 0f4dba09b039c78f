"""``penpuppet image``: a show made into an image file (written whole or not at all), an image
file checked and described, bad input said in one line with a non-zero exit."""

from __future__ import annotations

from pathlib import Path

from conftest import run_cli
from penpuppet.standalone.image import decode


def test_a_show_becomes_an_image_that_reads_back(tmp_path: Path) -> None:
    out = tmp_path / "walk.ppsi"
    made = run_cli("image", "walk", "-o", str(out), "--loop", "--tolerance", "1")
    assert made.returncode == 0, made.stderr
    image = decode(out.read_bytes())
    assert len(image.channels) == 12 and image.cues[0].loop and image.cues[0].power_up
    lines = made.stdout.splitlines()
    assert lines[0].startswith(f"{out.stat().st_size} bytes for 4.00 s")
    errors = [float(line.split("(")[1].split()[0]) for line in lines[1:13]]
    assert max(errors) <= 1.0 and max(errors) > 0.5  # a looser tolerance is used, not passed
    said = run_cli("image", str(out))
    assert said.returncode == 0, said.stderr
    assert "12 channels, 4.00 s, 1 cue" in said.stdout and "(loop, power-up)" in said.stdout


def test_without_o_nothing_is_written(tmp_path: Path) -> None:
    shown = run_cli("image", "shadow-play", cwd=str(tmp_path))
    assert shown.returncode == 0, shown.stderr
    assert "11 channels" in shown.stdout and list(tmp_path.iterdir()) == []


def test_bad_input_is_one_line_and_nothing_is_left(tmp_path: Path) -> None:
    image = tmp_path / "walk.ppsi"
    assert run_cli("image", "walk", "-o", str(image)).returncode == 0
    data = bytearray(image.read_bytes())
    data[20] ^= 0x40
    broken = tmp_path / "broken.ppsi"
    broken.write_bytes(bytes(data))
    cases = [
        (("image", str(broken)), f"broken.ppsi: byte {len(data) - 2}: CRC"),
        (("image", "trot"), "channels 0 to 11"),
        (("image", "nosuch"), "no bundled show"),
        (("image", "walk", "-o", str(tmp_path / "no" / "x.ppsi")), "does not exist"),
        (("image", str(image), "-o", str(tmp_path / "y.ppsi")), "an image already"),
    ]
    for argv, message in cases:
        got = run_cli(*argv)
        assert got.returncode == 1, (argv, got.stderr)
        assert message in got.stderr and "Traceback" not in got.stderr, got.stderr
        assert len(got.stderr.strip().splitlines()) == 1, got.stderr
    bad = run_cli("image", "walk", "--tolerance", "0")
    assert bad.returncode == 2 and "positive" in bad.stderr
    assert sorted(p.name for p in tmp_path.iterdir()) == ["broken.ppsi", "walk.ppsi"]


def test_a_ppsi_file_is_read_as_an_image_whatever_it_holds(tmp_path: Path) -> None:
    bad = tmp_path / "bad.ppsi"
    bad.write_bytes(b"PPSJ" + bytes(20))
    got = run_cli("image", str(bad))
    assert got.returncode == 1 and "not a show image" in got.stderr, got.stderr
    image = tmp_path / "walk.ppsi"
    assert run_cli("image", "walk", "-o", str(image)).returncode == 0
    said = run_cli("image", str(image))
    assert "12 channels, 4.00 s, 1 cue" in said.stdout
    refused = run_cli("upload", str(image), "--loop", "--output", "link:/dev/nonexistent")
    assert refused.returncode == 1 and "is a show image already: --loop makes" in refused.stderr
