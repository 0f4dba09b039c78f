"""A voice read for analysis: any file soundfile reads (WAV, FLAC, OGG, MP3), as 16 kHz mono.

The loudness jaw (``jaw.py``) and lip sync (``lipsync.py``) both start here: pocketsphinx and
webrtcvad take 16 kHz mono 16-bit samples. Audio tracks in a show are read and checked by
``files.py``; ``read_voice`` is kept in one function so that the two readers can become one.
"""

from __future__ import annotations

import importlib
import io
import os
from types import ModuleType

import numpy as np

from penpuppet.fileio import FileProblem
from penpuppet.fileio.read import read_bytes, shown_path

RATE = 16000  # samples a second: what pocketsphinx's model and webrtcvad take
MAX_SECONDS = 3600.0  # a voice line longer than an hour is not a line


class AudioError(ValueError):
    """An audio file that cannot be analysed; the message names the file and says why."""


def sound_module(name: str) -> ModuleType:
    """One of the sound extra's libraries, imported when first needed (each is heavy, and only
    sound needs them); AudioError saying what to install when it is missing."""
    try:
        return importlib.import_module(name)
    except ImportError:
        raise AudioError(
            f"{name} is missing: install penpuppet's sound extra (pip install 'penpuppet[sound]')"
        ) from None


def read_voice(path: str | os.PathLike[str]) -> np.ndarray:
    """The file's sound as int16 samples at RATE, its channels mixed to one. Raises AudioError
    (one line: the file and the reason) for anything that is not readable audio."""
    soundfile = sound_module("soundfile")
    shown = shown_path(path)
    try:
        raw = read_bytes(path)
    except FileProblem as e:
        raise AudioError(str(e)) from None
    try:
        data, rate = soundfile.read(io.BytesIO(raw), dtype="float32", always_2d=True)
    except (soundfile.LibsndfileError, RuntimeError, TypeError, ValueError) as e:
        reason = str(e).split(":")[-1].strip() or "unreadable"
        raise AudioError(f"{shown}: not an audio file soundfile reads ({reason})") from None
    if data.size == 0:
        raise AudioError(f"{shown}: holds no sound (0 samples)")
    if data.shape[0] / rate > MAX_SECONDS:
        raise AudioError(
            f"{shown}: {data.shape[0] / rate:.0f} s long: longer than the {MAX_SECONDS:.0f} s "
            "a voice line may be"
        )
    mono = data.mean(axis=1) if data.shape[1] > 1 else data[:, 0]
    if not np.all(np.isfinite(mono)):
        raise AudioError(f"{shown}: holds samples that are not numbers")
    return resample(np.clip(mono, -1.0, 1.0), int(rate))


def resample(mono: np.ndarray, rate: int) -> np.ndarray:
    """Float samples in -1..1 at ``rate`` as int16 at RATE (miniaudio's low-passed resampler)."""
    miniaudio = sound_module("miniaudio")
    pcm = np.round(mono * 32767.0).astype("<i2")
    if rate == RATE:
        return pcm.astype(np.int16)
    out = miniaudio.convert_frames(
        miniaudio.SampleFormat.SIGNED16,
        1,
        rate,
        pcm.tobytes(),
        miniaudio.SampleFormat.SIGNED16,
        1,
        RATE,
    )
    return np.frombuffer(bytes(out), dtype="<i2").astype(np.int16)
