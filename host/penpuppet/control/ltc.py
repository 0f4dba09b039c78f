"""SMPTE LTC (linear timecode, the timecode of audio tracks): decoded from sound and made into
sound by libltc (Debian's ``libltc11``), through ctypes, optional at run time: without it, an
``LtcError`` says in one line what to install.

LTC carries one 80-bit frame per video frame, bi-phase mark coded, at 24, 25, 29.97 (drop-frame)
or 30 frames a second. ``LtcDecoder`` takes mono samples as they come (any length, in order) and
gives each frame it completes: the position (``control/mtc.py``'s ``Position``, so LTC and MTC
chase alike), the sample its first bit started at, whether it was played backwards, and its
level. The rate is read from the frames themselves: the drop-frame flag says 29.97, and a
frame's length in samples says 24, 25 or 30 (29.97 without drop-frame reads as 30: its labels
count as 30's, and a chase follows its 0.1 % slower clock by its drift correction).
``encode`` makes the sound of a run of positions (a track to record to a deck, or a test's).
"""

from __future__ import annotations

import ctypes
import ctypes.util
import functools
import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from penpuppet.control.mtc import FPS, Position, frames_a_day, position_of

BITS = 80  # an LTC frame
QUEUE = 32  # frames the decoder holds until read (read after every write: a few at most)
NOMINAL = {0: 24.0, 1: 25.0, 3: 30.0}  # rate code -> frames a second, without drop-frame
TV_STANDARD = {0: 3, 1: 1, 2: 0, 3: 0}  # rate code -> libltc's LTC_TV_STANDARD (BGF bit places)
ENCODED_DBFS = -1.0  # libltc's level (its 8-bit samples' widest swing), scaled after
MIDDLE = 127.5  # the middle of libltc's samples: 0..255, its swing about 127.5
TARGET = 0.5  # the level samples are brought to for the decoder (its 8-bit steps)
MAX_GAIN = 1000.0  # at most (a track at -60 dBFS); noise is not raised further
DECAY = 0.1  # a second: how fast the gain forgets a loud moment


class LtcError(RuntimeError):
    """LTC cannot be read or made here (libltc missing), or was asked something it cannot."""


class _Frame(ctypes.Structure):
    """libltc's ``LTCFrameExt`` (1.3): the 80 bits (kept as bytes), where they were in the
    stream, the direction and the level."""

    _fields_ = [
        ("ltc", ctypes.c_ubyte * 12),  # LTCFrame: 80 bits of bit-fields, in three ints
        ("off_start", ctypes.c_longlong),
        ("off_end", ctypes.c_longlong),
        ("reverse", ctypes.c_int),
        ("biphase_tics", ctypes.c_float * BITS),
        ("sample_min", ctypes.c_ubyte),
        ("sample_max", ctypes.c_ubyte),
        ("volume", ctypes.c_double),
    ]


class _Timecode(ctypes.Structure):
    """libltc's ``SMPTETimecode``."""

    _fields_ = [
        ("timezone", ctypes.c_char * 6),
        ("years", ctypes.c_ubyte),
        ("months", ctypes.c_ubyte),
        ("days", ctypes.c_ubyte),
        ("hours", ctypes.c_ubyte),
        ("mins", ctypes.c_ubyte),
        ("secs", ctypes.c_ubyte),
        ("frame", ctypes.c_ubyte),
    ]


@functools.cache
def library() -> Any:
    """libltc, its functions typed; LtcError, one line, where it is not installed."""
    name = ctypes.util.find_library("ltc") or "libltc.so.11"
    try:
        lib = ctypes.CDLL(name)
    except OSError:
        raise LtcError(
            "LTC needs libltc, which is not installed (Debian: apt install libltc11)"
        ) from None
    p, i, d = ctypes.c_void_p, ctypes.c_int, ctypes.c_double
    lib.ltc_decoder_create.restype, lib.ltc_decoder_create.argtypes = p, [i, i]
    lib.ltc_decoder_free.restype, lib.ltc_decoder_free.argtypes = i, [p]
    lib.ltc_decoder_write_float.restype = None
    lib.ltc_decoder_write_float.argtypes = [
        p, ctypes.POINTER(ctypes.c_float), ctypes.c_size_t, ctypes.c_longlong
    ]  # fmt: skip
    lib.ltc_decoder_read.restype = i
    lib.ltc_decoder_read.argtypes = [p, ctypes.POINTER(_Frame)]
    lib.ltc_frame_to_time.restype = None
    lib.ltc_frame_to_time.argtypes = [ctypes.POINTER(_Timecode), p, i]
    lib.ltc_encoder_create.restype, lib.ltc_encoder_create.argtypes = p, [d, d, i, i]
    lib.ltc_encoder_free.restype, lib.ltc_encoder_free.argtypes = None, [p]
    lib.ltc_encoder_set_timecode.restype = None
    lib.ltc_encoder_set_timecode.argtypes = [p, ctypes.POINTER(_Timecode)]
    lib.ltc_encoder_encode_frame.restype, lib.ltc_encoder_encode_frame.argtypes = None, [p]
    lib.ltc_encoder_inc_timecode.restype, lib.ltc_encoder_inc_timecode.argtypes = i, [p]
    lib.ltc_encoder_get_bufferptr.restype = i
    lib.ltc_encoder_get_bufferptr.argtypes = [p, ctypes.POINTER(ctypes.c_void_p), i]
    lib.ltc_encoder_set_volume.restype, lib.ltc_encoder_set_volume.argtypes = i, [p, d]
    return lib


