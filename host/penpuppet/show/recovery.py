"""Recovery: what a journal beside a show holds (:func:`inspect`, which only reads), and
folding its take into the show (:func:`recover`, explicitly: it validates the recovered show
with the loader, saves it, reads it back, and only then removes the journal; what cannot be
recovered stays on disk). Opening a show for a command or the app (:func:`open_show`) says
what its journal holds.
"""

from __future__ import annotations

import contextlib
import fcntl
import os
import stat
import tempfile
import time
from dataclasses import dataclass
from glob import escape as glob_escape
from pathlib import Path
from typing import Any

import numpy as np

from penpuppet.fileio import FileProblem, FormatError, Problem, read_document
from penpuppet.perform.layers import channel_index
from penpuppet.perform.takes import ChannelSamples, ChannelTake, Samples
from penpuppet.rig import Rig, load_rig, rig_from_dict
from penpuppet.show.attached import carried
from penpuppet.show.codec import is_show_file
from penpuppet.show.files import (
    SHOWS,
    library_names,
    load_ensemble,
    load_show,
    load_show_file,
    save_show,
)
from penpuppet.show.journal import (
    JournalError,
    Lock,
    holder,
    journal_path,
    layer_from_header,
    read_fd,
    read_journal,
    take_from_header,
)
from penpuppet.show.model import Ensemble, Show


def placement_problem(show: Show, header: dict[str, Any]) -> str | None:
    """Why a journal's take cannot go into ``show`` (None: it can)."""
    take = header["take"]
    rig = show.rig
    if take["kind"] == "pen" and take["key_set"] not in {k.name for k in show.key_sets}:
        return f"its take drives key set {take['key_set']!r}, which show {show.name!r} has not"
    if take["kind"] == "direct" and take["joint"] not in rig.index:
        return f"its take drags {take['joint']!r}, not a joint of rig {rig.name!r}"
    names = list(take.get("channels", ())) + list(header["layer"].get("mask") or ())
    for ch in names:
        try:
            channel_index(rig, ch)
        except KeyError:
            return f"it names channel {ch!r}, not a channel of rig {rig.name!r}"
    return None


def already_in(show: Show, header: dict[str, Any], samples: Samples | ChannelSamples) -> bool:
    """Whether ``show`` holds this journal's take already (a recovery, or the recorder's own
    save, that was cut off between saving the show and removing the journal)."""
    take = take_from_header(header, samples)
    try:
        layer = show.layer(header["layer"]["name"])
    except KeyError:
        return False
    for other in layer.takes:
        if type(other) is not type(take) or other.start != take.start:
            continue
        if len(other.samples) != len(take.samples):
            continue
        if isinstance(take, ChannelTake):
            assert isinstance(other, ChannelTake)
            same = other.channels == take.channels and np.array_equal(
                other.samples.values, take.samples.values
            )
        else:
            fields = ("x", "y", "pressure", "buttons")
            same = all(
                np.array_equal(getattr(other.samples, f), getattr(take.samples, f)) for f in fields
            )
        if same and np.array_equal(other.samples.t, take.samples.t):
            return True
    return False


def add_recorded(show: Show, header: dict[str, Any], samples: Samples | ChannelSamples) -> Show:
    name = header["layer"]["name"]
    try:
        layer = show.layer(name)
    except KeyError:
        layer = layer_from_header(header)
    return show.with_layer(layer.with_take(take_from_header(header, samples)))


# -- what recovery would do, and doing it -------------------------------------------------------


