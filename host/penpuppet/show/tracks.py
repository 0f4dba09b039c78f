"""A show's audio tracks in its JSON (the ``audio`` field, from version 3), read and written
with the rest of the document by ``codec``. Their sound: ``audio``."""

from __future__ import annotations

from collections.abc import Callable, Sequence
from typing import Any

from penpuppet.fileio import Checker, type_name
from penpuppet.show.model import AudioTrack
from penpuppet.show.samples import TIME_LIMIT
from penpuppet.sound.read import KINDS

AUDIO_SINCE = 3  # the version that brought the audio field
MAX_TRACKS = 64
GAIN_DB = 60.0  # a gain from -60 to +60 dB


def audio_to_dict(audio: Sequence[AudioTrack]) -> dict[str, Any]:
    """A show's ``audio`` field, or nothing for a show without sound."""
    if not audio:
        return {}
    return {
        "audio": [
            {"file": a.file, "offset": a.offset, "gain_db": a.gain_db, "mute": a.mute}
            for a in audio
        ]
    }


def decode_audio(
    check: Checker,
    raw: Any,
    version: int,
    path_problem: Callable[[str, str, tuple[str, ...]], str | None],
) -> tuple[AudioTrack, ...]:
    """The tracks of ``$.audio`` (``path_problem``: the codec's rule for a relative path in
    the show's folder, given the kinds of file it may name)."""
    if raw is None:
        return ()
    if version < AUDIO_SINCE:
        check.add("$.audio", f"a version {version} show has no audio (it came with version 3)")
        return ()
    tracks = []
    items = check.list_of(raw, "$.audio")
    if len(items) > MAX_TRACKS:
        check.add("$.audio", f"{len(items)} tracks: at most {MAX_TRACKS}")
        return ()
    for i, a in enumerate(items):
        here = f"$.audio[{i}]"
        if not check.obj(a, here, {"file", "offset", "gain_db", "mute"}):
            continue
        file = a.get("file")
        ok = True
        if not isinstance(file, str):
            check.add(f"{here}.file", f"expected a path, got {type_name(file)}")
            ok = False
        elif (why := path_problem(file, "an audio track's file", KINDS)) is not None:
            check.add(f"{here}.file", why)
            ok = False
        offset, gain, mute = a.get("offset", 0.0), a.get("gain_db", 0.0), a.get("mute", False)
        ok &= check.number(offset, f"{here}.offset", -TIME_LIMIT, TIME_LIMIT)
        ok &= check.number(gain, f"{here}.gain_db", -GAIN_DB, GAIN_DB)
        ok &= check.boolean(mute, f"{here}.mute")
        if ok:
            assert isinstance(file, str)  # as checked above
            tracks.append(AudioTrack(file, float(offset), float(gain), mute))
    return tuple(tracks)