def available() -> bool:
    try:
        library()
    except LtcError:
        return False
    return True


@dataclass(frozen=True)
class LtcFrame:
    position: Position
    start: int  # the stream's sample its first bit began at (its last, played backwards)
    reverse: bool  # played backwards (a deck rewinding)
    volume_dbfs: float


class LtcDecoder:
    """Mono samples (floats, full scale 1) at ``sample_rate`` in, LTC frames out. ``fps`` is
    the rate expected at first (the decoder's start); the frames say their own."""

    def __init__(self, sample_rate: int, fps: float = 25.0) -> None:
        if not 8000 <= sample_rate <= 192000:
            raise LtcError(f"LTC is read at 8000 to 192000 samples a second, not {sample_rate}")
        self.lib = library()
        self.sample_rate = sample_rate
        self._handle = self.lib.ltc_decoder_create(round(sample_rate / fps), QUEUE)
        if not self._handle:
            raise LtcError("libltc could not make a decoder (out of memory)")
        self.written = 0  # samples so far: the next one's place in the stream
        self.frames = 0
        self.gain = 1.0  # what the last samples were scaled by (``_levelled``)
        self._peak = 0.0
        self._frame = _Frame()
        self._time = _Timecode()

    def write(self, samples: np.ndarray) -> list[LtcFrame]:
        """The next samples of the stream; the frames they complete, in order."""
        block = np.ascontiguousarray(samples, dtype=np.float32)
        if block.ndim != 1:
            raise ValueError("LTC is read from one channel")
        out: list[LtcFrame] = []
        # in pieces a few frames long, each read out before the next: the decoder's queue
        # holds QUEUE frames and a long block would overrun it (the oldest lost)
        step = self.sample_rate // 6  # under 6 frames at the slowest rate, 24
        for k in range(0, block.size, step):
            piece = self._levelled(block[k : k + step])
            pointer = piece.ctypes.data_as(ctypes.POINTER(ctypes.c_float))
            self.lib.ltc_decoder_write_float(self._handle, pointer, piece.size, self.written)
            self.written += piece.size
            while self.lib.ltc_decoder_read(self._handle, ctypes.byref(self._frame)):
                frame = self._read()
                if frame is not None:
                    out.append(frame)
        return out

    def _levelled(self, piece: np.ndarray) -> np.ndarray:
        """``piece`` brought to a level libltc reads well: it reads 8-bit samples, so a track
        recorded at -40 dBFS would swing by a step or two. The gain follows the loudest of the
        last moments (falling slowly, never above MAX_GAIN: noise is not made timecode)."""
        if piece.size:
            peak = float(np.abs(piece).max())
            self._peak = max(peak, self._peak * DECAY ** (piece.size / self.sample_rate))
        self.gain = min(MAX_GAIN, TARGET / self._peak) if self._peak > 0 else MAX_GAIN
        return np.ascontiguousarray(np.clip(piece * self.gain, -1.0, 1.0), dtype=np.float32)

    def _read(self) -> LtcFrame | None:
        f = self._frame
        self.lib.ltc_frame_to_time(ctypes.byref(self._time), ctypes.byref(f.ltc), 0)
        t = self._time
        drop = bool(f.ltc[1] & 0x04)  # the frame tens' byte: bit 2 is the drop-frame flag
        length = (f.off_end - f.off_start + 1) / self.sample_rate  # seconds of this frame
        rate = 2 if drop else min(NOMINAL, key=lambda r: abs(1.0 / NOMINAL[r] - length))
        if t.hours > 23 or t.mins > 59 or t.secs > 59 or t.frame >= round(FPS[rate]):
            return None  # bits that are no timecode (a damaged frame)
        self.frames += 1
        return LtcFrame(
            Position(t.hours, t.mins, t.secs, t.frame, rate),
            int(f.off_end if f.reverse else f.off_start),
            bool(f.reverse),
            float(f.volume) - 20.0 * math.log10(self.gain),  # the level as it came in
        )

    def close(self) -> None:
        if self._handle:
            self.lib.ltc_decoder_free(self._handle)
            self._handle = None

    def __enter__(self) -> LtcDecoder:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


