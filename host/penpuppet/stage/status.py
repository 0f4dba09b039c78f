"""The one-line status of a running loop on stderr: rewritten in place on a terminal (fitting
its width), once a second otherwise."""

from __future__ import annotations

import shutil
import sys
import time
from collections.abc import Callable
from typing import TextIO

Clock = Callable[[], float]
Sleep = Callable[[float], None]


class StatusLine:
    def __init__(self, stream: TextIO | None = None, clock: Clock = time.monotonic) -> None:
        self.stream: TextIO | None = stream or sys.stderr
        self.live = self.stream.isatty()
        self._clock = clock
        self._last = -1e9

    def due(self) -> bool:
        """Whether a line would be shown now (so callers build it only then)."""
        return self._clock() - self._last >= (0.05 if self.live else 1.0)

    def update(self, text: str, force: bool = False) -> None:
        if not (force or self.due()):
            return
        if self.live:  # one line that fits the terminal: a wrapped line is not rewritten
            width = max(20, shutil.get_terminal_size((100, 24)).columns - 1)
            self._write("\r" + text[:width].ljust(width))
        else:
            self._write(text + "\n")
        self._last = self._clock()

    def done(self, text: str) -> None:
        if self.live:
            width = max(20, shutil.get_terminal_size((100, 24)).columns - 1)
            self._write("\r" + " " * width + "\r" + text + "\n")
        else:
            self._write(text + "\n")

    def _write(self, text: str) -> None:
        """A status that cannot be shown (stderr full or gone) is given up, never the take."""
        if self.stream is None:
            return
        try:
            self.stream.write(text)
            self.stream.flush()
        except (OSError, ValueError):
            self.stream = None
