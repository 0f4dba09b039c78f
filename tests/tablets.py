"""The real tablet data in ../shared/tablets/descriptors.md, read from there (never copied)."""

from __future__ import annotations

import re
from dataclasses import dataclass, field
from pathlib import Path

import pytest

SHARED = Path(__file__).resolve().parent.parent.parent / "shared" / "tablets" / "descriptors.md"


@dataclass
class Device:
    title: str
    vid: int
    pid: int
    descriptors: list[bytes]
    reports: list[tuple[bytes, str]] = field(default_factory=list)  # (report, decoded text)


def load() -> list[Device]:
    if not SHARED.exists():
        pytest.skip("../shared/tablets is not here")
    text = SHARED.read_text()
    devices = []
    for section in re.split(r"\n## ", text)[1:]:
        title = section.split("\n", 1)[0]
        ids = re.search(r"([0-9a-f]{4}):([0-9a-f]{4})", title)
        blocks = [
            bytes.fromhex(" ".join(b.split())) for b in re.findall(r"```\n(.*?)```", section, re.S)
        ]
        if not ids or not blocks:
            continue
        rows = re.findall(r"\| `([0-9a-f ]+)` \|(?: ([^|\n]*) \|)?", section)
        reports = [(bytes.fromhex(r), d.strip()) for r, d in rows]
        devices.append(Device(title, int(ids[1], 16), int(ids[2], 16), blocks, reports))
    return devices


def device(name: str) -> Device:
    for d in load():
        if d.title.lower().startswith(name.lower()) or name.lower() in d.title.lower():
            return d
    raise KeyError(name)


def expected(decoded: str) -> dict[str, int]:
    """What a table row's decoded column states, as raw values and switches."""
    want: dict[str, int] = {}
    for key, name in (
        ("x", "x"),
        ("y", "y"),
        ("p", "pressure"),
        ("tiltx", "tilt_x"),
        ("tilty", "tilt_y"),
    ):
        m = re.search(rf"\b{key}=(-?\d+)", decoded)
        if m:
            want[name] = int(m[1])
    m = re.search(r"tilt=\((-?\d+),(-?\d+)\)", decoded)
    if m:
        want["tilt_x"], want["tilt_y"] = int(m[1]), int(m[2])
    for key, name in (("R", "in_range"), ("T", "tip"), ("B", "barrel"), ("E", "eraser")):
        m = re.search(rf"\b{key}=([01])", decoded)
        if m:
            want[name] = int(m[1])
    if "Eraser bit=1" in decoded:
        want["eraser"] = 1
    if "btn1" in decoded:
        want["tip"] = 1
    if "btn2" in decoded:
        want["barrel"] = 1
    return want
