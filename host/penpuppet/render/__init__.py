"""Pictures of a posed character, for the headless demo, ``ik --png`` and the exports.

``painter`` draws them (one antialiased pass onto a canvas kept from frame to frame); ``skins``
loads the images on the bones (bounded, for the renderer, the app's canvas and ``check``) and
places them. This module is the package's interface.
"""

from penpuppet.render.painter import (
    EFFECTOR_FILL,
    FRAME_COLOURS,
    INK,
    JOINT_FILL,
    PAPER,
    PIN,
    ROOT_FILL,
    TARGET,
    Painter,
    render_pose,
    save_png,
)
from penpuppet.render.skins import (
    MAX_SKIN_BYTES,
    MAX_SKIN_PIXELS,
    MAX_SKIN_SIDE,
    SVG_REFUSED,
    load_skin_image,
    skin_report,
    svg_problem,
)

__all__ = [
    "EFFECTOR_FILL",
    "FRAME_COLOURS",
    "INK",
    "JOINT_FILL",
    "MAX_SKIN_BYTES",
    "MAX_SKIN_PIXELS",
    "MAX_SKIN_SIDE",
    "PAPER",
    "PIN",
    "ROOT_FILL",
    "SVG_REFUSED",
    "TARGET",
    "Painter",
    "load_skin_image",
    "render_pose",
    "save_png",
    "skin_report",
    "svg_problem",
]
