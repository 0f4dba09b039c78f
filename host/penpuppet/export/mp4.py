"""H.264 MP4 through ffmpeg (the video extra's, or the system's), fed frames on a pipe; a show's
audio, mixed as it plays (offsets, gains, mutes), goes in as AAC from a temporary WAV file."""

from __future__ import annotations

import contextlib
import os
import re
import shutil
import subprocess
import tempfile
from collections.abc import Iterator

from penpuppet.export.framing import (
    Progress,
    check_frames,
    frame_count,
    frames,
)
from penpuppet.fileio import (
    FileProblem,
    atomic_output,
)
from penpuppet.show.audio import program
from penpuppet.show.model import Show
from penpuppet.sound.mix import Program, write_program


def ffmpeg_path() -> str:
    found = shutil.which("ffmpeg")
    if found:
        return found
    try:
        import imageio_ffmpeg  # optional (the video extra): only where no system ffmpeg
    except ImportError:
        raise RuntimeError(
            "MP4 export needs ffmpeg: install penpuppet's video extra "
            "(pip install 'penpuppet[video]') or Debian's ffmpeg package"
        ) from None
    return imageio_ffmpeg.get_ffmpeg_exe()


def export_mp4(
    show: Show,
    path: str | os.PathLike[str],
    fps: float = 25.0,
    size: tuple[int, int] = (640, 360),
    progress: Progress | None = None,
    skeleton: bool = True,
) -> int:
    width, height = size[0] // 2 * 2, size[1] // 2 * 2  # H.264 wants even sizes
    total = frame_count(show, fps)
    check_frames(show, fps, total)
    mix = program(show)  # a track that cannot be played is said before any frame is drawn
    count = 0
    rendered = frames(show, fps, (width, height), progress, yuv=True, skeleton=skeleton)
    with (
        _audio_file(mix, total / fps) as sound,
        atomic_output(path, ".mp4", writer="an mp4 export") as tmp,
    ):
        audio = ["-an"] if sound is None else ["-i", sound, "-map", "0:v", "-map", "1:a"]
        codec = [] if sound is None else ["-c:a", "aac", "-b:a", "192k"]
        cmd = [
            ffmpeg_path(),
            "-y",
            "-loglevel",
            "error",
            "-f",
            "rawvideo",
            "-pix_fmt",
            "yuv420p",  # converted from RGB as we draw: ffmpeg's own pass cost a third
            "-s",
            f"{width}x{height}",
            "-r",
            f"{fps:g}",
            "-i",
            "-",
            *audio,
            "-c:v",
            "libx264",
            "-pix_fmt",
            "yuv420p",
            "-preset",
            "veryfast",
            *codec,
            "-f",
            "mp4",
            str(tmp),
        ]
        proc = subprocess.Popen(cmd, stdin=subprocess.PIPE, stderr=subprocess.PIPE)
        try:
            assert proc.stdin is not None
            for data in rendered.raw():
                proc.stdin.write(data)
                count += 1
            proc.stdin.close()
            err = proc.stderr.read().decode(errors="replace") if proc.stderr else ""
            if proc.wait() != 0:
                raise FileProblem(
                    path, None, f"ffmpeg failed: {ffmpeg_reason(err) or proc.returncode}"
                )
        except BrokenPipeError:
            err = proc.stderr.read().decode(errors="replace") if proc.stderr else ""
            proc.wait()
            why = ffmpeg_reason(err) or "it stopped"
            raise FileProblem(path, None, f"ffmpeg failed: {why}") from None
        finally:
            if proc.poll() is None:
                proc.kill()
                proc.wait()
    return count


@contextlib.contextmanager
def _audio_file(mix: Program | None, seconds: float) -> Iterator[str | None]:
    """The show's mix, as long as the video, in a temporary WAV file (None for no audio)."""
    if mix is None:
        yield None
        return
    fd, name = tempfile.mkstemp(prefix="penpuppet-audio-", suffix=".wav")
    os.close(fd)
    try:
        write_program(mix, name, seconds)
        yield name
    finally:
        with contextlib.suppress(OSError):
            os.unlink(name)


_FFMPEG_SOURCE = re.compile(r"^\[[^\]]* @ 0x[0-9a-f]+\]\s*")  # "[out#0/mp4 @ 0x55d0c1] "
_FFMPEG_NOISE = ("conversion failed!", "exiting normally")  # a summary, never the reason


def ffmpeg_reason(stderr: str) -> str:
    """The last meaningful line of ffmpeg's standard error, without the "[muxer @ 0x...]"
    it starts with ("" if there is none): one line, what a message shows."""
    for line in reversed(stderr.splitlines()):
        text = _FFMPEG_SOURCE.sub("", line.strip()).strip()
        if text and not text.lower().startswith(_FFMPEG_NOISE):
            return text[:300]
    return ""