@dataclass(frozen=True)
class Pending:
    """A journal found beside a show, and what recovering it would do."""

    journal: Path
    samples: int  # whole samples it holds
    seconds: float  # how long they last
    layer: str | None
    dropped: str | None  # what recovery would leave out, and why
    problem: str | None  # why it cannot be recovered (None: it can)
    holder: str | None  # who records into it now (None: nobody)
    already: bool = False  # the show holds its take already

    def describe(self) -> str:
        """One line: what the journal holds and what recovery would do."""
        if self.holder is not None:
            return f"{self.journal}: being recorded by {self.holder} (left alone)"
        if self.problem is not None:
            return f"{self.journal}: cannot be recovered: {self.problem} (the journal is kept)"
        if self.already:
            what = "holds a take the show has already: `penpuppet recover` removes it"
        elif not self.samples:
            what = "holds no sample: `penpuppet recover` removes it"
        else:
            what = (
                f"holds a take cut off: {self.samples} samples ({self.seconds:.2f} s) for "
                f"layer {self.layer!r}; `penpuppet recover` adds it"
            )
        return f"{self.journal}: {what}" + (f"; {self.dropped}" if self.dropped else "")


def inspect(show_path: str | os.PathLike[str], show: Show | None = None) -> Pending | None:
    """The journal beside ``show_path``, if there is one, and what recovering it would do
    (the same checks as :func:`recover`). Only reads. ``show``: the show as loaded."""
    jpath = journal_path(show_path)
    try:
        st = os.lstat(jpath)
    except FileNotFoundError:
        return None
    except OSError as e:
        return Pending(jpath, 0, 0.0, None, None, f"cannot be read: {e.strerror}", None)
    if stat.S_ISLNK(st.st_mode):
        return Pending(jpath, 0, 0.0, None, None, "is a symbolic link: not followed", None)
    if not stat.S_ISREG(st.st_mode):
        return Pending(jpath, 0, 0.0, None, None, "is not a regular file", None)
    try:
        fd = os.open(jpath, os.O_RDONLY | os.O_CLOEXEC | os.O_NOFOLLOW | os.O_NONBLOCK)
    except OSError as e:
        return Pending(jpath, 0, 0.0, None, None, f"cannot be read: {e.strerror}", None)
    try:
        try:
            fcntl.flock(fd, fcntl.LOCK_SH | fcntl.LOCK_NB)
        except BlockingIOError:
            return Pending(jpath, 0, 0.0, None, None, None, holder(jpath))
        except OSError:
            pass  # no locks here (NFS): read it anyway; recover will say
        try:
            contents = read_journal(jpath, fd)
        except FileProblem as e:
            why = f"{e.where}: {e.message}" if e.where else e.message
            return Pending(jpath, 0, 0.0, None, None, why, None)
    finally:
        os.close(fd)
    header = contents.header
    n = contents.kept
    seconds = contents.samples.duration if contents.samples is not None else 0.0
    layer = header["layer"]["name"] if header is not None else None
    problem, already = None, False
    if show is not None and header is not None and contents.samples is not None:
        problem = placement_problem(show, header)
        already = problem is None and already_in(show, header, contents.samples)
    return Pending(jpath, n, seconds, layer, contents.dropped, problem, None, already)


@dataclass(frozen=True)
class Recovered:
    """What :func:`recover` did."""

    show: Show | None  # the show with the take, as saved and read back (None: nothing to add)
    path: Path  # where it was saved
    samples: int
    dropped: str | None
    journal_kept: bool
    already: bool = False  # the show held the take already: nothing was added
    kept_as: Path | None = None  # where the journal was kept, lines having been dropped
    warning: str | None = None  # the take is safe, but something else went wrong

    def describe(self, show_path: str | os.PathLike[str]) -> str:
        if self.already:
            kept = "; the journal is kept" if self.journal_kept else ": its journal is removed"
            text = f"{show_path}: already holds the journal's take{kept}"
            if self.kept_as is not None:
                text += f" (a copy kept as {self.kept_as.name}: it had lost lines)"
        elif not self.samples:
            text = f"{show_path}: its journal held no sample and is removed"
            if self.journal_kept:
                text = f"{show_path}: its journal holds no sample (kept: --to leaves it)"
        else:
            where = "" if self.path == Path(show_path) else f" into {self.path}"
            text = (
                f"{show_path}: recovered {self.samples} samples of a take that was cut off{where}"
            )
            if self.dropped:
                text += f"; {self.dropped}"
            if self.kept_as is not None:
                text += f"; the journal is kept as {self.kept_as.name}, as it was"
            elif self.journal_kept:
                text += f"; the journal is kept ({journal_path(show_path).name})"
        if self.warning:
            text += f"; {self.warning}"
        return text


