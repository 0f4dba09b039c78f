"""Spatial key sets: the paper's linear-xy interpolation and Igarashi's RBF."""

from __future__ import annotations

import itertools
import math

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from penpuppet.perform.keys import KeySet, compile_key_set
from penpuppet.rig import Pose, load_rig

RIG = load_rig("child")
N = len(RIG.joints)


def pose(x: float = 0.0, y: float = 0.0, deg: float = 0.0, joint: str = "elbow_l") -> Pose:
    angles = list(RIG.rest.angles)
    angles[RIG.index[joint]] = math.radians(deg)
    return Pose.from_parts(x, y, angles)


def angle(values: np.ndarray, joint: str = "elbow_l") -> float:
    return math.degrees(values[2 + RIG.index[joint]])


@pytest.mark.parametrize("kind", ["linear-xy", "rbf"])
def test_keys_are_reproduced_at_their_blocks(kind: str) -> None:
    ks = KeySet("k", 4, 3, interpolator=kind)
    for i, block in enumerate([(0, 0), (3, 0), (0, 2), (3, 2), (1, 1)]):
        ks = ks.bind(block, pose(10.0 * i, -3.0 * i, 20.0 * i))
    m = compile_key_set(ks)
    for key in ks.keys:
        assert m(*ks.centre(key.block)) == pytest.approx(key.pose.values, abs=1e-9)


def test_linear_xy_two_keys_in_a_row_is_formula_3() -> None:
    ks = KeySet("k", 4, 1).bind((0, 0), pose(0, 0, 0)).bind((3, 0), pose(30, 6, 60))
    m = compile_key_set(ks)
    (x1, y), (x2, _) = ks.centre((0, 0)), ks.centre((3, 0))
    for u in (0.0, 0.25, 0.5, 0.9, 1.0):
        v = m(x1 + u * (x2 - x1), y)
        assert angle(v) == pytest.approx(60 * u)
        assert (v[0], v[1]) == pytest.approx((30 * u, 6 * u))
    # off the line or past its ends: clamped, not extrapolated
    assert angle(m(0.0, 0.9)) == pytest.approx(0.0)
    assert angle(m(1.0, 0.1)) == pytest.approx(60.0)


def test_linear_xy_uses_the_nearest_line_as_in_figure_5() -> None:
    # four keys at the corners: s1 top left, s2 top right, s3 bottom right, s4 bottom left
    ks = KeySet("k", 3, 3)
    for block, deg in (((0, 0), 0.0), ((2, 0), 40.0), ((2, 2), 80.0), ((0, 2), 120.0)):
        ks = ks.bind(block, pose(deg=deg))
    m = compile_key_set(ks)
    (xl, yt), (xr, yb) = ks.centre((0, 0)), ks.centre((2, 2))
    # near the left vertical line, a third of the way down: formula (4) between s1 and s4
    assert angle(m(xl + 0.02, yt + (yb - yt) / 3)) == pytest.approx(40.0)
    # near the top line, a quarter of the way across: formula (3) between s1 and s2
    assert angle(m(xl + (xr - xl) / 4, yt + 0.01)) == pytest.approx(10.0)
    # near the right line, halfway down: between s2 and s3
    assert angle(m(xr - 0.03, (yt + yb) / 2)) == pytest.approx(60.0)


@pytest.mark.parametrize("kind", ["linear-xy", "rbf"])
def test_angles_blend_the_short_way_round(kind: str) -> None:
    ks = (
        KeySet("k", 2, 1, interpolator=kind)
        .bind((0, 0), pose(deg=170))
        .bind((1, 0), pose(deg=-170))
    )
    m = compile_key_set(ks)
    mid = angle(m(0.5, 0.5))
    assert abs(abs(mid) - 180.0) < 1e-6  # through 180, not through 0
    # and a sweep across never jumps
    sweep = [angle(m(x, 0.5)) for x in np.linspace(0.2, 0.8, 61)]
    assert max(abs(b - a) for a, b in itertools.pairwise(sweep)) < 2.0


