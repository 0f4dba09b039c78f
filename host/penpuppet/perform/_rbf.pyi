"""Types of the CPython binding of the RBF interpolator (``_rbf.c``, over ``rbf.h``).

Every array is a C-contiguous float64 buffer of the length the binding checks; ``out`` arrays
are written in place. Positional arguments only, as the binding parses them (``Model`` takes
keywords too).
"""

from typing import final

import numpy as np
import numpy.typing as npt

from penpuppet.perform.keys import Key

_Floats = npt.NDArray[np.float64]

def fit(
    n: int,
    d: int,
    r: int,
    k: int,
    points: _Floats,
    origin: _Floats,
    basis: _Floats,
    features: _Floats,
    w: _Floats,
    c: _Floats,
    /,
) -> bool:
    """The weights ``w`` (n x k) and polynomial ``c`` ((1 + r) x k) of n keys in d dimensions;
    False where the system is not definite (the keys cannot be told apart)."""

def hull(n: int, points: _Floats, out: _Floats, /) -> int:
    """The convex hull of n points on the plane into ``out`` (4n values): its corner count."""

@final
class Factor:
    """The factorised system of a set of key points (the part of a fit that depends on the
    points only), shared by the fits on those points."""

    @property
    def n(self) -> int:
        """How many keys."""

    @property
    def size(self) -> int:
        """How many doubles it holds."""

@final
class Model:
    """A fitted RBF interpolant over the arrays it keeps (they must outlive it unchanged)."""

    def __init__(
        self,
        n: int,
        d: int,
        r: int,
        roots: int,
        angles: int,
        points: _Floats,
        w: _Floats,
        c: _Floats,
        origin: _Floats,
        basis: _Floats,
        lo: _Floats,
        hi: _Floats,
        hull: _Floats,
        ref: _Floats,
        raw_points: _Floats,
        raw_values: _Floats,
    ) -> None: ...
    @property
    def factor(self) -> Factor | None:
        """The Factor a ``fit_keys`` model was fitted on; None for one built from arrays."""

    def pose(self, x: float, y: float, pressure: float, out: _Floats, /) -> int:
        """The channels at a pen point into ``out`` (roots, then angles): how many angles had
        no direction (those are the nearest key's, of ``raw_points`` and ``raw_values``)."""

def fit_keys(
    keys: tuple[Key, ...], cols: int, rows: int, d: int, roots: int, factors: list[Factor], /
) -> Model | None:
    """The fitted model of keys at distinct blocks of a cols x rows panel, spread over it (d 2),
    from the keys themselves: a ``Factor`` in ``factors`` on the same points is used again. None
    for any other key set (the caller fits it from arrays)."""
