"""``penpuppet gui``: the desktop app, a screenshot of it, or (with no display) the demo."""

from __future__ import annotations

import os
import signal
import socket
import sys
import time
from collections.abc import Mapping
from pathlib import Path

from penpuppet.fileio import write_atomic
from penpuppet.show.recovery import open_show


def display_problem() -> str | None:
    """Why Qt cannot open a window here (None: it can). On Linux the X server or Wayland
    compositor named by the environment is probed first: Qt aborts the process (exit 134) when
    the one it picks does not answer, with nothing a caller could catch."""
    platform = os.environ.get("QT_QPA_PLATFORM", "")
    if platform and not platform.startswith(("xcb", "wayland")):
        return None  # offscreen, vnc, eglfs...: Qt draws without a desktop
    if not sys.platform.startswith(("linux", "freebsd", "openbsd", "netbsd")):
        return None  # macOS, Windows: the desktop is always there
    x, wayland = os.environ.get("DISPLAY", ""), os.environ.get("WAYLAND_DISPLAY", "")
    if not platform.startswith("wayland") and x and x_answers(x):
        return None
    if not platform.startswith("xcb") and wayland and wayland_answers(wayland):
        if not platform:
            os.environ["QT_QPA_PLATFORM"] = "wayland"  # Qt might try the silent X server first
        return None
    named = [
        f"{k} {v} does not answer" for k, v in (("DISPLAY", x), ("WAYLAND_DISPLAY", wayland)) if v
    ]
    return "no display" + (f" ({'; '.join(named)})" if named else "")


def has_display(env: Mapping[str, str] = os.environ) -> bool:
    """Whether the environment ``env`` names somewhere for Qt to draw (not whether it answers:
    ``display_problem`` probes this process's)."""
    platform = env.get("QT_QPA_PLATFORM", "")
    if platform and not platform.startswith(("xcb", "wayland")):
        return True  # offscreen, vnc, eglfs...: Qt draws without a desktop
    return bool(env.get("DISPLAY") or env.get("WAYLAND_DISPLAY"))


def x_answers(display: str, timeout: float = 0.5) -> bool:
    """Whether the X server of ``display`` (``[host]:N[.S]``, or XQuartz's ``/path:N``) takes
    a connection: its local socket, or TCP port 6000+N on another host."""
    host, _, rest = display.rpartition(":")
    number = rest.split(".", 1)[0]
    if not number.isdigit():
        return False
    if host.startswith("/"):
        return _connects(socket.AF_UNIX, host, timeout)
    if host in ("", "unix") or host.endswith("/unix"):
        path = f"/tmp/.X11-unix/X{number}"
        return _connects(socket.AF_UNIX, "\0" + path, timeout) or _connects(
            socket.AF_UNIX, path, timeout
        )
    return _connects(socket.AF_INET, (host, 6000 + int(number)), timeout)


def wayland_answers(name: str, timeout: float = 0.5) -> bool:
    """Whether the Wayland compositor's socket (a path, or a name in $XDG_RUNTIME_DIR) takes a
    connection."""
    path = (
        name if name.startswith("/") else os.path.join(os.environ.get("XDG_RUNTIME_DIR", ""), name)
    )
    return _connects(socket.AF_UNIX, path, timeout)


def _connects(family: int, address: str | tuple[str, int], timeout: float) -> bool:
    try:
        with socket.socket(family, socket.SOCK_STREAM) as s:
            s.settimeout(timeout)
            s.connect(address)
    except (OSError, ValueError):
        return False
    return True


def run(
    show_spec: str | None,
    output: str = "sim",
    screenshot: str | None = None,
    size: tuple[int, int] = (1280, 800),
    started: float | None = None,
    audio_device: str = "default",
) -> int:
    """Opens the app on a show (a file, a bundled name, or None for a new character), its
    audio on ``audio_device``. With ``screenshot``, renders the window offscreen to that PNG
    (silent: the null device) and exits."""
    if screenshot is not None:
        os.environ["QT_QPA_PLATFORM"] = "offscreen"
    try:  # PySide6 is optional (penpuppet[gui]): imported only when the app runs
        from PySide6.QtWidgets import QApplication
    except ImportError:
        print("penpuppet: the app needs PySide6 (pip install 'penpuppet[gui]')", file=sys.stderr)
        return 1
    from penpuppet.gui.window import make_window  # Qt: once PySide6 is known to be there

    show, path, opened = None, None, None
    if show_spec is not None:
        opened = open_show(show_spec)
        show = opened.show
        if Path(show_spec).exists():
            path = Path(show_spec)
    app = QApplication.instance() or QApplication([sys.argv[0]])
    window = make_window(show, output, path, "null" if screenshot else audio_device)
    window.resize(*size)
    window.show()
    if screenshot is None:
        if opened is not None and opened.pending is not None and path is not None:
            recovered = window._offer_journal(path, opened.show, opened.pending)
            if recovered is None:  # Cancel: the show is not opened
                window.new_character()
            elif recovered is not opened.show:
                window.load(recovered, path)
            if window.journal_note:
                window.say(window.journal_note)  # after what loading says
        window.offer_recovery()  # what a crash left in the recovery folder
    if output:
        window.puppet.connect_output(wait_in_draw=True)  # the puppet mirrors the show
    if screenshot is not None:
        app.processEvents()
        image = window.grab().toImage()
        from PySide6.QtCore import QBuffer, QIODevice  # (optional, as above)

        buffer = QBuffer()
        buffer.open(QIODevice.OpenModeFlag.WriteOnly)
        image.save(buffer, "PNG")  # type: ignore[call-overload]  # PySide6's stub lacks QIODevice
        write_atomic(screenshot, bytes(buffer.data().data()))
        if started is not None:
            print(
                f"first frame after {1000 * (time.perf_counter() - started):.0f} ms",
                file=sys.stderr,
            )
        window.close()
        return 0
    return exec_until_signalled(app, window)


def exec_until_signalled(app, window) -> int:
    """Runs the app; Ctrl-C, SIGTERM and SIGHUP close the window as its close button does (a
    take being recorded is kept, the puppet goes to its safe state) but without asking about
    unsaved work (it stays in the recovery folder, offered on the next start) and end the
    process with 130. A Python handler raising in the middle of a Qt slot would only print a
    traceback."""
    caught: list[int] = []

    def stop(signum: int, frame: object) -> None:
        caught.append(signum)
        window.quit_without_asking = True  # no dialog: the recovery copy is kept instead
        window.close()
        app.quit()

    for sig in (signal.SIGINT, signal.SIGTERM, signal.SIGHUP):
        signal.signal(sig, stop)
    code = app.exec()  # the window's frame timer gives Python a turn every 16 ms
    return 130 if caught else code