def test_rbf_degenerate_key_sets_are_stable() -> None:
    one = compile_key_set(KeySet("k", 3, 3, interpolator="rbf").bind((1, 1), pose(5, 5, 30)))
    assert one(0.0, 0.0) == pytest.approx(pose(5, 5, 30).values)
    two = (
        KeySet("k", 3, 3, interpolator="rbf")
        .bind((0, 0), pose(0, 0, 0))
        .bind((2, 2), pose(10, 0, 90))
    )
    m = compile_key_set(two)
    assert angle(m(0.5, 0.5)) == pytest.approx(45.0, abs=1e-6)  # halfway along the diagonal
    assert np.isfinite(m(0.0, 1.0)).all()
    line = KeySet("k", 4, 1, interpolator="rbf")
    for c, deg in ((0, 0.0), (1, 10.0), (3, 90.0)):
        line = line.bind((c, 0), pose(deg=deg))
    m = compile_key_set(line)
    assert np.isfinite(m(0.3, 0.9)).all()
    # coincident keys (one block, two pressures, on an xy key set) merge instead of a singular solve
    same = (
        KeySet("k", 2, 1, interpolator="rbf")
        .bind((0, 0), pose(deg=0))
        .bind((0, 0), pose(deg=40), 1.0)
    )
    same = same.bind((1, 0), pose(deg=80))
    m = compile_key_set(same)
    assert angle(m(*same.centre((0, 0)))) == pytest.approx(20.0, abs=1e-6)


def test_rbf_is_clamped_outside_the_keys() -> None:
    ks = KeySet("k", 4, 4, interpolator="rbf")
    for block, x in (((1, 1), 0.0), ((2, 1), 10.0), ((1, 2), 20.0), ((2, 2), 40.0)):
        ks = ks.bind(block, pose(x, 0, x))
    m = compile_key_set(ks)
    far = m(50.0, -50.0)
    corner = m(*ks.centre((2, 1)))
    assert far == pytest.approx(corner)  # the pen point is clamped onto the keys' span
    for x in np.linspace(0, 1, 11):
        for y in np.linspace(0, 1, 11):  # nowhere a runaway value
            assert -1.0 <= m(x, y)[0] <= 41.0


def test_rbf_root_translation_is_the_interpolant_inside_the_keys_hull() -> None:
    # issue 14: root_x was clamped to the keys' range of root values (0.0 here, scipy -2.98)
    scipy_interpolate = pytest.importorskip("scipy.interpolate")
    ks = KeySet("k", 4, 4, interpolator="rbf")
    for block, x in (((0, 0), 0.0), ((2, 1), 0.0), ((3, 2), 10.0), ((3, 3), 0.0)):
        ks = ks.bind(block, pose(x, 0.0, 0.0))
    m = compile_key_set(ks)
    points = np.array([ks.centre(k.block) for k in ks.keys])
    peer = scipy_interpolate.RBFInterpolator(
        points, np.array([k.pose.x for k in ks.keys]), kernel="linear", degree=1
    )
    assert m(0.5, 0.4375)[0] == pytest.approx(float(peer([[0.5, 0.4375]])[0]), abs=1e-9)
    assert m(0.5, 0.4375)[0] == pytest.approx(-2.98, abs=0.01)