class LtcEncoder:
    """The LTC of positions from ``start`` on, a run of frames at a time (``frames``), as mono
    floats (full scale 1); at 29.97 libltc sets the drop-frame flag and skips the dropped
    labels itself."""

    def __init__(self, start: Position, sample_rate: int = 48000, volume_dbfs: float = -3.0):
        self.lib = library()
        handle = self.lib.ltc_encoder_create(
            float(sample_rate), FPS[start.rate], TV_STANDARD[start.rate], 0
        )
        if not handle:
            raise LtcError("libltc could not make an encoder")
        self._handle = handle
        # libltc makes unsigned 8-bit samples: asked for a quiet level it has too few steps
        # (below -48 dBFS none at all), and 128 is not its middle. It makes them loud, then,
        # and they are scaled here, about their own middle, to the level asked
        self.lib.ltc_encoder_set_volume(handle, ENCODED_DBFS)
        self.gain = 10.0 ** (volume_dbfs / 20.0)
        self._peak: float | None = None  # the loud samples' distance from their middle
        tc = _Timecode(b"+0000", 0, 1, 1, start.hours, start.minutes, start.seconds, start.frames)
        self.lib.ltc_encoder_set_timecode(handle, ctypes.byref(tc))
        self._buffer = ctypes.c_void_p()

    def frames(self, count: int) -> np.ndarray:
        out = []
        for _ in range(count):
            self.lib.ltc_encoder_encode_frame(self._handle)
            n = self.lib.ltc_encoder_get_bufferptr(self._handle, ctypes.byref(self._buffer), 1)
            raw = np.ctypeslib.as_array((ctypes.c_ubyte * n).from_address(self._buffer.value or 0))
            centred = raw.astype(np.float64) - MIDDLE
            if self._peak is None:
                self._peak = float(np.abs(centred).max()) or 1.0
            out.append((centred * (self.gain / self._peak)).astype(np.float32))
            self.lib.ltc_encoder_inc_timecode(self._handle)
        return np.concatenate(out) if out else np.zeros(0, np.float32)

    def close(self) -> None:
        if self._handle:
            self.lib.ltc_encoder_free(self._handle)
            self._handle = None

    def __enter__(self) -> LtcEncoder:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


def encode(
    start: Position, frames: int, sample_rate: int = 48000, volume_dbfs: float = -3.0
) -> np.ndarray:
    """The LTC of ``frames`` positions from ``start`` on (``LtcEncoder``), all at once."""
    with LtcEncoder(start, sample_rate, volume_dbfs) as encoder:
        return encoder.frames(frames)


def positions(start: Position, frames: int) -> list[Position]:
    """The positions ``encode`` makes: ``frames`` of them from ``start`` on."""
    return [position_of(start.frame_number + k, start.rate) for k in range(frames)]


def _follows(last: LtcFrame | None, f: LtcFrame) -> bool:
    """``f`` is the frame after ``last``: the next position, at the same rate."""
    if last is None or last.reverse or f.position.rate != last.position.rate:
        return False
    rate = f.position.rate
    step = (f.position.frame_number - last.position.frame_number) % frames_a_day(rate)
    return step == 1


class LtcChase:
    """LTC captured, block by block, into a ``Chase`` (``control/mtc.py``): each frame's start
    is placed on the caller's clock by the block's capture time (the time its last sample came
    in), so the chase locks, drifts, freewheels and stops on LTC as it does on MTC. A frame is
    followed only when it is the one after the frame before: a frame misread in noise (a bit
    flipped, the drop-frame flag on a 25 fps track) moves nothing, and a lock or a jump waits
    for a second frame that agrees."""

    def __init__(self, chase: Any, sample_rate: int, fps: float = 25.0) -> None:
        self.chase = chase
        self.decoder = LtcDecoder(sample_rate, fps)
        self.reversed = 0  # frames heard backwards
        self.doubted = 0  # frames not the one after the frame before (a misread, or a jump)
        self._last: LtcFrame | None = None

    def block(self, samples: np.ndarray, captured: float) -> list[LtcFrame]:
        """The next captured samples; ``captured`` is when the last of them came in."""
        frames = self.decoder.write(samples)
        end = self.decoder.written  # the stream's sample after the block's last
        rate = self.decoder.sample_rate
        for f in frames:
            at = captured - (end - f.start) / rate  # when its first bit was heard
            last, self._last = self._last, f
            if f.reverse:
                self.reversed += 1
                self.chase.backwards(at)
            elif _follows(last, f):
                self.chase.frame(f.position, at, captured)
            else:  # a frame is believed when the next one follows it: one misread in noise
                self.doubted += 1  # moves nothing, a real jump waits a frame
        return frames

    def close(self) -> None:
        self.decoder.close()
