"""Spatial keyframes: poses bound to blocks of a control panel, and how a pen point maps to a pose.

The control panel is a grid of ``cols`` x ``rows`` blocks over panel coordinates ``x, y`` in
[0, 1] (y down, as on a screen or a tablet). Binding a pose to a block makes a key at the block's
centre. Two interpolators turn a pen point into a pose (paper section 1.3):

- ``linear-xy``, the paper's formulas (3)/(4): the keys that share a row or a column form
  horizontal and vertical lines; the pen uses the line nearest to it and interpolates linearly
  between the two keys that bracket it on that line, along x on a horizontal line (3) and along
  y on a vertical one (4) (Fig. 5). A key that shares no row or column with another is joined to
  its nearest key. Like the paper's scheme, this is continuous along each line but may step where
  the nearest line changes.
- ``rbf``, Igarashi et al.'s spatial keyframing: radial basis functions phi(r) = r plus a degree-1
  polynomial, fitted once per change of the key set. Angles go through unit vectors (cos, sin)
  and back, so nothing spins at +-180 degrees; root translation is interpolated directly. A key
  set may add pressure as a third axis (``axes="xyp"``), for a pose reached by pressing hard, or
  the pen's tilt (``axes="xyt"``: 0 upright to 1 at 60 degrees), for one reached by leaning it;
  a key's ``pressure`` is then its place on that axis.

Outside the keys' span both clamp the pen point onto it (``rbf``: onto the keys' convex hull on
the panel, their bounding box with a third axis): no runaway extrapolation. Inside it every
channel, root translation included, is the interpolant itself (``rbf``: the values of scipy's
``RBFInterpolator(kernel="linear", degree=1)``). Angles come out within half a turn of the first
key's, so a joint never jumps a full turn between neighbouring pen points.
"""

from __future__ import annotations

import itertools
import math
from dataclasses import dataclass, replace

import numpy as np

from penpuppet.perform import _compose, _rbf
from penpuppet.rig.pose import ANGLES, Pose

INTERPOLATORS = ("linear-xy", "rbf")
AXES = ("xy", "xyp", "xyt")
_SAME = 1e-9  # points closer than this are one point


@dataclass(frozen=True)
class Key:
    """A pose bound to a block; ``pressure`` is its place on the pressure axis (``xyp`` only)."""

    block: tuple[int, int]
    pose: Pose
    pressure: float = 0.0


@dataclass(frozen=True)
class KeySet:
    name: str
    cols: int
    rows: int
    keys: tuple[Key, ...] = ()
    interpolator: str = "linear-xy"
    axes: str = "xy"

    def centre(self, block: tuple[int, int]) -> tuple[float, float]:
        c, r = block
        return ((c + 0.5) / self.cols, (r + 0.5) / self.rows)

    def block_at(self, x: float, y: float) -> tuple[int, int]:
        """The block under a panel point (clamped onto the panel)."""
        c = min(self.cols - 1, max(0, math.floor(x * self.cols)))
        r = min(self.rows - 1, max(0, math.floor(y * self.rows)))
        return (c, r)

    def key_at(self, block: tuple[int, int], pressure: float = 0.0) -> Key | None:
        for key in self.keys:
            if key.block == block and key.pressure == pressure:
                return key
        return None

    def bind(self, block: tuple[int, int], pose: Pose, pressure: float = 0.0) -> KeySet:
        """A key set with ``pose`` bound to ``block`` (replacing what was bound there)."""
        c, r = block
        if not (0 <= c < self.cols and 0 <= r < self.rows):
            raise ValueError(f"block {block} is outside the {self.cols}x{self.rows} panel")
        kept = tuple(k for k in self.keys if not (k.block == block and k.pressure == pressure))
        return replace(self, keys=(*kept, Key(block, pose, pressure)))

    def clear(self, block: tuple[int, int]) -> KeySet:
        return replace(self, keys=tuple(k for k in self.keys if k.block != block))


class Mapper:
    """A key set compiled for one rig: ``mapper(x, y, pressure)`` gives pose values fast."""

    def __init__(self, key_set: KeySet, angle_channels: np.ndarray) -> None:
        self.key_set = key_set
        self._angles = angle_channels  # indices of the angle channels in a pose vector

    def __call__(self, x: float, y: float, pressure: float = 0.0) -> np.ndarray:
        raise NotImplementedError

    def pose(self, x: float, y: float, pressure: float = 0.0) -> Pose:
        return Pose(self(x, y, pressure))


def compile_key_set(key_set: KeySet) -> Mapper:
    """The mapper of a key set; raises ValueError for a key set that cannot map anything."""
    if not key_set.keys:
        raise ValueError(f"key set {key_set.name!r} has no keys")
    angles = np.arange(ANGLES, key_set.keys[0].pose.values.size)
    if key_set.interpolator == "rbf":
        return RBF(key_set, angles)  # (which checks the poses' sizes as it reads them)
    _check_one_rig(key_set)
    if key_set.interpolator == "linear-xy":
        if key_set.axes != "xy":
            raise ValueError("a third axis (pressure or tilt) needs the rbf interpolator")
        return LinearXY(key_set, angles)
    raise ValueError(
        f"unknown interpolator {key_set.interpolator!r} (use {', '.join(INTERPOLATORS)})"
    )


