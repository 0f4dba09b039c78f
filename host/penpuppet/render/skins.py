"""Skins: the images on the bones. One bounded loader for the renderer, the exports, the app's
canvas and ``check`` (PNG through Pillow, its size checked before a pixel is decoded; SVG
through Qt, with no text, no fonts and no other files), and where a skin goes on a posed rig.
"""

from __future__ import annotations

import functools
import io
import math
import os
import re
import struct
import sys
from collections.abc import Callable
from dataclasses import dataclass
from typing import NoReturn
from xml.parsers import expat

import numpy as np
from PIL import Image

from penpuppet.fileio import FileProblem, read_bytes, shown_path
from penpuppet.rig.model import Rig
from penpuppet.show.files import skin_file
from penpuppet.show.model import Show, Skin

SkinPlacement = tuple[float, float, float, float, float, Image.Image]


def place_skin(rig: Rig, xy: np.ndarray, skin: Skin, folder: str | None) -> SkinPlacement | None:
    """Where a skin goes: its centre (rig units), its size (rig units), its turn (degrees) and
    its image; None for a skin that cannot be drawn. Its centre is at ``offset`` from the
    parent joint (x along the bone), turned with the bone and by ``rotation``, ``scale`` rig
    units per image pixel."""
    a, b = (rig.index.get(n) for n in skin.link)
    path = skin_file(folder, skin.image)
    if a is None or b is None or path is None:
        return None
    source, problem = load_skin_image(str(path))
    if source is None:
        _warn_once(str(path), problem or "cannot be read")
        return None
    (ax, ay), (bx, by) = xy[a], xy[b]
    angle = math.atan2(by - ay, bx - ax)
    ox, oy = skin.offset
    cx = ax + ox * math.cos(angle) - oy * math.sin(angle)
    cy = ay + ox * math.sin(angle) + oy * math.cos(angle)
    w, h = source.width * skin.scale, source.height * skin.scale
    if not all(math.isfinite(v) for v in (cx, cy, w, h)):
        return None
    return (cx, cy, w, h, math.degrees(angle) + skin.rotation, source)


def draw_skin(
    img: Image.Image,
    placement: SkinPlacement,
    px: Callable[[float, float], tuple[float, float]],
    scale: float,
) -> None:
    """A placed skin, in the picture's pixels (``px``, ``scale`` of them per rig unit). A skin
    far off the picture is skipped, and a huge one drawn only where the picture is."""
    cx, cy, w, h, turn, source = placement
    k = scale * w / source.width  # image pixels -> picture pixels
    x, y = px(cx, cy)
    w, h = source.width * k, source.height * k
    if not all(math.isfinite(v) for v in (x, y, w, h)):
        return
    reach = math.hypot(w, h) / 2
    if x + reach < 0 or x - reach > img.width or y + reach < 0 or y - reach > img.height:
        return  # nothing of it in the picture
    if w * h > 4 * img.width * img.height:
        # larger than the picture: map the picture's pixels back into the image instead
        theta = math.radians(turn)
        c, s = math.cos(theta) / k, math.sin(theta) / k
        sw, sh = source.width / 2, source.height / 2
        data = (c, -s, sw - (x * c - y * s), s, c, sh - (x * s + y * c))
        layer = source.transform(img.size, Image.Transform.AFFINE, data, Image.Resampling.BILINEAR)
        img.paste(layer, (0, 0), layer)
        return
    w, h = max(1, round(w)), max(1, round(h))
    turned = source.resize((w, h), Image.Resampling.BILINEAR).rotate(
        turn, Image.Resampling.BILINEAR, expand=True
    )
    img.paste(turned, (round(x - turned.width / 2), round(y - turned.height / 2)), turned)


# -- skin images ---------------------------------------------------------------------------------

MAX_SKIN_BYTES = 64 * 1024 * 1024
MAX_SKIN_SIDE = 8192  # pixels, either way
MAX_SKIN_PIXELS = 4096 * 4096
MAX_SVG_ELEMENTS = 100_000
MAX_SVG_DEPTH = 100
_TEXT = "text (convert it to paths)"
_FILES = "other files"
# Elements drawn with fonts (which need a GUI application: without one Qt aborts the process)
# or that bring in other files or code. Qt's SVG reader goes by an element's local name,
# whatever its namespace and wherever it is (inside <metadata> too), so these are refused by
# local name, everywhere.
SVG_REFUSED = {
    **dict.fromkeys(("text", "tspan", "textpath", "textarea", "tref", "tbreak"), _TEXT),
    **dict.fromkeys(("altglyph", "altglyphdef", "glyphref"), _TEXT),
    **dict.fromkeys(("font", "font-face", "glyph", "missing-glyph"), "fonts"),
    "foreignobject": "foreign content",
    **dict.fromkeys(("script", "handler", "listener"), "scripts"),
    **dict.fromkeys(("image", "feimage"), "images inside it (use a PNG skin)"),
    **dict.fromkeys(("animation", "video", "audio", "iframe", "prefetch"), _FILES),
}
_warned: set[str] = set()


