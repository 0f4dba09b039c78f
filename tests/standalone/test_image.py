"""The show image (firmware/SHOWIMAGE.md): the shared vectors, every rule refused with its
place named, any damage caught, and the bundled shows made into images that play within the
tolerance of their own pulses."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from conftest import ROOT
from penpuppet.puppet.files import puppet_for
from penpuppet.show.files import load_show
from penpuppet.standalone.build import build_image, channel_pulses
from penpuppet.standalone.image import (
    ChannelConfig,
    Cue,
    ImageError,
    Keys,
    ShowImage,
    decode,
    encode,
)

VECTORS = ROOT / "firmware" / "showimage-vectors.txt"
RULES = {  # a vector's rule=, and what the error says of it
    "magic": "not a show image",
    "version": "version",
    "length": "length",
    "crc": "CRC",
    "dt": "0 ticks after",
    "range": "outside",
    "duration": "keys end at tick",
    "flags": "flags",
    "trigger": "trigger pin",
}


def vectors() -> list[tuple[str, str, bytes, dict[str, str]]]:
    out = []
    for line in VECTORS.read_text().splitlines():
        if not line.strip() or line.startswith("#"):
            continue
        head, _, meaning = line.partition("|")
        name, kind, *hexes = head.split()
        fields = dict(w.split("=", 1) for w in meaning.split())
        out.append((name, kind, bytes.fromhex("".join(hexes)), fields))
    return out


@pytest.mark.parametrize(("name", "kind", "data", "fields"), vectors(), ids=lambda v: str(v)[:30])
def test_vector(name: str, kind: str, data: bytes, fields: dict[str, str]) -> None:
    if kind == "reject":
        with pytest.raises(ImageError, match=RULES[fields["rule"]]):
            decode(data)
        return
    image = decode(data)
    assert encode(image) == data  # the bytes are the one way to write it
    assert len(image.channels) == int(fields["channels"])
    assert image.duration == int(fields["duration"])
    cues = []
    for c in image.cues:
        text = f"{c.name}:{c.start}-{c.end}"
        flags = [f for f in ("loop", "power_up", "idle") if getattr(c, f)]
        if flags:
            text += ":" + "+".join(flags)
        if c.trigger:
            text += f":pin{c.trigger}"
        cues.append(text)
    assert ",".join(cues) == fields["cues"]
    for key, want in fields.items():
        if key.startswith("pulses@"):
            tick = int(key.split("@")[1])
            assert image.pulses(tick) == [int(v) for v in want.split(",")], key


def test_every_vector_rule_is_named() -> None:
    assert {f["rule"] for _, k, _, f in vectors() if k == "reject"} == set(RULES)


def test_any_damaged_byte_is_caught() -> None:
    data = next(d for n, _, d, _ in vectors() if n == "two_channels")
    for i in range(len(data)):
        for flip in (0x01, 0x80, 0xFF):
            bad = bytearray(data)
            bad[i] ^= flip
            with pytest.raises(ImageError):
                decode(bytes(bad))
    for cut in range(len(data)):
        with pytest.raises(ImageError):
            decode(data[:cut])


IMAGE = ShowImage(
    (ChannelConfig(0, 2, 500, 2500, 0, 1500), ChannelConfig(1, 3, 500, 2500, 0, 1500)),
    (Keys((0, 10), (3000, 3100)), Keys((0, 10), (3000, 3000))),
    (Cue("a", 0, 10),),
    10,
)


@pytest.mark.parametrize(
    ("change", "message"),
    [
        ({"duration": 0}, "keys .* apart|duration"),
        ({"cues": (Cue("a", 0, 10), Cue("a", 2, 5))}, "a second cue named"),
        ({"cues": (Cue("a", 5, 5),)}, "start below end"),
        ({"cues": (Cue("way-too-long", 0, 5),)}, "name"),
        ({"cues": (Cue("a", 0, 5, power_up=True), Cue("b", 5, 10, power_up=True))}, "power-up"),
        ({"cues": (Cue("a", 0, 5, trigger=3),)}, "trigger pin"),
        ({"cues": (Cue("a", 0, 5, trigger=7), Cue("b", 5, 10, trigger=7))}, "already starts"),
        ({"keys": (Keys((0, 10), (3000, 5001)), Keys((0, 10), (3000, 3000)))}, "outside"),
        ({"keys": (Keys((0, 300), (3000, 3000)), Keys((0, 10), (3000, 3000)))}, "1 to 255"),
    ],
)
def test_what_breaks_a_rule_is_not_written(change: dict, message: str) -> None:
    with pytest.raises(ImageError, match=message):
        encode(dataclasses.replace(IMAGE, **change))


def test_channel_rules() -> None:
    same_pin = (ChannelConfig(0, 2, 500, 2500, 0, 1500), ChannelConfig(1, 2, 500, 2500, 0, 1500))
    with pytest.raises(ImageError, match="pin 2"):
        encode(dataclasses.replace(IMAGE, channels=same_pin))
    falling = (ChannelConfig(1, 2, 500, 2500, 0, 1500), ChannelConfig(0, 3, 500, 2500, 0, 1500))
    with pytest.raises(ImageError, match="rising"):
        encode(dataclasses.replace(IMAGE, channels=falling))
    narrow = (ChannelConfig(0, 2, 50, 2500, 0, 1500), ChannelConfig(1, 3, 500, 2500, 0, 1500))
    with pytest.raises(ImageError, match="at least 100"):
        encode(dataclasses.replace(IMAGE, channels=narrow))


@st.composite
def images(draw: st.DrawFn) -> ShowImage:
    n = draw(st.integers(1, 12))
    duration = draw(st.integers(1, 2000))
    channels, keys = [], []
    for ch in range(n):
        lo = draw(st.integers(100, 2900))
        hi = draw(st.integers(lo + 1, 3000))
        channels.append(ChannelConfig(ch, ch + 2, lo, hi, draw(st.integers(0, 65535)), lo))
        ticks = [0]
        while ticks[-1] < duration:
            ticks.append(min(duration, ticks[-1] + draw(st.integers(1, 255))))
        values = [draw(st.integers(2 * lo, 2 * hi)) for _ in ticks]
        keys.append(Keys(tuple(ticks), tuple(values)))
    cue = Cue("c", 0, duration, loop=draw(st.booleans()), trigger=draw(st.sampled_from([0, 19])))
    return ShowImage(tuple(channels), tuple(keys), (cue,), duration)


@given(images())
def test_what_is_written_reads_back_and_plays_its_keys(image: ShowImage) -> None:
    assert decode(encode(image)) == image
    for i, k in enumerate(image.keys):
        assert [image.pulse(i, t) for t in k.ticks] == list(k.values)
        mid = [image.pulse(i, t) for t in range(k.ticks[0], k.ticks[-1] + 1)]
        assert min(mid) >= min(k.values) and max(mid) <= max(k.values)


@pytest.mark.parametrize("name", ["walk", "long-jump", "shadow-play"])
def test_a_bundled_show_plays_within_its_tolerance(name: str) -> None:
    show = load_show(name)
    puppet = puppet_for(show.rig, "link", show.puppet)
    report = build_image(show, puppet, 0.5)
    image = decode(report.data)
    assert image == report.image
    us = channel_pulses(show, puppet)
    for n, c in enumerate(sorted(puppet.channels, key=lambda c: c.address)):
        k = list(puppet.channels).index(c)
        played = np.array([image.pulse(n, t) for t in range(image.duration + 1)]) / 2.0
        error_deg = np.max(np.abs(played - us[:, k])) / abs(c.units_per_drive)
        assert error_deg <= 0.5 + 1e-9, (c.drive, error_deg)
        assert report.channels[n].error_drive == pytest.approx(error_deg)
    assert len(report.data) < 0.4 * 2 * us.size  # well below a u16 a tick a channel


def test_a_puppet_beyond_the_firmwares_channels_is_refused() -> None:
    show = load_show("trot")
    with pytest.raises(ImageError, match="channels 0 to 11"):
        build_image(show, puppet_for(show.rig, "link", show.puppet))


# -- the C reader held to this one -----------------------------------------------------------

C_READER = ROOT / "firmware" / "build" / "image_status"


def c_status_for(error: ImageError) -> set[int]:
    """The C player's statuses (show.h) that name the rule a Python error names."""
    text = str(error)
    if text.startswith("byte 0: not a show image"):
        return {2}
    if text.startswith("byte 4: version"):
        return {3}
    if ": CRC 0x" in text:
        return {5}
    if text.startswith(("channel entry",)):
        return {6, 7}  # an entry's own stream is checked with it
    if text.startswith("channel ") or "after the streams" in text:
        return {7}
    if text.startswith("cue entry"):
        return {8}
    return {4}  # the header: its size, counts, tick, length, duration, tables


