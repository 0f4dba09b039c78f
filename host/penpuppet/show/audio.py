"""A show's sound: its audio tracks' files found as a skin's image is (relative to the show's
folder, never outside it), decoded and mixed into the program the playback clock plays and an
export writes; what ``check`` says of them."""

from __future__ import annotations

from typing import Protocol

from penpuppet.fileio import shown_value
from penpuppet.show.files import skin_file
from penpuppet.show.model import AudioTrack
from penpuppet.sound.mix import Program, Track
from penpuppet.sound.read import AudioError, read_sound


class Sounded(Protocol):
    """What has a show's sound: a Show, or an Ensemble (its characters' one sound)."""

    @property
    def audio(self) -> tuple[AudioTrack, ...]: ...
    @property
    def folder(self) -> str | None: ...


def track_sound_problem(show: Sounded, i: int) -> AudioError | None:
    """Why track ``i``'s file cannot be played (missing, not audio, damaged, cut short), or
    None."""
    try:
        _read(show, i)
    except AudioError as e:
        return e
    return None


def _read(show: Sounded, i: int) -> Track:
    track = show.audio[i]
    where = f"$.audio[{i}].file: {shown_value(track.file)}"
    path = skin_file(show.folder, track.file)  # a skin's rule: inside the show's folder
    if path is None:
        raise AudioError(where, None, "no such file in the show's folder")
    try:
        sound = read_sound(path)
    except AudioError as e:
        raise AudioError(where, None, e.message) from None
    return Track(sound, track.offset, track.gain_db, track.mute)


def program(show: Sounded) -> Program | None:
    """The show's audio mixed, ready to play or export; None for a show without any (or with
    every track muted: the show then keeps its own clock). ``AudioError`` names the first
    track whose file cannot be played, ``$.audio[i].file: FILE: why``."""
    if not any(not a.mute for a in show.audio):
        return None
    return Program([_read(show, i) for i, a in enumerate(show.audio) if not a.mute])


def audio_report(show: Sounded) -> list[str]:
    """What ``check`` says of a show's audio files: one line each that cannot be played
    (muted tracks too: they are found before someone unmutes one in a performance)."""
    return [str(e) for i in range(len(show.audio)) if (e := track_sound_problem(show, i))]
