"""The app's colours, in one place, as ``#rrggbb`` strings, and its smallest window (Qt-free:
any part may read them, the command line too).

A calm design: neutral greys for the frame and for hints, a semantic red for errors and for
STOP only, and the paper's colours (pink: the block under the pen, blue: a bound block and
the root, black: the candidate blocks) kept as accents and outlines rather than floods.
``sheet`` is the application's style sheet built from them.
"""

from __future__ import annotations

WINDOW_MIN = (1024, 640)  # the smallest window at which nothing overlaps (tests/gui)

# -- text ----------------------------------------------------------------------------------------
TEXT = "#2b2f36"  # ordinary text
HINT = "#5f6673"  # hints and help: neutral, never red
ERROR = "#c62828"  # something is wrong: the only red text
OK = "#2e7d32"  # connected, saved

# -- surfaces ------------------------------------------------------------------------------------
PAPER = "#ffffff"  # the canvas and the panel's ground
FRAME = "#f4f5f7"  # the window around them
LINE = "#d5d9e0"  # separators, block edges

# -- the paper's colours (Fig. 7, 8) --------------------------------------------------------------
PINK = "#ff96be"  # the current block: under the pen
BLUE = "#3b6fd8"  # a bound block's edge, the root
BLUE_TINT = "#dde7fb"  # a bound block's fill: blue as a tint, not a flood
BLACK = "#1e1e22"  # a candidate block's edge
FREE = "#eef0f3"  # a free block
PEN_DOT = "#d81b60"  # the pen's point on the panel

# -- layers: each layer's row and clips in its colour (a show may name one: "#rrggbb") ----------
LAYER_COLOURS = (
    ("blue", "#3b6fd8"),
    ("orange", "#e07b39"),
    ("green", "#2f9e6a"),
    ("pink", "#c94f8a"),
    ("purple", "#8460c8"),
    ("ochre", "#b8922a"),
    ("teal", "#27909a"),
    ("grey", "#737b88"),
)


def layer_colour(colour: str | None, place: int) -> str:
    """A layer's colour: its own, else the palette's by its place in the list."""
    return colour or LAYER_COLOURS[place % len(LAYER_COLOURS)][1]


def tint(colour: str, amount: float) -> str:
    """``colour`` mixed with white (``amount`` 0: itself, 1: white): a clip's fill."""
    rgb = [int(colour[i : i + 2], 16) for i in (1, 3, 5)]
    return "#" + "".join(f"{round(c + (255 - c) * amount):02x}" for c in rgb)


# -- STOP ----------------------------------------------------------------------------------------
STOP = "#c62828"
STOP_PRESSED = "#8e1c1c"
STOP_OFF = "#eceef1"  # disabled: nothing to stop, so no red flood
STOP_OFF_TEXT = "#b58f8f"


def sheet() -> str:
    """The application's style sheet: the frame, hints, tooltips and STOP."""
    return f"""
QMainWindow, QDialog {{ background: {FRAME}; }}
QStatusBar {{ color: {HINT}; }}
QToolTip {{ color: {TEXT}; background: {PAPER}; border: 1px solid {LINE}; padding: 3px; }}
QToolBar {{ border: none; border-bottom: 1px solid {LINE}; spacing: 2px; }}
QLabel#hint {{ color: {HINT}; }}
QTableWidget {{ selection-background-color: {BLUE_TINT}; selection-color: {TEXT}; }}
QLabel#error {{ color: {ERROR}; }}
QPushButton#stop {{
    background: {STOP}; color: white; border: none; border-radius: 6px; padding: 4px 12px;
}}
QPushButton#stop:pressed {{ background: {STOP_PRESSED}; }}
QPushButton#stop:disabled {{
    background: {STOP_OFF}; color: {STOP_OFF_TEXT}; border: 1px solid {LINE};
}}
"""
