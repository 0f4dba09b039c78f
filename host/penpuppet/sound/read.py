"""Audio files read and checked: WAV, FLAC and OGG through soundfile (its wheel bundles
libsndfile), MP3 through miniaudio's decoder (dr_mp3: quiet, where libsndfile's mpg123 prints
warnings of its own). A file that cannot be played whole is refused in one line saying what is
wrong with it (``AudioError``): missing, not audio, of a kind we do not read, damaged, or cut
short (fewer frames than its header says)."""

from __future__ import annotations

import os
import struct
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from penpuppet.fileio import MAX_FILE_BYTES, FileProblem

KINDS = (".wav", ".flac", ".ogg", ".mp3")
MIN_RATE, MAX_RATE = 4_000, 384_000
MAX_CHANNELS = 8
PLAY_RATE = 48_000  # the highest rate a show's mix plays at (sound.mix)
# samples decoded, and samples a track becomes in the mix (at most two channels at PLAY_RATE):
# 1 GiB of float32 each, 46 minutes of 48 kHz stereo
MAX_SAMPLES = 1 << 28


class AudioError(FileProblem):
    """An audio file that cannot be played: which file, and why (one line)."""


@dataclass(frozen=True)
class Sound:
    """Decoded audio: ``samples`` float32, one row a frame, one column a channel."""

    samples: np.ndarray
    rate: int

    @property
    def frames(self) -> int:
        return int(self.samples.shape[0])

    @property
    def channels(self) -> int:
        return int(self.samples.shape[1])

    @property
    def duration(self) -> float:
        return self.frames / self.rate


def sound_extra_missing(name: str) -> AudioError:
    return AudioError(
        name, None, "reading audio needs penpuppet's sound extra (pip install 'penpuppet[sound]')"
    )


def read_sound(path: str | os.PathLike[str]) -> Sound:
    """The whole of an audio file, decoded; ``AudioError`` if it cannot be played whole."""
    name = os.fspath(path)
    p = Path(name)
    kind = p.suffix.lower()
    if kind not in KINDS:
        raise AudioError(name, None, f"not an audio file penpuppet reads ({', '.join(KINDS)})")
    try:
        if not p.is_file():
            why = "no such file" if not p.exists() else "not a regular file"
            raise AudioError(name, None, why)
        size = p.stat().st_size
        if size == 0:
            raise AudioError(name, None, "an empty file, not audio")
        if size > MAX_FILE_BYTES:
            raise AudioError(name, None, f"{size} bytes: larger than a file may be")
    except OSError as e:
        raise AudioError(name, None, e.strerror or str(e)) from None
    sound = _read_mp3(name) if kind == ".mp3" else _read_sndfile(name, kind)
    if sound.frames == 0:
        raise AudioError(name, None, "holds no sound (no frames)")
    if not np.isfinite(sound.samples).all():
        raise AudioError(name, None, "damaged: samples that are not numbers")
    return sound


def _read_sndfile(name: str, kind: str) -> Sound:
    try:
        import soundfile  # the sound extra: libsndfile, loaded only to read audio
    except ImportError:
        raise sound_extra_missing(name) from None
    try:
        with soundfile.SoundFile(name) as f:
            declared, rate = f.frames, f.samplerate
            _check_size(name, declared, f.channels, rate)
            samples = f.read(dtype="float32", always_2d=True)
    except soundfile.LibsndfileError as e:
        raise AudioError(name, None, _libsndfile_reason(e, kind)) from None
    except (RuntimeError, MemoryError) as e:
        raise AudioError(name, None, f"cannot be decoded: {e}") from None
    if samples.shape[0] < declared:
        raise AudioError(
            name, None, f"cut short: {samples.shape[0]} of the {declared} frames it declares"
        )
    if kind == ".wav" and (short := _wav_cut_short(name)) is not None:
        raise AudioError(name, None, short)
    return Sound(np.ascontiguousarray(samples), int(rate))


def _check_size(name: str, frames: int, channels: int, rate: int) -> None:
    """Refuse, before decoding, audio penpuppet does not play or that would not fit."""
    if not (1 <= channels <= MAX_CHANNELS and MIN_RATE <= rate <= MAX_RATE):
        raise AudioError(
            name,
            None,
            f"{channels} channels at {rate} Hz: penpuppet plays 1 to {MAX_CHANNELS} channels at "
            f"{MIN_RATE} to {MAX_RATE} Hz",
        )
    mixed = frames / rate * min(rate, PLAY_RATE) * min(channels, 2)
    if frames * channels > MAX_SAMPLES or mixed > MAX_SAMPLES:
        raise AudioError(
            name, None, f"{frames / rate:.0f} s of {channels} channels: too long to play whole"
        )


def _libsndfile_reason(e: Exception, kind: str) -> str:
    text = str(getattr(e, "error_string", "") or e).strip().rstrip(".")
    low = text.lower()
    if "not recognised" in low or "unknown format" in low:
        return f"not a {kind[1:].upper()} file (not audio libsndfile knows)"
    if "malformed" in low or "lost sync" in low or "error" in low:
        return f"damaged or cut short ({text[:1].lower() + text[1:]})"
    return f"cannot be decoded ({text})"


def _wav_cut_short(name: str) -> str | None:
    """Why a WAV file is shorter than its data chunk says, or None: libsndfile reads what is
    there and says nothing, so a copy cut off mid-way would play as a shorter file."""
    try:
        with open(name, "rb") as f:
            head = f.read(12)
            if len(head) < 12 or head[:4] not in (b"RIFF", b"RIFX") or head[8:12] != b"WAVE":
                return None  # RF64, W64...: libsndfile's own checks stand
            fmt = "<I" if head[:4] == b"RIFF" else ">I"
            size = os.fstat(f.fileno()).st_size
            while True:
                chunk = f.read(8)
                if len(chunk) < 8:
                    return None
                (length,) = struct.unpack(fmt, chunk[4:])
                if chunk[:4] == b"data":
                    have = size - f.tell()
                    if length != 0xFFFFFFFF and have < length:
                        return f"cut short: {have} of the {length} bytes of sound it declares"
                    return None
                f.seek(length + (length & 1), os.SEEK_CUR)
    except OSError:
        return None


def _read_mp3(name: str) -> Sound:
    try:
        import miniaudio  # the sound extra: cffi decoders, loaded only to read audio
    except ImportError:
        raise sound_extra_missing(name) from None
    try:
        info = miniaudio.mp3_get_file_info(name)
        declared = info.num_frames
        _check_size(name, declared, info.nchannels, info.sample_rate)
        decoded = miniaudio.mp3_read_file_f32(name)
    except miniaudio.MiniaudioError:
        raise AudioError(name, None, "not an MP3 file, or damaged (it does not decode)") from None
    except MemoryError:
        raise AudioError(name, None, "too large to decode") from None
    samples = np.frombuffer(decoded.samples, dtype=np.float32).reshape(-1, decoded.nchannels)
    # an MP3's declared length (its Xing header, else a scan) may differ by the encoder's
    # padding: a frame or two (1152 samples each); more is a file cut off
    if samples.shape[0] < declared - 2 * 1152:
        raise AudioError(
            name, None, f"cut short: {samples.shape[0]} of the {declared} frames it declares"
        )
    return Sound(samples.copy(), int(decoded.sample_rate))
