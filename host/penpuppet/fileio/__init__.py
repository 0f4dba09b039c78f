"""The file toolkit every format is read and written with.

- ``check``: what is wrong with a file (``FileProblem``; ``Problem`` and ``FormatError``, with
  JSON paths), the one ``Checker`` every format's reader uses, and canonical JSON (``dumps``);
- ``read``: bounded readers of regular files, JSON with no key twice;
- ``atomic``: writers that leave the old file or the new one, whole, never one of another kind;
- ``library``: a file given by a path or by a bundled name.
"""

from penpuppet.fileio.atomic import (
    JOURNAL_SUFFIX,
    LOCK_NAME,
    TEMP_RANDOM,
    TEMP_TAIL,
    atomic_output,
    check_replaceable,
    check_writable,
    copy_new,
    locked_folder,
    output_target,
    penpuppet_kind,
    sweep_stale_temps,
    sync_folder,
    write_atomic,
)
from penpuppet.fileio.check import (
    BIG,
    LIMIT,
    NAME_LENGTH,
    Checker,
    FileProblem,
    FormatError,
    Problem,
    dumps,
    is_number,
    name_problem,
    number_problem,
    short_key,
    shown_value,
    type_name,
    within,
)
from penpuppet.fileio.library import Library
from penpuppet.fileio.read import (
    MAX_FILE_BYTES,
    parse_json,
    read_bytes,
    read_document,
    read_json,
    shown_path,
)

__all__ = [
    "BIG",
    "JOURNAL_SUFFIX",
    "LIMIT",
    "LOCK_NAME",
    "MAX_FILE_BYTES",
    "NAME_LENGTH",
    "TEMP_RANDOM",
    "TEMP_TAIL",
    "Checker",
    "FileProblem",
    "FormatError",
    "Library",
    "Problem",
    "atomic_output",
    "check_replaceable",
    "check_writable",
    "copy_new",
    "dumps",
    "is_number",
    "locked_folder",
    "name_problem",
    "number_problem",
    "output_target",
    "parse_json",
    "penpuppet_kind",
    "read_bytes",
    "read_document",
    "read_json",
    "short_key",
    "shown_path",
    "shown_value",
    "sweep_stale_temps",
    "sync_folder",
    "type_name",
    "within",
    "write_atomic",
]