def _warn_once(path: str, problem: str) -> None:
    """One line on stderr the first time an image is found broken: drawn without it."""
    if path in _warned:
        return
    _warned.add(path)
    print(f"penpuppet: warning: {shown_path(path)}: {problem}: drawn without it", file=sys.stderr)


def load_skin_image(path: str) -> tuple[Image.Image | None, str | None]:
    """A skin's image as RGBA and None, or None and why it cannot be drawn. PNG through
    Pillow, its size checked before a pixel is decoded; SVG through Qt's renderer, with no
    text, no fonts and no other files. Never raises; read once while the file is unchanged."""
    try:
        st = os.stat(path)
    except (OSError, ValueError) as e:
        return None, f"cannot be read: {getattr(e, 'strerror', None) or e}"
    return _load_skin(path, (st.st_mtime_ns, st.st_size, st.st_ino))


@functools.lru_cache(maxsize=64)
def _load_skin(path: str, stamp: tuple[int, int, int]) -> tuple[Image.Image | None, str | None]:
    try:
        raw = read_bytes(path, MAX_SKIN_BYTES)
    except FileProblem as e:
        return None, e.message
    try:
        if path.lower().endswith(".svg"):
            return _svg(raw)
        return _png(raw)
    except Exception as e:  # a decoder can fail in any way on bad bytes
        return None, f"cannot be decoded ({_reason(e)})"


def _size_problem(w: int, h: int) -> str | None:
    if w < 1 or h < 1:
        return f"an image of {w}x{h} pixels: nothing to draw"
    if max(w, h) > MAX_SKIN_SIDE or w * h > MAX_SKIN_PIXELS:
        return (
            f"an image of {w}x{h} pixels: larger than a skin may be "
            f"({MAX_SKIN_SIDE} a side, {MAX_SKIN_PIXELS} pixels)"
        )
    return None


def _png(raw: bytes) -> tuple[Image.Image | None, str | None]:
    if len(raw) < 24 or not raw.startswith(b"\x89PNG\r\n\x1a\n") or raw[12:16] != b"IHDR":
        return None, "not a PNG image"
    w, h = struct.unpack(">II", raw[16:24])  # the header's claim, checked before decoding
    if (why := _size_problem(w, h)) is not None:
        return None, why
    try:
        with Image.open(io.BytesIO(raw), formats=["PNG"]) as im:
            if (why := _size_problem(*im.size)) is not None:
                return None, why
            im.load()
            return im.convert("RGBA"), None
    except Exception as e:  # Pillow raises many kinds on a corrupt file
        return None, f"not a readable PNG image ({_reason(e)})"


def _reason(e: BaseException) -> str:
    text = str(e).splitlines()[0] if str(e) else type(e).__name__
    return text if len(text) <= 120 else text[:120] + "..."


def _brief(text: str) -> str:
    return text if len(text) <= 60 and text.isprintable() else repr(text[:50]) + "..."


class _Refused(Exception):
    pass


@dataclass
class _Open:
    """An SVG element open while the parser reads inside it."""

    ident: str | None
    holds_use: bool  # a <use> is inside it (or it is one)
    tag: str


