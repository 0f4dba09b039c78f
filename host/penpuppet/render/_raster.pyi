"""Types of the CPython binding of the renderer's shapes (``_raster.c``, over ``raster.h``).

``planes`` is a writable, C-contiguous float32 array of shape (3, height, width): the picture's
red, green and blue, 0 to 255. Colours are (red, green, blue). Each call lays its shape on in
place and returns the box of pixels it may have changed (left, top, right, bottom; the right and
bottom out of it), or None when the shape misses the picture. Positional arguments only.
"""

import numpy as np
import numpy.typing as npt

_Planes = npt.NDArray[np.float32]
_Colour = tuple[float, float, float]
_Box = tuple[int, int, int, int]

def capsule(
    planes: _Planes, px: float, py: float, qx: float, qy: float, r: float, colour: _Colour, /
) -> _Box | None:
    """A line from (px, py) to (qx, qy), ``r`` either side, with round ends."""

def disc(
    planes: _Planes, x: float, y: float, r: float, ring: float, outline: _Colour, fill: _Colour, /
) -> _Box | None:
    """A disc of radius ``r`` at (x, y): a ring ``ring`` wide of ``outline`` around ``fill``."""

def square(
    planes: _Planes, x: float, y: float, r: float, w: float, colour: _Colour, /
) -> _Box | None:
    """The outline, ``w`` wide inwards, of the square with sides ``r`` from (x, y)."""
