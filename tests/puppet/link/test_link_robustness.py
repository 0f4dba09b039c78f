"""The link through noise, against the firmware's own controller (firmware/test/apply_stream.c):
no corrupt target is ever applied, and the link resynchronises right after the noise. Plus the
libFuzzer target (clang, AddressSanitizer, UBSan), run briefly from the committed corpus."""

from __future__ import annotations

import shutil
import subprocess

import pytest
from hypothesis import given
from hypothesis import strategies as st

from conftest import ROOT
from penpuppet.puppet.link import protocol as p

FIRMWARE = ROOT / "firmware"
LOW, HIGH = 1000, 5000  # the tool's channels run 500..2500 us: targets clamp to these half-us


def apply_stream(data: bytes) -> tuple[list[tuple[int, ...]], str]:
    tool = FIRMWARE / "build" / "apply_stream"
    if not tool.exists():
        subprocess.run(["make", "-s", "-C", str(FIRMWARE), "build/apply_stream"], check=True)
    out = subprocess.run([str(tool)], input=data, capture_output=True, check=True)
    lines = out.stdout.decode().splitlines()
    return [tuple(int(v) for v in line.split()) for line in lines[:-1]], lines[-1]


targets = st.lists(st.integers(0, 6000), min_size=12, max_size=12)


def clamped(t: list[int]) -> tuple[int, ...]:
    return tuple(min(max(v, LOW), HIGH) for v in t)


@given(
    st.lists(st.tuples(targets, st.lists(st.integers(0, 1000), max_size=3)), min_size=1, max_size=8)
)
def test_bit_flips_never_apply_a_target_the_host_did_not_send(frames) -> None:
    stream = b""
    sent, clean_after_clean = set(), []
    previous_clean = True
    for t, flips in frames:
        f = bytearray(p.frame(0, p.set_targets(t)))
        for bit in {b % (8 * len(f)) for b in flips}:
            f[bit // 8] ^= 1 << (bit % 8)
        stream += bytes(f)
        sent.add(clamped(t))
        if not flips and previous_clean:
            clean_after_clean.append(clamped(t))
        previous_clean = not flips
    applied, _ = apply_stream(stream + b"\x7e" * p.MAX_LEN)
    assert set(applied) <= sent  # nothing else, ever
    for want in clean_after_clean:  # and a clean frame after a clean one always arrives
        assert want in applied


@given(
    st.lists(targets, min_size=3, max_size=6),
    st.sampled_from(["drop", "duplicate", "garbage", "cut"]),
    st.integers(0, 10_000),
    st.binary(min_size=1, max_size=40),
)
def test_after_dropped_doubled_or_garbage_bytes_the_link_resynchronises(frames, noise, at, junk):
    noisy = p.frame(0, p.set_targets([3000] * 12))
    i = at % len(noisy)
    if noise == "drop":
        noisy = noisy[:i] + noisy[i + 1 :]
    elif noise == "duplicate":
        noisy = noisy[:i] + noisy[i : i + 1] + noisy[i:]
    elif noise == "garbage":
        noisy = noisy[:i] + junk + noisy[i:]
    else:  # the link cut mid-frame
        noisy = noisy[:i]
    clean = [p.frame(0, p.set_targets(t)) for t in frames]
    applied, _ = apply_stream(noisy + b"".join(clean) + b"\x7e" * p.MAX_LEN)
    # within one frame: every clean frame from the second after the noise on is applied
    for t in frames[1:]:
        assert clamped(t) in applied


def test_the_fuzz_target_finds_nothing_in_a_short_run() -> None:
    if shutil.which("clang") is None:
        pytest.fail("clang is missing: ./dev setup installs it (Debian package clang)")
    result = subprocess.run(
        ["make", "-s", "-C", str(FIRMWARE), "fuzz", "FUZZ_SECONDS=8"],
        capture_output=True,
        text=True,
        check=False,
    )
    assert result.returncode == 0, result.stdout[-3000:] + result.stderr[-3000:]
    assert "Done" in result.stderr and "ERROR" not in result.stderr
