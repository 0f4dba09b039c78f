"""Types of the CPython binding of the live pose's arithmetic (``_compose.c``, over
``compose.h``).

Every array is a C-contiguous float64 (indices and axes: int64) buffer of the length the binding
checks; ``out`` arrays are written in place. Positional arguments only (``LinearXY`` takes
keywords too).
"""

from typing import final

import numpy as np
import numpy.typing as npt

_Floats = npt.NDArray[np.float64]
_Ints = npt.NDArray[np.intp]

@final
class LinearXY:
    """A linear-xy key set's segments (``keys.LinearXY``), over arrays it keeps."""

    def __init__(
        self,
        a: _Floats,
        b: _Floats,
        ab: _Floats,
        len2: _Floats,
        axis: _Ints,
        base: _Floats,
        delta: _Floats,
    ) -> None: ...
    def at(self, x: float, y: float, out: _Floats, /) -> None:
        """The channels at pen point (x, y) into ``out``."""

def blend(
    out: _Floats,
    value: _Floats,
    rest: _Floats,
    linear: _Ints,
    angular: _Ints,
    w: float,
    additive: bool,
    /,
) -> None:
    """One layer's ``value`` into ``out`` at its ``linear`` and ``angular`` channels, by weight
    ``w``: toward the value (override) or by its difference from ``rest`` (additive)."""
