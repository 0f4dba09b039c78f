"""Types of the CPython binding of the safety limiter's step (``_limit.c``, over ``limit.h``).

Every array is a C-contiguous float64 buffer of one length; ``position``, ``velocity`` and
``out`` are written in place. Positional arguments only.
"""

import numpy as np
import numpy.typing as npt

_Floats = npt.NDArray[np.float64]

def step(
    dt: float,
    lo: _Floats,
    hi: _Floats,
    vmax: _Floats,
    amax: _Floats,
    position: _Floats,
    velocity: _Floats,
    target: _Floats,
    out: _Floats,
    /,
) -> None:
    """The next command toward ``target`` into ``out``, within every limit (``Safety.step``)."""