def svg_problem(raw: bytes) -> str | None:
    """Why an SVG cannot be a skin, or None: not XML, a DOCTYPE (entities), text or fonts
    (which need a GUI application), a reference to anything outside the file, a <use> of
    something holding a <use> (which can multiply without end), too many elements or levels."""
    problems: list[str] = []
    ids_with_use: set[str] = set()
    used: list[str] = []
    stack: list[_Open] = []
    count = 0

    def refuse(why: str) -> NoReturn:
        problems.append(why)
        raise _Refused

    def check_urls(value: str, what: str) -> None:
        for target in re.findall(r"url\(\s*['\"]?([^'\")]*)", value, re.IGNORECASE):
            if not target.strip().startswith("#"):
                refuse(f"{what} refers to another file ({_brief(target)})")
        if "@import" in value.lower():
            refuse(f"{what} imports another file")

    def local(name: str) -> str:
        return name.rsplit(" ", 1)[-1].rsplit(":", 1)[-1].lower()

    def start(name: str, attrs: dict[str, str]) -> None:
        nonlocal count
        count += 1
        if count > MAX_SVG_ELEMENTS:
            refuse(f"more than {MAX_SVG_ELEMENTS} elements")
        if len(stack) >= MAX_SVG_DEPTH:
            refuse(f"elements nested more than {MAX_SVG_DEPTH} deep")
        tag = local(name)
        if tag in SVG_REFUSED:
            refuse(f"<{_brief(tag)}>: a skin cannot hold {SVG_REFUSED[tag]}")
        ident = None
        for key, value in attrs.items():
            attr = local(key)
            if attr == "href":
                if not value.strip().startswith("#"):
                    refuse(f"<{_brief(tag)}> refers to another file ({_brief(value)})")
                if tag == "use":
                    used.append(value.strip()[1:])
            elif attr == "id":
                ident = value
            check_urls(value, f"<{_brief(tag)} {_brief(attr)}>")
        if tag == "use":
            for entry in stack:
                entry.holds_use = True
        stack.append(_Open(ident, tag == "use", tag))

    def end(name: str) -> None:
        closed = stack.pop()
        if closed.holds_use and closed.ident is not None:
            ids_with_use.add(closed.ident)

    def text(data: str) -> None:
        if stack and stack[-1].tag == "style":
            check_urls(data, "<style>")

    def doctype(*_: object) -> NoReturn:
        refuse("a DOCTYPE (entities and external subsets are not read)")

    def instruction(target: str, _data: str) -> NoReturn:
        refuse(f"a processing instruction <?{_brief(target)}?>")

    parser = expat.ParserCreate(namespace_separator=" ")
    parser.SetParamEntityParsing(expat.XML_PARAM_ENTITY_PARSING_NEVER)
    parser.StartElementHandler = start
    parser.EndElementHandler = end
    parser.CharacterDataHandler = text
    parser.StartDoctypeDeclHandler = doctype
    parser.EntityDeclHandler = doctype
    parser.ExternalEntityRefHandler = doctype
    parser.ProcessingInstructionHandler = instruction
    try:
        parser.Parse(raw, True)
    except _Refused:
        return problems[0]
    except expat.ExpatError as e:
        return f"not an SVG image: {expat.errors.messages.get(e.code, 'bad XML')}, line {e.lineno}"
    except (ValueError, RecursionError) as e:
        return f"not an SVG image ({_reason(e)})"
    if count == 0:
        return "not an SVG image"
    for target in used:
        if target in ids_with_use:
            return f"a <use> of #{_brief(target)}, which holds a <use> itself: not drawn"
    return None


def _svg(raw: bytes) -> tuple[Image.Image | None, str | None]:
    if (why := svg_problem(raw)) is not None:
        return None, why
    try:  # Qt draws SVG skins: optional (the gui extra), loaded only for one
        from PySide6.QtCore import QByteArray, Qt
        from PySide6.QtGui import QImage, QPainter
        from PySide6.QtSvg import QSvgRenderer
    except ImportError:
        return None, "SVG skins need PySide6 (penpuppet's gui extra)"
    renderer = QSvgRenderer(QByteArray(raw))
    if not renderer.isValid():
        return None, "not a valid SVG image"
    size = renderer.defaultSize()
    w, h = size.width(), size.height()
    if (why := _size_problem(w, h)) is not None:
        return None, why
    image = QImage(w, h, QImage.Format.Format_RGBA8888)
    image.fill(Qt.GlobalColor.transparent)
    painter = QPainter(image)
    try:
        renderer.render(painter)
    finally:
        painter.end()
    data = bytes(image.constBits())[: image.sizeInBytes()]
    picture = Image.frombuffer("RGBA", (w, h), data, "raw", "RGBA", image.bytesPerLine(), 1)
    return picture.copy(), None


def skin_report(show: Show) -> tuple[list[str], list[str]]:
    """What ``check`` says of a show's skin images: (errors, warnings), each
    ``$.skins[i].image: IMAGE: why``. A broken image is an error (the show still loads, plays
    and exports, without it); a missing one a warning (saving keeps a skin whose image is yet
    to come)."""
    errors, warnings = [], []
    for i, skin in enumerate(show.skins):
        where = f"$.skins[{i}].image: {_brief(skin.image)}"
        path = skin_file(show.folder, skin.image)
        if path is None:
            warnings.append(f"{where}: not there (drawn without it)")
            continue
        image, problem = load_skin_image(str(path))
        if image is None:
            errors.append(f"{where}: {problem}")
    return errors, warnings