def _keep_aside(jpath: Path, fd: int) -> Path:
    """A copy of a journal (lines of its take were dropped) under a name of its own beside it,
    written whole and synced: a file of its own, so that nothing done to the journal after
    (emptied to record again, removed) touches it. Raises OSError when it cannot be made."""
    data = read_fd(fd, jpath)
    base = jpath.name if len(jpath.name) <= 180 else jpath.name[:180]
    for earlier in sorted(jpath.parent.glob(f"{glob_escape(base)}.kept-*")):
        with contextlib.suppress(OSError):  # kept already (a removal that failed before)
            if earlier.stat().st_size == len(data) and earlier.read_bytes() == data:
                return earlier
    stamp = time.strftime("%Y%m%d-%H%M%S")
    n = 1
    while True:
        kept = jpath.with_name(f"{base}.kept-{stamp}-{n}")
        try:
            out = os.open(kept, os.O_WRONLY | os.O_CREAT | os.O_EXCL | os.O_CLOEXEC, 0o666)
        except FileExistsError:
            n += 1
            continue
        try:
            view = memoryview(data)
            while view:
                view = view[os.write(out, view) :]
            os.fsync(out)
        except BaseException:
            os.close(out)
            with contextlib.suppress(OSError):
                os.unlink(kept)
            raise
        os.close(out)
        return kept


def recover(
    show_path: str | os.PathLike[str],
    to: str | os.PathLike[str] | None = None,
    lock: Lock | None = None,
) -> Recovered | None:
    """Folds the journal beside ``show_path`` into the show, saved at ``to`` (default: the show
    itself). None when there is no journal. The result is validated by the loader and read back
    before the journal goes; with ``to`` elsewhere, the show and its journal stay as they were.
    A journal whose lines had to be dropped is kept, renamed, after its take is saved. Raises
    JournalBusy while a recording holds the journal, JournalError (the journal kept) when its
    take cannot be recovered. ``lock``: the journal's lock, already held by the caller."""
    show_path = Path(show_path)
    jpath = journal_path(show_path)
    if lock is None and not os.path.lexists(jpath):
        return None
    held = lock if lock is not None else Lock(jpath, show_path, write=False)
    try:
        contents = read_journal(jpath, held.fd)
        target = Path(to) if to is not None else show_path
        in_place = to is None or (target.exists() and target.samefile(show_path))
        if contents.samples is None:  # nothing to recover (a recording cut off at its start)
            warning, kept_as = None, None
            if in_place:
                kept_as, warning = _let_go(jpath, held, lock is not None, contents.clean)
            return Recovered(
                None, target, 0, contents.dropped, not in_place, kept_as=kept_as, warning=warning
            )
        assert contents.header is not None
        show = load_show_file(show_path)
        problem = placement_problem(show, contents.header)
        if problem is not None:
            raise JournalError(jpath, None, f"cannot be recovered: {problem} (the journal is kept)")
        if already_in(show, contents.header, contents.samples):  # cut off after its save
            warning, kept_as = None, None
            if in_place:
                kept_as, warning = _let_go(jpath, held, lock is not None, contents.clean)
            return Recovered(show, show_path, 0, None, not in_place, True, kept_as, warning)
        result = add_recorded(show, contents.header, contents.samples)
        if in_place:
            save_show(result, target)  # validated by the loader before it replaces anything
        else:
            _save_new(result, target)  # --to: a new file, never over one that appeared since
        back = load_show_file(target)
        if sum(len(x.takes) for x in back.layers) != sum(len(x.takes) for x in result.layers):
            raise JournalError(jpath, None, f"{target} did not read back whole: journal kept")
        kept_as, warning = None, None
        if in_place:
            kept_as, warning = _let_go(jpath, held, lock is not None, contents.clean)
        return Recovered(
            back, target, contents.kept, contents.dropped, not in_place, False, kept_as, warning
        )
    finally:
        if lock is None:
            held.release()