def test_rbf_matches_scipy_inside_the_keys_span() -> None:
    scipy_interpolate = pytest.importorskip("scipy.interpolate")
    rng = np.random.default_rng(3)
    ks = KeySet("k", 8, 8, interpolator="rbf")
    blocks = {(int(c), int(r)) for c, r in rng.integers(0, 8, size=(12, 2))}
    for block in sorted(blocks):
        ks = ks.bind(block, pose(float(rng.uniform(-50, 50)), 0.0, 0.0))
    m = compile_key_set(ks)
    points = np.array([ks.centre(k.block) for k in ks.keys])
    peer = scipy_interpolate.RBFInterpolator(
        points, np.array([k.pose.x for k in ks.keys]), kernel="linear", degree=1
    )
    from scipy.spatial import Delaunay

    hull = Delaunay(points)
    box_lo, box_hi = points.min(axis=0), points.max(axis=0)
    inside = [p for p in rng.uniform(box_lo, box_hi, size=(400, 2)) if hull.find_simplex(p) >= 0]
    assert len(inside) > 100
    for p in inside:
        assert m(*p)[0] == pytest.approx(float(peer(p[None])[0]), abs=1e-9)


def test_pressure_axis() -> None:
    ks = KeySet("k", 2, 1, interpolator="rbf", axes="xyp")
    ks = ks.bind((0, 0), pose(deg=0)).bind((0, 0), pose(deg=60), 1.0).bind((1, 0), pose(deg=0))
    m = compile_key_set(ks)
    x, y = ks.centre((0, 0))
    assert angle(m(x, y, 0.0)) == pytest.approx(0.0, abs=1e-9)
    assert angle(m(x, y, 1.0)) == pytest.approx(60.0, abs=1e-9)
    assert 0.0 < angle(m(x, y, 0.5)) < 60.0
    with pytest.raises(ValueError, match="needs the rbf"):
        compile_key_set(KeySet("k", 2, 1, axes="xyp").bind((0, 0), pose()))


def test_binding_rebinding_and_clearing() -> None:
    ks = KeySet("k", 3, 2).bind((0, 0), pose(deg=10)).bind((0, 0), pose(deg=20))
    assert len(ks.keys) == 1 and ks.key_at((0, 0)).pose == pose(deg=20)
    assert ks.clear((0, 0)).keys == ()
    with pytest.raises(ValueError, match="outside the 3x2 panel"):
        ks.bind((3, 0), pose())
    with pytest.raises(ValueError, match="no keys"):
        compile_key_set(KeySet("k", 3, 2))
    assert ks.block_at(0.99, 0.01) == (2, 0) and ks.block_at(-1, 5) == (0, 1)


@given(
    st.lists(
        st.tuples(st.integers(0, 5), st.integers(0, 5), st.floats(-180, 180), st.floats(-9, 9)),
        min_size=1,
        max_size=12,
    ),
    st.sampled_from(["linear-xy", "rbf"]),
    st.floats(-0.5, 1.5),
    st.floats(-0.5, 1.5),
)
def test_any_key_set_maps_every_point_to_a_finite_bounded_pose(keys, kind, x, y) -> None:
    ks = KeySet("k", 6, 6, interpolator=kind)
    for c, r, deg, rx in keys:
        ks = ks.bind((c, r), pose(rx, 0.0, deg))
    v = compile_key_set(ks)(x, y)
    assert np.isfinite(v).all()
    xs = [k.pose.x for k in ks.keys]
    if kind == "linear-xy":  # between two keys' values
        assert min(xs) - 1e-9 <= v[0] <= max(xs) + 1e-9
    else:  # the interpolant may swing past the keys' values inside their hull, not run away
        span = max(xs) - min(xs)
        assert min(xs) - 2 * span - 1e-9 <= v[0] <= max(xs) + 2 * span + 1e-9
    j = 2 + RIG.index["elbow_l"]
    keyed = [k.pose.values[j] for k in ks.keys]
    if kind == "rbf":  # within half a turn of the first key: no full-turn jumps
        assert abs(v[j] - keyed[0]) <= math.pi + 1e-9
    else:  # on the short arc between two keys

        def arc(a: float, b: float) -> float:
            return abs(math.remainder(b - a, math.tau))

        assert any(arc(a, v[j]) + arc(v[j], b) <= arc(a, b) + 1e-7 for a in keyed for b in keyed)


