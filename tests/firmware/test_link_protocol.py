"""The link protocol: the shared vectors through Python and C, and the two parsers agreeing on
any byte stream."""

from __future__ import annotations

import struct
import subprocess

import pytest
from hypothesis import given
from hypothesis import strategies as st

from conftest import ROOT
from penpuppet.puppet.link import protocol as p

FIRMWARE = ROOT / "firmware"


def vectors() -> list[tuple[str, str, bytes, dict[str, str]]]:
    out = []
    for line in (FIRMWARE / "vectors.txt").read_text().splitlines():
        if not line.strip() or line.startswith("#"):
            continue
        head, _, meaning = line.partition("|")
        name, kind, *hexes = head.split()
        fields = dict(item.split("=", 1) for item in meaning.split())
        out.append((name, kind, bytes.fromhex("".join(hexes)), fields))
    return out


def num(text: str) -> int:
    return int(text, 0)


BUILDERS = {
    1: lambda f: p.identify(),
    2: lambda f: p.config_channel(
        num(f["ch"]), num(f["pin"]), num(f["min"]), num(f["max"]), num(f["speed"]), num(f["rest"])
    ),
    3: lambda f: p.set_targets([int(v) for v in f["targets"].split(",")]),
    4: lambda f: p.hold(),
    5: lambda f: p.relax(),
    6: lambda f: p.status(),
    7: lambda f: p.failsafe(
        num(f["timeout"]), {0: "hold", 1: "rest", 2: "relax"}[num(f["action"])]
    ),
    8: lambda f: p.image_write(num(f["offset"]), bytes.fromhex(f["data"])),
    9: lambda f: p.image_commit(num(f["length"])),
    10: lambda f: p.image_clear(),
}


def test_the_vectors_through_the_python_codec() -> None:
    seen = set()
    for name, kind, data, f in vectors():
        seen.add(kind)
        if kind == "crc":
            assert p.crc16(data) == num(f["crc"]), name
        elif kind == "h2m":
            assert p.frame(num(f["seq"]), BUILDERS[num(f["cmd"])](f)) == data, name
        elif kind == "m2h":
            (fr,) = list(p.Parser().feed(data))
            reply = p.parse_reply(fr.payload)
            assert fr.seq == num(f["seq"]), name
            if isinstance(reply, p.Identity):
                assert (reply.protocol, reply.channels, reply.build_id) == (1, 12, 0x12345678)
            elif isinstance(reply, p.StatusReport):
                assert (reply.good, reply.bad, reply.uptime_ms, reply.flags) == (1234, 5, 987654, 3)
                assert reply.replies_dropped == num(f["dropped"]), name
            elif isinstance(reply, tuple):
                assert reply == ("error", num(f["code"]))
            else:
                assert reply is True
        elif kind == "exchange":  # good frames in; replies the host's codec reads
            frames = list(p.Parser().feed(data))
            assert frames and b"".join(p.frame(x.seq, x.payload) for x in frames) == data, name
            want = b"" if f["replies"] == "none" else bytes.fromhex(f["replies"])
            replies = list(p.Parser().feed(want))
            assert b"".join(p.frame(x.seq, x.payload) for x in replies) == want, name
            for r in replies:
                assert r.seq in {x.seq for x in frames}, name
                p.parse_reply(r.payload)  # every reply readable
        else:
            parser = p.Parser()
            assert len(list(parser.feed(data))) == num(f["frames"]), name
            if "resyncs" in f:
                assert parser.resyncs == num(f["resyncs"]), name
    assert seen == {"crc", "h2m", "m2h", "reject", "stream", "exchange"}


def exchange_vectors() -> list[tuple[str, bytes, bytes, str]]:
    """(name, host bytes, the firmware's exact replies, setup) of every exchange vector."""
    return [
        (
            name,
            data,
            b"" if f["replies"] == "none" else bytes.fromhex(f["replies"]),
            f["setup"],
        )
        for name, kind, data, f in vectors()
        if kind == "exchange"
    ]


def test_every_argument_rule_has_a_vector_the_host_codec_reads() -> None:
    names = {name for name, *_ in exchange_vectors()}
    for rule in (
        "hold_extra_byte",
        "relax_extra_byte",
        "identify_extra_byte",
        "status_extra_byte",
        "targets_no_count",
        "targets_count_0",
        "targets_count_too_big",
        "config_pin_0",
        "config_pin_1",
        "config_pin_14",
        "config_shared_pin",
    ):
        assert rule in names
    for name, _, replies, _ in exchange_vectors():
        for r in p.Parser().feed(replies):
            answer = p.parse_reply(r.payload)
            if name.startswith(("config_pin", "config_shared", "config_channel_12")):
                assert answer == ("error", 3), name
            elif "extra" in name or name.startswith(("targets_", "failsafe_")):
                assert answer == ("error", 2), name


