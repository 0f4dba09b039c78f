"""A show's ``skins`` (images on the bones) in its JSON, read and written with the rest of the
character by ``codec``."""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

from penpuppet.fileio import LIMIT, Checker, is_number, shown_value, type_name, within
from penpuppet.rig import Rig
from penpuppet.show.model import Skin


def skin_to_dict(skin: Skin) -> dict[str, Any]:
    return {
        "link": list(skin.link),
        "image": skin.image,
        "offset": list(skin.offset),
        "rotation": skin.rotation,
        "scale": skin.scale,
        "order": skin.order,
    }


def decode_skins(
    check: Checker, rig: Rig | None, raw: Any, path_problem: Callable[[str], str | None]
) -> list[Skin]:
    """The skins of ``$.skins`` (``path_problem``: the codec's rule for a skin's image path)."""
    skins = []
    allowed = {"link", "image", "offset", "rotation", "scale", "order"}
    for i, s in enumerate(check.list_of(raw, "$.skins")):
        here = f"$.skins[{i}]"
        if not check.obj(s, here, allowed):
            continue
        ok = True
        link = s.get("link")
        if not (
            isinstance(link, list) and len(link) == 2 and all(isinstance(n, str) for n in link)
        ):
            check.add(f"{here}.link", "expected [parent joint, child joint]")
            ok = False
        elif rig is not None:
            a, b = link
            if not rig.is_bone(a, b):
                check.add(f"{here}.link", f"{a} - {b} is not a bone of the rig (parent, child)")
                ok = False
        image = s.get("image")
        if not isinstance(image, str):
            check.add(f"{here}.image", f"expected a path, got {type_name(image)}")
            ok = False
        elif (why := path_problem(image)) is not None:
            check.add(f"{here}.image", why)
            ok = False
        offset = s.get("offset", [0.0, 0.0])
        if not (
            isinstance(offset, list)
            and len(offset) == 2
            and all(is_number(v, LIMIT) for v in offset)
        ):
            check.add(f"{here}.offset", "expected [x, y]" + within(offset))
            ok = False
        ok &= check.number(s.get("rotation", 0.0), f"{here}.rotation", -360, 360)
        ok &= check.number(s.get("scale", 1.0), f"{here}.scale", 1e-6, 1e6)
        order = s.get("order", 0)
        if isinstance(order, bool) or not isinstance(order, int) or abs(order) > LIMIT:
            check.add(
                f"{here}.order",
                f"expected a whole number from {-LIMIT:g} to {LIMIT:g}, got {shown_value(order)}",
            )
            ok = False
        if ok:
            assert isinstance(link, list) and isinstance(image, str)  # as checked above
            skins.append(
                Skin(
                    (link[0], link[1]),
                    image,
                    (float(offset[0]), float(offset[1])),
                    float(s.get("rotation", 0.0)),
                    float(s.get("scale", 1.0)),
                    order,
                )
            )
    return skins