def _system_residual(points, origin, basis, features, w, c) -> float:
    """How far w, c are from solving the interpolation system (scaled by the features)."""
    kernel = np.sqrt(((points[:, None, :] - points[None, :, :]) ** 2).sum(axis=2))
    poly = np.concatenate((np.ones((len(points), 1)), (points - origin) @ basis), axis=1)
    fit = kernel @ w + poly @ c - features
    side = poly.T @ w
    return float(max(np.abs(fit).max(), np.abs(side).max()) / max(1.0, np.abs(features).max()))


@pytest.mark.parametrize(
    "n, dim, seed",
    [(1, 2, 0), (2, 2, 1), (3, 2, 2), (4, 2, 3), (17, 2, 4), (100, 2, 5), (60, 3, 6), (5, 3, 7)],
)
def test_rbf_c_fit_solves_the_system_as_the_dense_solve_does(n: int, dim: int, seed: int) -> None:
    from penpuppet.perform import _rbf
    from penpuppet.perform.keys import _solve_dense, _span

    rng = np.random.default_rng(seed)
    points = rng.uniform(0.0, 1.0, size=(n, dim))
    features = rng.normal(size=(n, 26))
    origin = points.mean(axis=0)
    basis = _span(points - origin) if n > 1 else np.zeros((dim, 0))
    rank = basis.shape[1]
    w, c = np.empty((n, 26)), np.empty((1 + rank, 26))
    assert _rbf.fit(n, dim, rank, 26, points, origin, basis, features, w, c)
    assert _system_residual(points, origin, basis, features, w, c) < 1e-9
    dense_w, dense_c = _solve_dense(points, origin, basis, features)
    assert np.allclose(w, dense_w, atol=1e-7) and np.allclose(c, dense_c, atol=1e-7)


def test_rbf_c_fit_refuses_keys_it_cannot_tell_apart_and_the_dense_solve_takes_them() -> None:
    from penpuppet.perform import _rbf

    points = np.array([[0.1, 0.1], [0.9, 0.2], [0.5, 0.8], [0.5, 0.8]])  # two at one point
    features = np.arange(8.0).reshape(4, 2)
    origin = points.mean(axis=0)
    w, c = np.empty((4, 2)), np.empty((3, 2))
    assert not _rbf.fit(4, 2, 2, 2, points, origin, np.eye(2), features, w, c)
    # through the key set, coincident keys are merged and the result stays finite
    ks = KeySet("k", 4, 4, interpolator="rbf", axes="xyp")
    ks = ks.bind((0, 0), pose(deg=0)).bind((3, 1), pose(deg=30)).bind((1, 3), pose(deg=60))
    ks = ks.bind((1, 3), pose(deg=61), 1e-12)
    assert np.isfinite(compile_key_set(ks)(0.4, 0.5, 0.0)).all()


def test_rbf_c_binding_checks_its_buffers() -> None:
    from penpuppet.perform import _rbf

    points = np.zeros((3, 2))
    with pytest.raises(ValueError, match="points"):
        _rbf.fit(
            4,
            2,
            2,
            2,
            points,
            np.zeros(2),
            np.eye(2),
            np.zeros((4, 2)),
            np.empty((4, 2)),
            np.empty((3, 2)),
        )
    with pytest.raises(ValueError, match="float64"):
        _rbf.hull(3, np.zeros((3, 2), dtype=np.float32), np.empty(12))
    with pytest.raises(TypeError):
        _rbf.Model().pose(0.0, 0.0, 0.0, np.empty(3))