def test_a_status_report_without_the_dropped_count_still_reads() -> None:
    old = struct.pack("<BIIIHHIB", p.STATUS_REPORT, 1, 2, 3, 4, 5, 6, 1)
    assert p.parse_reply(old) == p.StatusReport(1, 2, 3, 4, 5, 6, 1, 0)
    new = old + struct.pack("<H", 7) + b"\x00\x00"  # and fields appended later are skipped
    assert p.parse_reply(new).replies_dropped == 7


def test_the_firmware_core_passes_its_c_tests_on_the_same_vectors() -> None:
    result = subprocess.run(
        ["make", "-s", "-C", str(FIRMWARE), "test"], capture_output=True, text=True, check=False
    )
    assert result.returncode == 0, result.stdout + result.stderr
    assert result.stdout.strip().endswith("0 failed")


def c_parse(data: bytes) -> tuple[list[tuple[int, bytes]], tuple[int, int, int]]:
    out = (
        subprocess.run(
            [str(FIRMWARE / "build" / "parse_stream")], input=data, capture_output=True, check=True
        )
        .stdout.decode()
        .splitlines()
    )
    frames = []
    for line in out[:-1]:
        seq, _, payload = line.partition(" ")
        frames.append((int(seq), bytes.fromhex(payload)))
    good, bad, resyncs = (int(v) for v in out[-1].split())
    return frames, (good, bad, resyncs)


def corrupted(seq: int, payload: bytes, at: int) -> bytes:
    """A frame with one bit flipped somewhere in it."""
    f = bytearray(p.frame(seq, payload))
    f[at % len(f)] ^= 1 << (at % 8)
    return bytes(f)


pieces = st.one_of(
    st.builds(p.frame, st.integers(0, 15), st.binary(max_size=20)),
    st.builds(corrupted, st.integers(0, 15), st.binary(max_size=20), st.integers(0, 200)),
    st.binary(max_size=12),
    st.just(b"\x7e"),
)


@given(st.lists(pieces, max_size=12))
def test_c_and_python_parsers_agree_on_any_stream(parts: list[bytes]) -> None:
    if not (FIRMWARE / "build" / "parse_stream").exists():
        subprocess.run(["make", "-s", "-C", str(FIRMWARE), "build/parse_stream"], check=True)
    data = b"".join(parts)
    parser = p.Parser()
    py_frames = [(f.seq, f.payload) for f in parser.feed(data)]
    c_frames, counts = c_parse(data)
    assert c_frames == py_frames
    assert counts == (parser.good, parser.bad, parser.resyncs)


@given(
    st.lists(
        st.builds(lambda s, pl: p.frame(s, pl), st.integers(0, 15), st.binary(max_size=30)),
        min_size=1,
        max_size=6,
    ),
    st.binary(max_size=16),
)
def test_a_good_frame_after_any_garbage_and_a_sync_is_found(frames, garbage) -> None:
    # a stray byte that reads as a length holds the next frames back until that many bytes
    # have come: the idle syncs a host sends before a resend (PROTOCOL.md) bring them out
    stream = garbage + b"\x7e" + b"".join(frames) + b"\x7e" * p.MAX_LEN
    found = list(p.Parser().feed(stream))
    assert [f.payload for f in found[-len(frames) :]] == [
        p.Parser().feed(f).__next__().payload for f in frames
    ]


def test_reply_parsing_refuses_what_it_cannot_read() -> None:
    with pytest.raises(ValueError, match="argument bytes"):
        p.parse_reply(bytes([p.IDENTITY, 1, 2]))
    with pytest.raises(ValueError, match="unknown reply"):
        p.parse_reply(b"\x42")
    with pytest.raises(ValueError, match="at most 28 targets"):
        p.set_targets([3000] * 29)
    assert struct.calcsize("<BIIIHHIB") == 22


@given(st.binary(max_size=80))
def test_the_table_crc_is_avr_libcs_update_byte_by_byte(data: bytes) -> None:
    crc = 0xFFFF
    for byte in data:  # _crc_ccitt_update, as avr-libc's documentation writes it
        byte ^= crc & 0xFF
        byte = (byte ^ (byte << 4)) & 0xFF
        crc = (((byte << 8) | (crc >> 8)) ^ (byte >> 4) ^ (byte << 3)) & 0xFFFF
    assert p.crc16(data) == crc