def _save_new(show: Show, target: Path) -> None:
    """Saves ``show`` as a new file at ``target``: written whole beside it, then linked in,
    which fails (JournalError) if a file is there by then; never replaces one."""
    fd, tmp = tempfile.mkstemp(prefix=f".{target.name[:100]}.recover-", dir=target.parent)
    os.close(fd)
    try:
        with carried(show, target) as moved:  # into another folder, its files go with it
            save_show(moved, tmp)
            try:
                os.link(tmp, target)
            except FileExistsError:
                raise JournalError(
                    target, None, "appeared while the show was recovered: not replaced"
                ) from None
            except OSError as e:
                raise JournalError(target, None, f"cannot write: {e.strerror or e}") from None
    finally:
        with contextlib.suppress(OSError):
            os.unlink(tmp)


def _let_go(
    jpath: Path, held: Lock, keep_lock: bool, clean: bool
) -> tuple[Path | None, str | None]:
    """The journal, its take safe in the show: removed (emptied, if the caller records into
    it next); one that lost lines is first kept aside as a copy of its own. If that copy cannot
    be made, the journal stays where it is (nothing is lost; recording waits for it). Returns
    where it was kept, and what went wrong, if anything."""
    kept_as = None
    if not clean:
        try:
            kept_as = _keep_aside(jpath, held.fd)
        except OSError as e:
            return None, (
                f"the journal, which lost lines, could not be kept aside ({e.strerror or e}): "
                f"it stays as {jpath.name}"
            )
    if keep_lock:
        return kept_as, _empty_it(held)
    problem = held.release(remove=True)
    return kept_as, (f"its journal {problem}" if problem else None)


def _empty_it(held: Lock) -> str | None:
    """Empties a journal whose lock the caller keeps (to record into it next)."""
    try:
        if held.ours():
            os.ftruncate(held.fd, 0)
    except OSError as e:
        return f"the journal could not be emptied ({e.strerror})"
    return None


# -- opening a show ------------------------------------------------------------------------------


@dataclass(frozen=True)
class Opened:
    """A loaded show, where it came from, and a journal found beside it (not recovered:
    opening only reads; see :func:`recover`)."""

    show: Show
    path: Path | None
    pending: Pending | None = None

    def notice(self, recording: bool = False) -> str | None:
        """The line that tells of a journal beside the show (None: there is none to tell);
        ``recording``: the caller holds the journal itself (it records into the show), so
        that a recorder holding it is no news."""
        if self.pending is None or (recording and self.pending.holder is not None):
            return None
        return self.pending.describe()


def open_show(spec: str | os.PathLike[str]) -> Opened:
    """A show from a path, or a bundled show by name, as it is on disk (``files.load_show``).
    A journal beside it (a recording cut off, or one going on) is reported in ``pending``,
    never touched."""
    show = load_show(spec)
    path = SHOWS.path(spec)
    return Opened(show, path, None if path is None else inspect(path, show))


def open_ensemble(spec: str | os.PathLike[str]) -> tuple[Ensemble, Pending | None]:
    """A show of any number of characters as ``open_show`` opens one: a journal beside a
    show of one character is reported (a show of several has none: nothing records into
    it)."""
    ensemble = load_ensemble(spec)
    path, solo = SHOWS.path(spec), ensemble.solo()
    return ensemble, None if path is None or solo is None else inspect(path, solo)


def load_any(path: str | os.PathLike[str]) -> tuple[Ensemble | Rig, Pending | None]:
    """A show (of any number of characters) or a rig file, by its ``format`` (for
    ``penpuppet check``), and a journal found beside a show. Only reads."""
    if not os.fspath(path):
        raise FormatError([Problem("", "an empty name names no show or rig")], "''")
    p = Path(path)
    if p.exists():
        data = read_document(p)
        if is_show_file(data) or journal_path(p).exists():
            return open_ensemble(p)
        return rig_from_dict(data, str(p)), None
    if str(path) in library_names():
        return load_ensemble(path), None
    return load_rig(path), None