def _check_one_rig(key_set: KeySet) -> None:
    if len({k.pose.values.size for k in key_set.keys}) > 1:
        raise ValueError(f"key set {key_set.name!r} mixes poses of different rigs")


def _wrap(a: np.ndarray) -> np.ndarray:
    return np.remainder(a + np.pi, 2 * np.pi) - np.pi


class LinearXY(Mapper):
    """The paper's interpolation, formulas (3) and (4)."""

    def __init__(self, key_set: KeySet, angle_channels: np.ndarray) -> None:
        super().__init__(key_set, angle_channels)
        points = np.array([key_set.centre(k.block) for k in key_set.keys])
        values = np.array([k.pose.values for k in key_set.keys])
        segments = _axis_segments(points)
        if len(points) > 1:
            # a key sharing no row or column with another joins its nearest key, so that the
            # pen can reach every key
            joined = {i for a, b, _ in segments for i in (a, b)}
            for i in range(len(points)):
                if i not in joined:
                    d = ((points - points[i]) ** 2).sum(axis=1)
                    d[i] = np.inf
                    j = int(np.argmin(d))
                    segments.append((min(i, j), max(i, j), 2))
        self._single = values[0].copy() if not segments else None
        self._size = values.shape[1]
        if segments:
            a, b, axis = (np.array(v) for v in zip(*segments, strict=True))
            self._a, self._b = points[a], points[b]
            self._axis = np.ascontiguousarray(axis, dtype=np.int64)
            self._base = values[a]
            delta = values[b] - values[a]
            delta[:, angle_channels] = _wrap(delta[:, angle_channels])  # the short way round
            self._delta = delta
            self._ab = self._b - self._a
            self._len2 = np.maximum((self._ab**2).sum(axis=1), _SAME)
            # the pen's distance to every segment, the nearest one's interpolation: one C call
            self._segments = _compose.LinearXY(
                self._a, self._b, self._ab, self._len2, self._axis, self._base, self._delta
            )

    def __call__(self, x: float, y: float, pressure: float = 0.0) -> np.ndarray:
        if self._single is not None:
            return self._single.copy()
        out = np.empty(self._size)
        self._segments.at(x, y, out)  # (compose.c: the nearest line, then (3) or (4) on it)
        return out


def _axis_segments(points: np.ndarray) -> list[tuple[int, int, int]]:
    """Adjacent keys along each row (axis 0: a horizontal line) and each column (axis 1)."""
    segments = []
    for axis, other in ((0, 1), (1, 0)):
        lines: dict[float, list[int]] = {}
        for i, pt in enumerate(points):
            lines.setdefault(round(float(pt[other]), 9), []).append(i)
        for members in lines.values():
            members.sort(key=lambda i: points[i, axis])
            for a, b in itertools.pairwise(members):
                if points[b, axis] - points[a, axis] > _SAME:
                    segments.append((a, b, axis))
    return segments


class RBF(Mapper):
    """Spatial keyframing (Igarashi et al. 2005): phi(r) = r with a degree-1 polynomial.

    The fit and the evaluation are C (``rbf.c``): the system is solved by the null-space method
    (Householder reflections, then Cholesky), the interpolant evaluated in one pass over the keys.
    Keys at distinct blocks spread over the panel, the common case, are fitted in one call from
    the keys themselves; the factor of their system depends on the points only and is kept for
    the next fit on the same points (a pose bound again where one was, a show recompiled).
    """

    def __init__(self, key_set: KeySet, angle_channels: np.ndarray) -> None:
        super().__init__(key_set, angle_channels)
        self._n_angles = len(angle_channels)  # the angles are every channel after the root's
        dim = 2 if key_set.axes == "xy" else 3
        try:
            model = _rbf.fit_keys(key_set.keys, key_set.cols, key_set.rows, dim, ANGLES, _FACTORS)
        except ValueError:  # a pose of another size than the first
            _check_one_rig(key_set)
            raise
        if model is None:
            _check_one_rig(key_set)
            model = _fit_general(key_set, dim, self._n_angles)
        else:
            _remember(model.factor)
        self._model = model

    def __call__(self, x: float, y: float, pressure: float = 0.0) -> np.ndarray:
        out = np.empty(ANGLES + self._n_angles)
        self._model.pose(x, y, pressure, out)  # an angle with no direction: the nearest key's
        return out


# the factors of recent fits, newest first, kept while they hold fewer doubles than this
_FACTORS: list[_rbf.Factor] = []
_FACTOR_DOUBLES = 1 << 22


