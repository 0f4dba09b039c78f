"""The direct HID pen source for the app: a tablet read through hidapi (the same reader as
``penpuppet live --pen hid``), on a thread of its own, its samples mapped onto the control
panel by the show's pen settings and the One Euro filter, queued for the window's frame timer.
For a tablet the desktop does not deliver as Qt tablet events, or to skip the desktop's own
pen smoothing and mapping."""

from __future__ import annotations

import queue
import threading
from typing import Any

from penpuppet.pen import source
from penpuppet.pen.hid.device import Tablet
from penpuppet.pen.trace import PanelSample


class HidPen:
    def __init__(
        self,
        settings: source.PenSettings | None,
        panel_aspect: float,
        path: str | None = None,
        backend: Any = None,
    ) -> None:
        self.samples: queue.SimpleQueue[PanelSample] = queue.SimpleQueue()
        self.messages: queue.SimpleQueue[str] = queue.SimpleQueue()
        self.tablet = Tablet(path, backend=backend, status=self.messages.put)
        self.settings, self.panel_aspect = settings, panel_aspect
        self._running = False
        self._thread: threading.Thread | None = None

    def start(self) -> str:
        """Opens the tablet (raising TabletError with what is wrong) and starts reading;
        returns the tablet's name."""
        self.tablet.open()
        assert self.tablet.decoder is not None  # open() sets it
        mapping = source.mapping_from(
            self.settings, source.tablet_aspect(self.tablet.decoder), self.panel_aspect
        )
        pen_filter = source.filter_from(self.settings)
        self._running = True

        def run() -> None:
            try:
                raw = self.tablet.samples(running=lambda: self._running)
                for sample in source.to_panel(raw, mapping, pen_filter):
                    self.samples.put(sample)
            except Exception as e:  # the window says it; the mouse and Qt's pen go on working
                self.messages.put(f"the tablet reader stopped: {e}")
            finally:
                self.tablet.close()

        self._thread = threading.Thread(target=run, name="hid pen", daemon=True)
        self._thread.start()
        return self.tablet.info.get("product_string") or "the tablet"

    def stop(self) -> None:
        self._running = False
        if self._thread is not None:
            self._thread.join(timeout=1.0)
            self._thread = None

    def drain(self) -> list[PanelSample]:
        out = []
        while True:
            try:
                out.append(self.samples.get_nowait())
            except queue.Empty:
                return out
