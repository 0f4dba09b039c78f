"""Types of the CPython binding of the CCD solver (``_ccd.c``, over ``ccd.h``).

Every array is a C-contiguous buffer of the item size the binding checks: ``int`` for the
tree's indices and the effectors, float64 for lengths, limits, angles and points, one byte for
the flags. Positional arguments only, as the binding parses them.
"""

from typing import final

import numpy as np
import numpy.typing as npt

_Ints = npt.NDArray[np.intc]
_Floats = npt.NDArray[np.float64]
_Flags = npt.NDArray[np.uint8] | npt.NDArray[np.bool_]

@final
class Solver:
    """FK and CCD for one joint tree of n joints."""

    def __init__(
        self,
        parent: _Ints,
        order: _Ints,
        length: _Floats,
        lo: _Floats,
        hi: _Floats,
        limited: _Flags,
    ) -> None: ...
    def forward(self, angles: _Floats, root_x: float, root_y: float, out: _Floats, /) -> None:
        """World positions of every joint into ``out`` (2n values: x, y per joint)."""

    def solve(
        self,
        angles: _Floats,
        root_x: float,
        root_y: float,
        effectors: _Ints,
        goals: _Floats,
        moved: _Flags,
        tolerance: float,
        max_iterations: int,
        /,
    ) -> tuple[int, float]:
        """Multi-constraint CCD into ``angles`` (the warm start, written with the result):
        (iterations, summed squared distance)."""