def _remember(factor: _rbf.Factor | None) -> None:
    if factor is None:
        return
    if _FACTORS and _FACTORS[0] is factor:
        return
    kept = [factor, *(f for f in _FACTORS if f is not factor)]
    held = 0
    for i, f in enumerate(kept):
        held += f.size
        if held > _FACTOR_DOUBLES and i > 0:
            del kept[i:]
            break
    _FACTORS[:] = kept[:8]


def _fit_general(key_set: KeySet, dim: int, na: int) -> _rbf.Model:
    """Any key set: keys that share a point merge, keys on a line or at one point get the
    polynomial of their own span, a third axis keeps the pen in the keys' bounding box."""
    keys = key_set.keys
    count = len(keys)
    raw_points = np.empty((count, dim))
    blocks = itertools.chain.from_iterable(k.block for k in keys)
    raw_points[:, :2] = np.fromiter(blocks, np.float64, 2 * count).reshape(count, 2)
    raw_points[:, :2] += 0.5
    raw_points[:, :2] /= (key_set.cols, key_set.rows)  # the blocks' centres
    if dim == 3:
        raw_points[:, 2] = [k.pressure for k in keys]
    values = np.concatenate([k.pose.values for k in keys]).reshape(count, -1)
    ref = values[0, ANGLES:].copy()
    features = np.empty((count, ANGLES + 2 * na))
    features[:, :ANGLES] = values[:, :ANGLES]
    np.cos(values[:, ANGLES:], out=features[:, ANGLES : ANGLES + na])
    np.sin(values[:, ANGLES:], out=features[:, ANGLES + na :])
    points = raw_points
    if dim == 3 or len({k.block for k in keys}) < len(keys):  # (on the panel, a block is a point)
        points, features = _merge_coincident(raw_points, features)
    n, k = features.shape
    # the polynomial lives in the affine span of the keys (a point, a line or the plane)
    origin = points.sum(axis=0) / n
    hull = np.empty(0)
    basis = np.eye(2)
    if dim == 2 and n >= 3:
        corners = np.empty(4 * n)
        hull = corners[: 2 * _rbf.hull(n, points, corners)].copy()
    if len(hull) < 6:  # not spread over the plane: find the span they do have
        hull = np.empty(0)
        basis = _span(points - origin) if n > 1 else np.zeros((dim, 0))
    rank = basis.shape[1]
    w = np.empty((n, k))
    c = np.empty((1 + rank, k))
    if not _rbf.fit(n, dim, rank, k, points, origin, basis, features, w, c):
        w, c = _solve_dense(points, origin, basis, features)
    # on the panel's plane the pen is kept inside the keys' convex hull (projected onto its
    # nearest edge when outside), where the interpolant is scipy's exactly; with a third axis,
    # or keys on a line, inside their bounding box
    return _rbf.Model(
        n,
        dim,
        rank,
        ANGLES,
        na,
        points,
        w,
        c,
        origin,
        basis,
        points.min(axis=0),
        points.max(axis=0),
        hull,
        ref,
        raw_points,
        values,
    )


def _span(centred: np.ndarray) -> np.ndarray:
    """An orthonormal basis (columns) of the space the centred points span."""
    _, sv, vt = np.linalg.svd(centred, full_matrices=False)
    rank = int((sv > 1e-9 * max(1.0, sv[0])).sum())
    return np.ascontiguousarray(vt[:rank].T)


def _solve_dense(
    points: np.ndarray, origin: np.ndarray, basis: np.ndarray, features: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """The interpolation system solved whole, for keys the null-space method cannot tell apart."""
    poly = np.concatenate((np.ones((len(points), 1)), (points - origin) @ basis), axis=1)
    n, m = len(points), poly.shape[1]
    system = np.zeros((n + m, n + m))
    system[:n, :n] = np.sqrt(((points[:, None, :] - points[None, :, :]) ** 2).sum(axis=2))
    system[:n, n:] = poly
    system[n:, :n] = poly.T
    rhs = np.zeros((n + m, features.shape[1]))
    rhs[:n] = features
    try:
        solution = np.linalg.solve(system, rhs)
    except np.linalg.LinAlgError:
        solution = np.linalg.lstsq(system, rhs, rcond=None)[0]
    return np.ascontiguousarray(solution[:n]), np.ascontiguousarray(solution[n:])


def _merge_coincident(points: np.ndarray, features: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Keys at one point become one key with their mean features (a singular system otherwise)."""
    cells = np.round(points / _SAME).astype(np.int64)
    _, first, inverse = np.unique(cells, axis=0, return_index=True, return_inverse=True)
    if len(first) == len(points):
        return points, features
    inverse = inverse.ravel()
    sums = np.zeros((len(first), features.shape[1]))
    np.add.at(sums, inverse, features)
    counts = np.bincount(inverse, minlength=len(first))
    return points[first], sums / counts[:, None]