@given(
    st.lists(st.tuples(st.integers(0, 9), st.integers(0, 9)), min_size=3, max_size=40, unique=True)
)
def test_rbf_c_hull_matches_the_monotone_chain(blocks) -> None:
    from penpuppet.perform import _rbf

    pts = np.array(blocks, dtype=np.float64)
    out = np.empty(4 * len(pts))
    corners = out[: 2 * _rbf.hull(len(pts), pts, out)].reshape(-1, 2)
    ordered = sorted(map(tuple, pts.tolist()))

    def half(seq):
        chain = []
        for q in seq:
            while len(chain) >= 2:
                (ax, ay), (bx, by) = chain[-2], chain[-1]
                if (bx - ax) * (q[1] - ay) - (by - ay) * (q[0] - ax) > 1e-15:
                    break
                chain.pop()
            chain.append(q)
        return chain

    expected = half(ordered)[:-1] + half(ordered[::-1])[:-1]
    assert [tuple(p) for p in corners.tolist()] == expected


def _scipy_pose(ks: KeySet, at: np.ndarray) -> np.ndarray:
    """scipy's interpolant of the key set's features at points, back to channels (roots, then
    each angle as the direction of its fitted cosine and sine)."""
    scipy_interpolate = pytest.importorskip("scipy.interpolate")
    v = np.array([k.pose.values for k in ks.keys])
    points = np.array([ks.centre(k.block) for k in ks.keys])
    features = np.concatenate((v[:, :2], np.cos(v[:, 2:]), np.sin(v[:, 2:])), axis=1)
    f = scipy_interpolate.RBFInterpolator(points, features, kernel="linear", degree=1)(at)
    na = v.shape[1] - 2
    return np.concatenate((f[:, :2], np.arctan2(f[:, 2 + na :], f[:, 2 : 2 + na])), axis=1)


def _assert_scipys_answer(ks: KeySet, seed: int) -> None:
    m = compile_key_set(ks)
    points = np.array([ks.centre(k.block) for k in ks.keys])
    pairs = np.random.default_rng(seed).integers(0, len(points), size=(30, 2))
    at = (points[pairs[:, 0]] + points[pairs[:, 1]]) / 2  # inside the keys' hull
    for p, theirs in zip(at, _scipy_pose(ks, at), strict=True):
        ours = m(*p)
        assert ours[:2] == pytest.approx(theirs[:2], abs=1e-9)
        turn = np.remainder(ours[2:] - theirs[2:] + np.pi, 2 * np.pi) - np.pi
        assert np.abs(turn).max() < 1e-9


