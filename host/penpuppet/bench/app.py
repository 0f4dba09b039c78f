"""Start-up and app figures: ``penpuppet --version`` from process start to exit, and the
desktop app offscreen (a whole window's redraw, a fresh process's first frame, a long track's
waveform drawn on the timeline)."""

from __future__ import annotations

import os
import subprocess
import sys
import tempfile
import time

import numpy as np

from penpuppet.bench.timing import Figures, median_ms, time_each
from penpuppet.show.files import load_show


def bench_cli(quick: bool = False) -> Figures:
    """Process start to exit for ``penpuppet --version`` (target 300 ms)."""
    command = [sys.executable, "-m", "penpuppet", "--version"]
    calls = [(command,)] * (3 if quick else 10)
    times = time_each(subprocess.run, calls, check=True, capture_output=True)
    return {"cli_start_ms": round(median_ms(times), 1)}


def bench_gui(quick: bool = False) -> Figures:
    """The app offscreen. ``gui_frame_ms``: the median time to redraw the whole window at
    1280x800 on the bundled walk while it plays (each frame at a new time). ``gui_hover_pose_ms``:
    the pointer moved over the control panel onto another block, to the canvas and the panel
    redrawn with that block's pose previewed (posing). ``gui_start_ms``: from starting
    ``penpuppet gui walk --screenshot`` to its first frame, a fresh process."""
    os.environ.setdefault("QT_QPA_PLATFORM", "offscreen")
    try:  # optional (the gui extra)
        from PySide6.QtCore import QEvent, QPointF, Qt
        from PySide6.QtGui import QMouseEvent
        from PySide6.QtWidgets import QApplication
    except ImportError:
        return {"gui_frame_ms": None, "gui_hover_pose_ms": None, "gui_start_ms": None}
    from penpuppet.gui.window import make_window  # needs PySide6, imported just above

    app = QApplication.instance() or QApplication([])
    window = make_window(load_show("walk"))
    window.resize(1280, 800)
    window.show()
    app.processEvents()
    window.set_mode("perform")
    times = []
    count = 30 if quick else 200
    for i in range(count):
        window.session.seek(4.0 * i / count)
        t0 = time.perf_counter()
        window.repaint()
        times.append(time.perf_counter() - t0)
    window.set_mode("pose")
    panel, canvas = window.panel, window.canvas
    blocks = [k.block for k in window.session.key_set.keys]
    free = next(
        (c, r)
        for r in range(window.session.key_set.rows)
        for c in range(window.session.key_set.cols)
        if (c, r) not in blocks
    )
    hovers = []
    for i in range(count):
        at: QPointF = panel.block_centre(blocks[i % len(blocks)] if i % 2 else free)
        move = QMouseEvent(
            QEvent.Type.MouseMove,
            at,
            panel.mapToGlobal(at),
            Qt.MouseButton.NoButton,
            Qt.MouseButton.NoButton,
            Qt.KeyboardModifier.NoModifier,
        )
        t0 = time.perf_counter()
        QApplication.sendEvent(panel, move)
        canvas.repaint()
        panel.repaint()
        hovers.append(time.perf_counter() - t0)
    window.close()
    starts = []
    folder = tempfile.mkdtemp()
    for _ in range(1 if quick else 3):
        t0 = time.perf_counter()
        proc = subprocess.Popen(
            [
                sys.executable,
                "-m",
                "penpuppet",
                "gui",
                "walk",
                "--screenshot",
                os.path.join(folder, "start.png"),
            ],
            stderr=subprocess.PIPE,
            text=True,
        )
        assert proc.stderr is not None  # stderr=PIPE
        for line in proc.stderr:
            if line.startswith("first frame after"):
                starts.append(time.perf_counter() - t0)
                break
        proc.wait()
    return {
        "gui_frame_ms": round(1000 * float(np.median(times)), 2),
        "gui_hover_pose_ms": round(1000 * float(np.median(hovers)), 2),
        "gui_start_ms": round(1000 * min(starts), 1) if starts else None,
    }


def bench_waveform(quick: bool = False) -> Figures:
    """``waveform_draw_ms``: the median time to draw a 10-minute 48 kHz track's waveform (1
    minute quick) at full width, 1920 pixel columns of the timeline's audio row, from its peak
    pyramid (built once, as the app keeps it; target at most 16, a frame at 60 Hz)."""
    os.environ.setdefault("QT_QPA_PLATFORM", "offscreen")
    try:  # optional (the gui extra)
        from PySide6.QtCore import QRectF
        from PySide6.QtGui import QImage, QPainter
        from PySide6.QtWidgets import QApplication
    except ImportError:
        return {"waveform_draw_ms": None}
    from penpuppet.gui.waveform import draw_waveform  # needs PySide6, imported just above
    from penpuppet.sound.peaks import Peaks
    from penpuppet.sound.read import Sound

    app = QApplication.instance() or QApplication([])
    assert app is not None
    rate, seconds = 48_000, 60 if quick else 600
    rng = np.random.default_rng(5)
    t = np.arange(rate * seconds, dtype=np.float32) / rate
    loud = 0.5 + 0.5 * np.sin(2 * np.pi * t / 7.0)  # phrases swelling and fading
    voice = (loud * rng.uniform(-0.6, 0.6, t.size)).astype(np.float32)[:, None]
    peaks = Peaks.of(Sound(voice, rate))
    del voice, t, loud
    image = QImage(1920, 60, QImage.Format.Format_ARGB32_Premultiplied)
    rect = QRectF(0, 2, 1920, 56)

    def draw() -> None:
        image.fill(0xFFFCFCFD)
        painter = QPainter(image)
        draw_waveform(painter, rect, peaks, 0.0, float(seconds))
        painter.end()

    times = time_each(draw, [()] * (10 if quick else 50))
    return {"waveform_draw_ms": round(median_ms(times), 2)}
