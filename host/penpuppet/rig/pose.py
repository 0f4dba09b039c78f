"""Poses: the axis-position state of a rig as one flat vector of floats.

``values`` is ``[root_x, root_y, angle_0, ..., angle_{n-1}]`` with angles (radians) indexed like
the rig's joints; the root's entry is the character's world orientation. A pose is immutable and
knows nothing of names: pair it with its rig (``Rig.joint_names``) to read it.
"""

from __future__ import annotations

from collections.abc import Iterable

import numpy as np

ROOT_X, ROOT_Y, ANGLES = 0, 1, 2


class Pose:
    __slots__ = ("values",)
    values: np.ndarray

    def __init__(self, values: Iterable[float] | np.ndarray) -> None:
        v = np.array(values, dtype=np.float64)
        if v.ndim != 1 or v.size < ANGLES + 1:
            raise ValueError("a pose is root x, root y and at least one angle")
        v.flags.writeable = False
        object.__setattr__(self, "values", v)

    @classmethod
    def from_parts(cls, x: float, y: float, angles: Iterable[float]) -> Pose:
        return cls(np.concatenate(([x, y], np.asarray(tuple(angles), dtype=np.float64))))

    def __setattr__(self, name: str, value: object) -> None:
        raise AttributeError("Pose is immutable")

    @property
    def x(self) -> float:
        return float(self.values[ROOT_X])

    @property
    def y(self) -> float:
        return float(self.values[ROOT_Y])

    @property
    def angles(self) -> np.ndarray:
        """Read-only view of the joint angles."""
        return self.values[ANGLES:]

    def with_root(self, x: float, y: float) -> Pose:
        v = self.values.copy()
        v[ROOT_X], v[ROOT_Y] = x, y
        return Pose(v)

    def with_angle(self, joint: int, angle: float) -> Pose:
        v = self.values.copy()
        v[ANGLES + joint] = angle
        return Pose(v)

    def is_finite(self) -> bool:
        return bool(np.isfinite(self.values).all())

    def __eq__(self, other: object) -> bool:
        return isinstance(other, Pose) and np.array_equal(self.values, other.values)

    # unhashable (its values are a mutable array), as Python spells it; mypy expects a method
    __hash__ = None  # type: ignore[assignment]

    def __repr__(self) -> str:
        return f"Pose({self.values.tolist()!r})"


def lerp(a: Pose, b: Pose, t: float) -> Pose:
    """Straight blend of two poses of the same rig (angles blended as numbers)."""
    return Pose(a.values + (b.values - a.values) * t)
