"""The live pose's C arithmetic (``perform/compose.c``) against the numpy it was first written in
(transcribed here as the reference): linear-xy lookups and whole compositions of layers agree
bit for bit, whatever the keys, the pen point (off the panel, on a key, NaN), the masks, modes,
weights, mutes and solos."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from penpuppet.perform import _compose
from penpuppet.perform.keys import KeySet, LinearXY, compile_key_set
from penpuppet.perform.layers import Composer, Layer, LiveInput, channels
from penpuppet.perform.takes import PenTake, Samples
from penpuppet.rig import Pose, load_rig

RIG = load_rig("child")
N = RIG.rest.values.size


def _wrap(a: np.ndarray) -> np.ndarray:
    with np.errstate(invalid="ignore"):  # an infinite angle: NaN, as the C gives
        return np.remainder(a + np.pi, 2 * np.pi) - np.pi


def reference_linear_xy(m: LinearXY, x: float, y: float) -> np.ndarray:
    """keys.py's LinearXY as numpy: the nearest segment, then formula (3) or (4) on it."""
    p = np.array((x, y))
    with np.errstate(invalid="ignore"):  # a NaN pen
        return _reference_linear_xy(m, p)


def _reference_linear_xy(m: LinearXY, p: np.ndarray) -> np.ndarray:
    along = np.clip(((p - m._a) * m._ab).sum(axis=1) / m._len2, 0.0, 1.0)
    nearest = m._a + along[:, None] * m._ab
    s = int(np.argmin(((nearest - p) ** 2).sum(axis=1)))
    axis = m._axis[s]
    if axis == 2:
        t = along[s]
    else:
        lo, hi = m._a[s, axis], m._b[s, axis]
        t = min(1.0, max(0.0, (p[axis] - lo) / (hi - lo)))
    return m._base[s] + t * m._delta[s]


def reference_values(c: Composer, t: float, live: LiveInput | None) -> np.ndarray:
    """layers.py's Composer.values_at with numpy's blends (each layer's value as it finds it)."""
    out = c._rest.copy()
    for layer, linear, angular, _ in c._playing:
        if live is not None and live.layer == layer.name:
            got = c._live_value(live, out)
        else:
            got = c._layer_value(layer, t, out)
        if got is None:
            continue
        value, pressure, tilt, fade = got
        w = layer.weight * {"pressure": pressure, "tilt": tilt}.get(layer.weight_from or "", 1.0)
        w *= fade
        if layer.mode == "additive":
            out[linear] += w * (value[linear] - c._rest[linear])
            out[angular] += w * _wrap(value[angular] - c._rest[angular])
        else:
            out[linear] += w * (value[linear] - out[linear])
            out[angular] += w * _wrap(value[angular] - out[angular])
    return out


def same(a: np.ndarray, b: np.ndarray) -> bool:
    """Bit for bit, NaN where NaN (a zero's sign aside)."""
    return a.shape == b.shape and bool(np.all((a == b) | (np.isnan(a) & np.isnan(b))))


angles = st.floats(-12.0, 12.0, allow_nan=False)
pen = st.one_of(st.floats(-0.5, 1.5), st.sampled_from([0.0, 0.125, 0.25, 0.5, 0.75, 1.0]))


@st.composite
def key_sets(draw: st.DrawFn, name: str = "k") -> KeySet:
    cols, rows = draw(st.integers(1, 6)), draw(st.integers(1, 6))
    ks = KeySet(name, cols, rows)
    for _ in range(draw(st.integers(1, 8))):
        block = (draw(st.integers(0, cols - 1)), draw(st.integers(0, rows - 1)))
        values = np.array(
            [draw(st.floats(-50, 50)) for _ in range(2)] + [draw(angles) for _ in range(N - 2)]
        )
        ks = ks.bind(block, Pose(values))
    return ks


