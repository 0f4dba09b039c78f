"""The status of a running loop on stderr, made in this one place for every output: one live
line, rewritten in place on a terminal (once a second otherwise), and the lines at the end.

Both say the same things the same way whatever the output (its ``Figures``): the frames
that went to it, their rate, the 99th percentile of their period error, a few channels in
degrees (rig units for the root's place), the device's own readings, and every fault. The live
line fits the terminal's width (80 columns where it is not known); what does not fit is left
off from the end, faults last. The end lines wrap at a terminal's width instead: nothing is
left off (in a log the end is one line, to be read whole).
"""

from __future__ import annotations

import os
import sys
import textwrap
import time
from collections.abc import Callable, Sequence
from typing import TextIO

from penpuppet.puppet.figures import Figures, Value

Clock = Callable[[], float]
Sleep = Callable[[float], None]

WIDTH = 80  # a terminal's width where none is known (a log, a pipe)
GAP = "  "  # between the parts of a live line


def terminal_width(stream: TextIO) -> int:
    """The columns of the terminal ``stream`` writes to ($COLUMNS first, as a user may set it),
    80 where it has none."""
    given = os.environ.get("COLUMNS", "")
    if given.isdigit() and int(given) > 0:
        return max(20, int(given))
    try:
        columns = os.get_terminal_size(stream.fileno()).columns
    except (AttributeError, OSError, ValueError):  # not a terminal, or no file behind it
        return WIDTH
    return max(20, columns) if columns > 0 else WIDTH  # 0: a terminal that does not say


def shown(v: Value, decimals: int = 1) -> str:
    """``hand_l +36.6°``, ``root_x +12.0``; never ``-0.0`` (nor ``-0``)."""
    value = round(v.value, decimals) + 0.0  # + 0.0: -0.0 becomes 0.0
    return f"{v.drive} {value:+.{decimals}f}{'°' if v.degrees else ''}"


def timing(r: Figures, decimals: int = 2) -> str:
    """``feetech 194 frames 100 Hz p99 0.41 ms``: what every output's line starts with."""
    state = "" if r.state == "running" else f" ({r.state})"
    return (
        f"{r.name}{state} {r.frames} frames {r.rate_hz:.0f} Hz "
        f"p99 {r.period_error_p99_ms:.{decimals}f} ms"
    )


def live_line(head: str, r: Figures, width: int = WIDTH, extra: Sequence[str] = ()) -> str:
    """``head`` (the loop's own: where in the show) and the output's figures in ``width - 1``
    columns (a terminal's last column would wrap): the faults right after the timing (cut
    short if they must be: a fault always shows), else as many channels as fit (in whole
    degrees: a glance), then the loop's ``extra`` parts and the device's readings where they
    fit."""
    room = width - 1
    line = f"{head}{GAP}{timing(r, 1)}"
    if len(line) > room:  # a narrow terminal: the start, as much as fits
        return line[:room]
    if r.faults:
        line = f"{line}{GAP}{'; '.join(r.faults)}"
        return line if len(line) <= room else line[: room - 1] + "…"
    sep = GAP  # the channels close together, as one part
    for v in r.values:
        part = shown(v, 0)
        if len(line) + len(sep) + len(part) > room:
            break
        line, sep = f"{line}{sep}{part}", " "
    for part in (*extra, *r.readings):  # each where it fits
        if len(line) + len(GAP) + len(part) <= room:
            line = f"{line}{GAP}{part}"
    return line


def final_lines(head: str, r: Figures, width: int | None = WIDTH) -> list[str]:
    """``head`` (what the loop did) and everything the output reports, wrapped at ``width``
    between its parts (inside one only where it is longer than a line): ``walk: played to
    3.00 s; pca9685 150 frames at 49.9 Hz, p99 period error 0.41 ms, 12 channels, no
    faults``."""
    parts = [
        f"{head}; {r.name} {r.frames} frames at {r.rate_hz:.1f} Hz",
        f"p99 period error {r.period_error_p99_ms:.2f} ms",
        f"{r.channels} channels",
        *r.readings,
        *(r.faults or ("no faults",)),
    ]
    if width is None:  # not a terminal: one line, to be read whole (grep, a log)
        return [", ".join(parts)]
    room = width - 1
    lines = wrap(parts[0], room, "")
    for part in parts[1:]:
        if len(lines[-1]) + 2 + len(part) + 1 <= room:
            lines[-1] += f", {part}"
            continue
        lines[-1] += ","
        # a part longer than a line (a fault's story) is the one broken, between its words
        lines += wrap(part, room - 1, "  ")
    return lines


def wrap(text: str, width: int, indent: str) -> list[str]:
    """``text`` in lines of ``width`` between its words (a path or a word longer stays whole),
    the first after ``indent``, the others after two spaces."""
    return textwrap.wrap(
        text,
        width,
        initial_indent=indent,
        subsequent_indent="  ",
        break_long_words=False,
        break_on_hyphens=False,
    )


def describe(r: Figures) -> str:
    """The figures as one line with no width to fit (the app's puppet panel breaks it)."""
    parts = [f"{r.channels} channels", *(shown(v) for v in r.values), *r.readings]
    return ", ".join([timing(r), *parts, *(r.faults or ("no faults",))])


class StatusLine:
    def __init__(
        self, stream: TextIO | None = None, clock: Clock = time.monotonic, width: int | None = None
    ) -> None:
        """``width``: the columns to fit (default: the terminal's, where the stream is one)."""
        self.stream: TextIO | None = stream or sys.stderr
        self.live = self.stream.isatty()
        self._width = width
        self._clock = clock
        self._last = -1e9

    @property
    def end_width(self) -> int | None:
        """The width the end lines wrap at: a terminal's; None (not wrapped) in a log."""
        return self.width if self.live else None

    @property
    def width(self) -> int:
        """Asked each time: a terminal may be resized while a show plays."""
        if self._width:
            return self._width
        return terminal_width(self.stream) if self.live and self.stream else WIDTH

    def due(self) -> bool:
        """Whether a line would be shown now (so callers build it only then)."""
        return self._clock() - self._last >= (0.05 if self.live else 1.0)

    def update(self, text: str, force: bool = False) -> None:
        if not (force or self.due()):
            return
        width = self.width - 1  # a line filling the last column wraps: it is not rewritten
        if self.live:
            self._write("\r" + text[:width].ljust(width))
        else:
            self._write(text[:width] + "\n")
        self._last = self._clock()

    def say(self, text: str) -> None:
        """A line that stays (``penpuppet: ...``, as a command's messages start), above the
        live one, which the next update writes again."""
        if self.live:
            self._write("\r" + " " * (self.width - 1) + "\r")
        self._write(f"penpuppet: {text}\n")
        self._last = -1e9  # the live line again at once

    def done(self, lines: list[str]) -> None:
        if self.live:
            self._write("\r" + " " * (self.width - 1) + "\r")
        self._write("".join(line + "\n" for line in lines))

    def _write(self, text: str) -> None:
        """A status that cannot be shown (stderr full or gone) is given up, never the take."""
        if self.stream is None:
            return
        try:
            try:
                self.stream.write(text)
            except UnicodeEncodeError:  # a terminal without the degree sign
                self.stream.write(text.replace("°", "d").replace("…", "~"))
            self.stream.flush()
        except (OSError, ValueError):
            self.stream = None