def c_reader(data: bytes, ticks: list[int]) -> tuple[int, dict[int, list[int]]]:
    import subprocess

    out = subprocess.run(
        [str(C_READER), *map(str, ticks)], input=data, capture_output=True, check=True
    ).stdout.decode()
    lines = out.splitlines()
    status = int(lines[0].split()[1])
    pulses = {int(w[1]): [int(x) for x in w[2:]] for w in (x.split() for x in lines[1:])}
    return status, pulses


@pytest.fixture(scope="module")
def built_c_reader() -> None:
    import subprocess

    subprocess.run(
        ["make", "-s", "-C", str(ROOT / "firmware"), "test"], check=True, capture_output=True
    )


@settings(max_examples=150, deadline=None)
@given(images(), st.lists(st.tuples(st.integers(0, 4000), st.integers(0, 255)), max_size=4))
def test_the_c_reader_agrees_on_any_bytes(built_c_reader, image: ShowImage, damage) -> None:
    """Good images and damaged ones (any bytes changed, the CRC made right again or not): the
    C player accepts exactly what this reader accepts, and plays the same pulses."""
    from penpuppet.puppet.link.protocol import crc16

    data = bytearray(encode(image))
    for at, value in damage:
        data[at % len(data)] = value
    if damage and damage[0][1] % 2:  # half the time the CRC is right: the rules must catch it
        crc = crc16(bytes(data[:-2]))
        data[-2:] = bytes([crc >> 8, crc & 0xFF])
    try:
        ours = decode(bytes(data))
    except ImageError as e:
        status, _ = c_reader(bytes(data), [])
        assert status in c_status_for(e), (str(e), status)
        return
    ticks = sorted({0, ours.duration, ours.duration // 2, ours.duration // 3})
    status, pulses = c_reader(bytes(data), ticks)
    assert status == 0
    for t in ticks:
        assert pulses[t] == ours.pulses(t), t