@settings(max_examples=300, deadline=None)
@given(key_sets(), pen, pen)
def test_linear_xy_is_numpys_bit_for_bit(ks: KeySet, x: float, y: float) -> None:
    m = compile_key_set(ks)
    assert isinstance(m, LinearXY)
    if m._single is not None:
        assert same(m(x, y), m._single)
        return
    assert same(m(x, y), reference_linear_xy(m, x, y))
    for k in ks.keys:  # on a key, and a hair beside it
        cx, cy = ks.centre(k.block)
        for px, py in ((cx, cy), (math.nextafter(cx, 2.0), cy), (cx, math.nextafter(cy, -1.0))):
            assert same(m(px, py), reference_linear_xy(m, px, py))


def test_linear_xy_takes_a_nan_pen_as_numpy_does() -> None:
    ks = KeySet("k", 3, 3).bind((0, 0), RIG.rest).bind((2, 0), RIG.rest).bind((2, 2), RIG.rest)
    m = compile_key_set(ks)
    assert isinstance(m, LinearXY)
    for x, y in ((math.nan, 0.5), (0.5, math.nan), (math.inf, 0.2), (-math.inf, math.nan)):
        assert same(m(x, y), reference_linear_xy(m, x, y))


@st.composite
def layers(draw: st.DrawFn) -> tuple[Layer, ...]:
    names = channels(RIG)
    drawn = []
    for i in range(draw(st.integers(1, 4))):
        mask = draw(st.none() | st.frozensets(st.sampled_from(names), max_size=len(names)))
        take = PenTake(
            "k",
            draw(st.floats(0.0, 1.0)),
            Samples.from_rows([(0.0, 0.2, 0.3, 0.5, 1), (1.0, draw(pen), draw(pen), 1.0, 1)]),
        )
        drawn.append(
            Layer(
                f"l{i}",
                takes=(take,) if draw(st.booleans()) else (),
                mask=mask,
                mode=draw(st.sampled_from(["override", "additive"])),
                weight=draw(st.floats(0.0, 1.5)),
                weight_from=draw(st.sampled_from([None, "pressure", "tilt"])),
                mute=draw(st.booleans()) and draw(st.booleans()),
                solo=draw(st.booleans()) and draw(st.booleans()) and draw(st.booleans()),
                hold=draw(st.sampled_from(["none", "first", "last", "both"])),
            )
        )
    return tuple(drawn)


@settings(max_examples=300, deadline=None)
@given(
    key_sets(),
    layers(),
    st.floats(-0.5, 2.5),
    pen,
    pen,
    st.floats(0.0, 1.0),
    st.floats(-70.0, 70.0),
    st.booleans(),
)
def test_a_composition_is_numpys_bit_for_bit(
    ks: KeySet,
    drawn: tuple[Layer, ...],
    t: float,
    x: float,
    y: float,
    pressure: float,
    tilt: float,
    live: bool,
) -> None:
    c = Composer(RIG, [ks], drawn)
    performed = LiveInput(drawn[0].name, x, y, pressure, key_set="k", tilt_x=tilt) if live else None
    assert same(c.values_at(t, performed), reference_values(c, t, performed))


@settings(max_examples=200, deadline=None)
@given(st.lists(st.floats(allow_nan=True, allow_infinity=True), min_size=1, max_size=20))
def test_the_wrap_is_numpys_remainder(a: list[float]) -> None:
    value = np.array(a)
    n = value.size
    out, rest = np.zeros(n), np.zeros(n)
    _compose.blend(out, value, rest, np.arange(0), np.arange(n), 1.0, True)
    assert same(out, _wrap(value))


def test_the_blend_checks_its_buffers() -> None:
    out, value = np.zeros(4), np.zeros(4)
    with pytest.raises(ValueError, match="value"):
        _compose.blend(out, np.zeros(3), value, np.arange(2), np.arange(2), 1.0, False)
    with pytest.raises(IndexError, match="channel 4"):
        _compose.blend(out, value, value, np.arange(5), np.arange(0), 1.0, False)
    with pytest.raises(ValueError, match="linear"):
        _compose.blend(out, value, value, np.zeros(2), np.arange(0), 1.0, False)
    with pytest.raises(ValueError, match="out"):
        _compose.blend(np.zeros(4, np.float32), value, value, np.arange(0), np.arange(0), 1.0, 0)
    with pytest.raises(ValueError, match="axis"):
        _compose.LinearXY(*(np.zeros((1, 2)),) * 3, np.ones(1), np.array([3]), value, value)
