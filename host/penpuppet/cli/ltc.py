"""``timecode ltc``: an LTC track as a WAV file (``control/ltc.py``, libltc), to record to a
deck, put on a DAW's track or play from a media server, for penpuppet (or any LTC reader) to
chase."""

from __future__ import annotations

# imports inside functions: each waits for the command that needs it, so --help stays fast
import argparse
import os

from penpuppet.cli.args import UsageError, add_written, positive, say
from penpuppet.cli.timecode import _offset, add_offset

SAMPLE_RATES = (44100, 48000, 96000)
CHUNK = 1500  # frames encoded and written at a time (a minute at 25 fps)
LONGEST = 24 * 3600.0  # s: a day of timecode


def setup_timecode_ltc(p: argparse.ArgumentParser) -> None:
    p.description = (
        "Write an LTC (SMPTE linear timecode) track as a mono 16-bit WAV file: --for seconds of "
        "it from --offset on, at --rate, made by libltc (Debian's libltc11). Nothing is "
        "written when anything is wrong, and a file there already is replaced whole or not "
        "at all."
    )
    p.epilog = "example: penpuppet timecode ltc --offset 01:00:00:00 --for 60 -o ltc.wav"
    add_offset(p)
    p.add_argument(
        "--for",
        dest="duration",
        type=positive,
        required=True,
        metavar="S",
        help="how many seconds of timecode the track holds",
    )
    p.add_argument(
        "--sample-rate",
        type=int,
        choices=SAMPLE_RATES,
        default=48000,
        help="samples a second (default 48000)",
    )
    p.add_argument(
        "--level",
        type=float,
        default=-18.0,
        metavar="DBFS",
        help="the track's level in dB below full scale (default -18, as LTC is usually "
        "recorded; -60 to 0)",
    )
    add_written(p, "the WAV file to write")
    p.set_defaults(func=cmd_timecode_ltc)


def cmd_timecode_ltc(args: argparse.Namespace) -> int:
    from penpuppet.control.ltc import LtcEncoder, LtcError
    from penpuppet.control.mtc import FPS, RATE_CODES, position_of
    from penpuppet.fileio.atomic import atomic_output
    from penpuppet.sound.voice import sound_module

    if args.duration > LONGEST:
        raise UsageError(f"--for: at most a day of timecode ({LONGEST:g} s)")
    if not -60.0 <= args.level <= 0.0:
        raise UsageError(f"--level: expected -60 to 0 dBFS, got {args.level:g}")
    if not args.output.lower().endswith(".wav"):
        raise UsageError(f"-o {args.output}: an LTC track is written as a .wav file")
    rate = RATE_CODES[args.rate]
    offset = _offset(args.offset, args.rate)
    start = position_of(round(offset * FPS[rate]), rate)
    frames = max(1, round(args.duration * FPS[rate]))
    try:
        with LtcEncoder(start, args.sample_rate, args.level) as encoder:
            soundfile = sound_module("soundfile")
            with (
                atomic_output(args.output, ".wav", writer="an LTC track") as tmp,
                soundfile.SoundFile(
                    tmp, "w", args.sample_rate, 1, subtype="PCM_16", format="WAV"
                ) as out,
            ):
                for k in range(0, frames, CHUNK):  # a track of hours, a minute at a time
                    out.write(encoder.frames(min(CHUNK, frames - k)))
                samples = out.frames
    except LtcError as e:
        raise UsageError(str(e)) from None
    except RuntimeError as e:  # libsndfile's own (a full disk is "System error."): the old
        # file, if any, is still there whole (atomic_output)
        why = _why(e, args.output, round(args.duration * args.sample_rate))
        raise UsageError(f"-o {args.output}: the track could not be written: {why}") from None
    say(
        f"{args.output}: {frames} frames of LTC from {start} at {args.rate} fps, "
        f"{samples / args.sample_rate:.3f} s"
    )
    return 0


def _why(error: RuntimeError, path: str, frames_of_sound: int) -> str:
    """libsndfile says "System error." for a full disk, a quota or an I/O error alike: say
    that the disk is full where it has less room than the track needs."""
    import shutil

    needed = 2 * frames_of_sound + 44  # 16-bit mono, and the header
    try:
        free = shutil.disk_usage(os.path.dirname(os.path.abspath(path))).free
    except OSError:
        free = None
    if free is not None and free < needed:
        return f"no space left: it needs {needed / 1e6:.1f} MB, {free / 1e6:.1f} MB are free"
    return str(error).rstrip(".") or "a write failed"