def _random_keys(count: int, cols: int, rows: int, seed: int, scale: float = 1.0) -> KeySet:
    rng = np.random.default_rng(seed)
    cells = rng.permutation(cols * rows)[:count]
    ks = KeySet("k", cols, rows, interpolator="rbf")
    for cell in cells:
        values = RIG.rest.values + rng.normal(0.0, scale, RIG.rest.values.size)
        ks = ks.bind((int(cell % cols), int(cell // cols)), Pose(values))
    return ks


def test_rbf_keeps_the_factor_of_its_points_and_a_changed_point_drops_it() -> None:
    ks = _random_keys(20, 6, 5, seed=1)
    first = compile_key_set(ks)._model.factor
    assert first is not None and first.n == 20
    # a pose bound again at a block that has one: the same points, new values
    block = ks.keys[7].block
    again = ks.bind(block, pose(3.0, -2.0, 120.0))
    assert compile_key_set(again)._model.factor is first
    _assert_scipys_answer(again, seed=2)
    # one key moved to a free block: the points change, so does the factor
    free = next((c, r) for c in range(6) for r in range(5) if ks.key_at((c, r)) is None)
    moved = ks.clear(block).bind(free, ks.keys[7].pose)
    assert compile_key_set(moved)._model.factor is not first
    _assert_scipys_answer(moved, seed=3)
    # the same blocks bound in another order are other points to the factor: scipy's answer too
    shuffled = KeySet("k", 6, 5, tuple(reversed(again.keys)), "rbf")
    _assert_scipys_answer(shuffled, seed=4)


@pytest.mark.parametrize("scale", [0.4, 3.0, 40.0, 3e6])
def test_rbf_fit_from_the_keys_is_the_general_fit(scale: float) -> None:
    from penpuppet.perform import _rbf
    from penpuppet.perform.keys import _fit_general

    ks = _random_keys(30, 7, 6, seed=5, scale=scale)  # angles of many turns, some past 1e6 rad
    fast = _rbf.fit_keys(ks.keys, ks.cols, ks.rows, 2, 2, [])
    assert fast is not None
    general = _fit_general(ks, 2, N)
    assert general.factor is None
    a, b = np.empty(2 + N), np.empty(2 + N)
    for x, y in np.random.default_rng(6).uniform(-0.2, 1.2, size=(100, 2)):
        fast.pose(x, y, 0.0, a)
        general.pose(x, y, 0.0, b)
        turn = np.remainder(a[2:] - b[2:] + np.pi, 2 * np.pi) - np.pi
        assert np.abs(a[:2] - b[:2]).max() < 1e-9 * max(1.0, scale) and np.abs(turn).max() < 1e-9


def test_rbf_fit_from_the_keys_leaves_the_uncommon_key_sets_to_the_general_fit() -> None:
    from penpuppet.perform import _rbf
    from penpuppet.perform.keys import Key

    ks = _random_keys(6, 3, 3, seed=7)
    assert _rbf.fit_keys(ks.keys, 3, 3, 2, 2, []) is not None
    assert _rbf.fit_keys(ks.keys, 3, 3, 3, 2, []) is None  # a third axis
    assert _rbf.fit_keys(ks.keys[:2], 3, 3, 2, 2, []) is None  # too few to span the panel
    line = tuple(Key((c, 1), pose(deg=10.0 * c)) for c in range(3))
    assert _rbf.fit_keys(line, 3, 3, 2, 2, []) is None  # on a line
    twice = (*ks.keys, Key(ks.keys[0].block, pose(), 1.0))
    assert _rbf.fit_keys(twice, 3, 3, 2, 2, []) is None  # two keys at one block
    outside = (*ks.keys, Key((5, 0), pose()))
    assert _rbf.fit_keys(outside, 3, 3, 2, 2, []) is None  # a block off the panel
    with pytest.raises(ValueError, match="a key's pose"):
        _rbf.fit_keys((*ks.keys, Key((2, 2), Pose(np.zeros(5)))), 3, 3, 2, 2, [])


def test_rbf_angle_with_no_direction_is_the_nearest_keys() -> None:
    # opposite angles at the corners of a square: at its centre the fitted cosine and sine of
    # elbow_l both vanish, so the angle is the nearest key's (the first of four at one distance)
    ks = KeySet("k", 3, 3, interpolator="rbf")
    for block, deg in (((0, 0), 0.0), ((2, 0), 180.0), ((0, 2), 180.0), ((2, 2), 0.0)):
        ks = ks.bind(block, pose(deg=deg))
    m = compile_key_set(ks)
    assert m._model.factor is not None  # the fit from the keys
    assert angle(m(0.5, 0.5)) == pytest.approx(0.0, abs=1e-9)
    # off the centre a direction again: the nearer keys' way
    assert angle(m(0.3, 0.3)) == pytest.approx(0.0, abs=1e-9)
    assert abs(angle(m(0.7, 0.3))) == pytest.approx(180.0, abs=1e-9)


@pytest.mark.parametrize("kind", ["linear-xy", "rbf"])
def test_a_key_set_of_two_rigs_is_refused(kind: str) -> None:
    other = Pose(np.zeros(5))  # a pose of a smaller rig
    spread = KeySet("k", 3, 3, interpolator=kind).bind((0, 0), pose()).bind((2, 0), pose())
    for ks in (spread.bind((1, 2), other), spread.bind((1, 0), other)):  # spread, on a line
        with pytest.raises(ValueError, match="key set 'k' mixes poses of different rigs"):
            compile_key_set(ks)
